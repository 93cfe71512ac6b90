// Flips inside one region (tet_edit/flips.h): the rules every flip is made
// under, the 2-3 flip, and the entry points on a whole mesh. Part of the
// Collapser (tet_edit/collapser.h), so a flip is undone with the edit it
// serves and queues the short edges it makes as a collapse does.
#include "tet_edit/flips.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <algorithm>
#include <limits>
#include <string>

#include "tet_edit/collapser.h"

namespace volseg::tet_edit {
namespace detail {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;

// A tet's least height over its longest edge, -1 unless it is positive
// (exact predicate).
double Collapser::quality(const std::array<uint32_t, 4>& tt) const {
  std::array<Vec3, 4> x;
  std::array<K::Point_3, 4> p;
  for (int k = 0; k < 4; ++k) {
    x[k] = m_.positions[tt[k]];
    p[k] = K::Point_3(x[k][0], x[k][1], x[k][2]);
  }
  if (CGAL::orientation(p[0], p[1], p[2], p[3]) != CGAL::POSITIVE) return -1;
  return min_height(x) / longest_edge(x);
}

bool Collapser::face_exists(uint32_t x, uint32_t y, uint32_t z) const {
  for (uint32_t t : star_[x])
    if (has(m_.tets[t], y) && has(m_.tets[t], z)) return true;
  return false;
}

// A cluster of old tets a flip may replace: all of one region and one tet
// label. Its worst tet's quality goes to `worst`.
bool Collapser::one_cluster(const std::vector<uint32_t>& old, double& worst) const {
  const uint32_t region = region_[old[0]];
  const bool labels = m_.tet_labels.size() == m_.tets.size();
  const uint32_t label = labels ? m_.tet_labels[old[0]] : 0;
  worst = std::numeric_limits<double>::infinity();
  for (uint32_t t : old) {
    if (region_[t] != region || (labels && m_.tet_labels[t] != label)) return false;
    worst = std::min(worst, quality(m_.tets[t]));
  }
  return true;
}

// The old tets (one region, one label) replaced by `fresh`, each positive
// and not below the floor (the collapse's, or the worst old tet's quality).
bool Collapser::replace_tets(const std::vector<uint32_t>& old, const std::vector<std::array<uint32_t, 4>>& fresh) {
  double worst = 0;
  if (!one_cluster(old, worst)) return false;
  const uint32_t region = region_[old[0]];
  const bool labels = m_.tet_labels.size() == m_.tets.size();
  const uint32_t label = labels ? m_.tet_labels[old[0]] : 0;
  std::vector<uint32_t> verts;
  for (uint32_t t : old) verts.insert(verts.end(), m_.tets[t].begin(), m_.tets[t].end());
  for (const auto& f : fresh) {
    const double q = quality(f);
    std::array<Vec3, 4> x;
    for (int k = 0; k < 4; ++k) x[k] = m_.positions[f[k]];
    if (q <= 0 || q < std::min(worst, floor_of(x) / longest_edge(x))) return false;
  }
  std::sort(verts.begin(), verts.end());
  verts.erase(std::unique(verts.begin(), verts.end()), verts.end());
  capture_flip(verts, old);
  for (uint32_t t : old) {
    dead_[t] = 1;
    for (uint32_t w : m_.tets[t]) star_[w].erase(std::remove(star_[w].begin(), star_[w].end(), t), star_[w].end());
  }
  for (const auto& f : fresh) {
    const uint32_t t = static_cast<uint32_t>(m_.tets.size());
    m_.tets.push_back(f);
    region_.push_back(region);
    if (labels) m_.tet_labels.push_back(label);
    dead_.push_back(0);
    for (uint32_t w : f) star_[w].push_back(t);
  }
  for (uint32_t v : verts) changed_at(v);
  return true;
}

// The face of t opposite apex and the tet across it, (apex, x, y, z) and
// (far, x, y, z), become (apex, far, x, y), (apex, far, y, z), (apex, far, z, x).
bool Collapser::flip_23(uint32_t t, uint32_t apex) {
  const std::array<uint32_t, 3> f = opposite_face(m_.tets[t], apex);
  const int32_t u = tet_across(t, f[0], f[1], f[2]);
  if (u < 0) return false;
  uint32_t far = kPad;
  for (uint32_t w : m_.tets[static_cast<size_t>(u)])
    if (w != f[0] && w != f[1] && w != f[2]) far = w;
  if (far == kPad || edge_exists(apex, far)) return false;
  return replace_tets({t, static_cast<uint32_t>(u)},
                      {{apex, far, f[0], f[1]}, {apex, far, f[1], f[2]}, {apex, far, f[2], f[0]}});
}

}  // namespace detail

namespace {

// One flip on a whole mesh through a Collapser that collapses nothing.
template <class Flip>
Result<bool> one_flip(TetMesh& mesh, std::vector<uint32_t>& tet_region, const char* what, Flip flip) {
  if (tet_region.size() != mesh.tets.size())
    return make_error(ErrorCode::kInvalidOption, std::string(what) + ": tet_region has " +
                                                     std::to_string(tet_region.size()) + " entries for " +
                                                     std::to_string(mesh.tets.size()) + " tets");
  CollapseOptions none;
  none.min_edge_mm = none.min_edge_rel = none.min_angle_deg = 0;
  none.flips = false;
  detail::Collapser c(mesh, tet_region, none, nullptr);
  if (!flip(c)) return false;
  if (Status s = c.finish(); !s) return s.error();
  return true;
}

}  // namespace

Result<bool> flip_face(TetMesh& mesh, std::vector<uint32_t>& tet_region, uint32_t tet, int corner) {
  if (tet >= mesh.tets.size() || corner < 0 || corner > 3)
    return make_error(ErrorCode::kInvalidOption, "flip_face: tet " + std::to_string(tet) + " corner " +
                                                     std::to_string(corner) + " of " +
                                                     std::to_string(mesh.tets.size()) + " tets");
  const uint32_t apex = mesh.tets[tet][static_cast<size_t>(corner)];
  return one_flip(mesh, tet_region, "flip_face", [&](detail::Collapser& c) { return c.flip_23(tet, apex); });
}

Result<bool> remove_edge(TetMesh& mesh, std::vector<uint32_t>& tet_region, uint32_t a, uint32_t b) {
  if (a >= mesh.positions.size() || b >= mesh.positions.size() || a == b)
    return make_error(ErrorCode::kInvalidOption, "remove_edge: (" + std::to_string(a) + ", " + std::to_string(b) +
                                                     ") is not an edge of " +
                                                     std::to_string(mesh.positions.size()) + " vertices");
  return one_flip(mesh, tet_region, "remove_edge", [&](detail::Collapser& c) { return c.remove_edge(a, b); });
}

}  // namespace volseg::tet_edit
