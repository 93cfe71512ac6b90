// Coplanar edge flips on the parts' outer surfaces (parts.h flip_outer_faces).
//
// An edge whose two part faces are both outer faces has every tet around it
// in that part (a part surface is a 2-manifold), so no other part and no
// interface sees it: flipping it changes one part's triangulation only. The
// flip is made only when the four points are exactly coplanar and the quad
// is strictly convex (CGAL's exact predicates), so the two new triangles
// cover exactly the two old ones: the outer surface, every volume and every
// interface stay what they were. Lawson's flips with the min-angle rule
// [Lawson 1977] then give each coplanar patch the triangulation of its own
// vertices that maximises the smallest angle. Before, per part, the long
// axis-parallel outer edges of its needles may be split exactly
// (outer_splits.cpp), kept only when the part then flips to fewer needles.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <unordered_map>
#include <vector>

#include <tbb/parallel_for.h>

#include "detail/vec3_ops.h"
#include "detail/outer_splits.h"
#include "volseg/outer_flips.h"

namespace volseg {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using P3 = K::Point_3;

using detail::min_angle_deg;

uint64_t edge_key(uint32_t a, uint32_t b) { return detail::surface_edge_key(a, b); }

// The two faces of each edge: kNoFace for a second face not yet seen, kMany
// on an edge of more than two faces (never flipped).
constexpr uint32_t kNoFace = 0xFFFFFFFFu, kMany = 0xFFFFFFFEu;
using EdgeFaces = std::unordered_map<uint64_t, std::array<uint32_t, 2>>;

EdgeFaces edge_faces(const TriMesh& m) {
  EdgeFaces e;
  e.reserve(m.triangles.size() * 2);
  for (uint32_t f = 0; f < m.triangles.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      auto [it, fresh] = e.try_emplace(edge_key(m.triangles[f][k], m.triangles[f][(k + 1) % 3]),
                                       std::array<uint32_t, 2>{f, kNoFace});
      if (!fresh) it->second[1] = it->second[1] == kNoFace ? f : kMany;
    }
  return e;
}

void replace_face(EdgeFaces& e, uint32_t a, uint32_t b, uint32_t from, uint32_t to) {
  auto& fs = e.at(edge_key(a, b));
  (fs[0] == from ? fs[0] : fs[1]) = to;
}

// The corner of t after a (t names a), and the one after that.
bool next_is(const Tri& t, uint32_t a, uint32_t b) {
  for (int k = 0; k < 3; ++k)
    if (t[k] == a) return t[(k + 1) % 3] == b;
  return false;
}
uint32_t third(const Tri& t, uint32_t a, uint32_t b) {
  for (uint32_t v : t)
    if (v != a && v != b) return v;
  return a;
}

class PartFlipper {
 public:
  PartFlipper(Part& part, double improvement_deg)
      : part_(part), m_(part.mesh), gain_(improvement_deg), edges_(edge_faces(part.mesh)) {}

  size_t run() {
    std::vector<uint64_t> stack;
    for (const auto& [key, fs] : edges_) stack.push_back(key);
    std::sort(stack.begin(), stack.end());  // deterministic order
    size_t flips = 0;
    while (!stack.empty()) {
      const uint64_t key = stack.back();
      stack.pop_back();
      if (try_flip(key, stack)) ++flips;
    }
    return flips;
  }

 private:
  P3 point(uint32_t v) const { return P3(m_.positions[v][0], m_.positions[v][1], m_.positions[v][2]); }

  bool outer_pair(uint32_t f, uint32_t g) const {
    return g < kMany && part_.face_neighbor[f] < 0 && part_.face_neighbor[g] < 0 &&
           (m_.face_labels.empty() || m_.face_labels[f] == m_.face_labels[g]);
  }

  // The quad a d b c of four coplanar points strictly convex: c and d on
  // either side of ab, a and b on either side of cd.
  bool convex(uint32_t a, uint32_t b, uint32_t c, uint32_t d) const {
    const P3 pa = point(a), pb = point(b), pc = point(c), pd = point(d);
    if (CGAL::collinear(pa, pb, pc) || CGAL::collinear(pc, pd, pa) || CGAL::collinear(pc, pd, pb))
      return false;
    return CGAL::coplanar_orientation(pa, pb, pc, pd) == CGAL::NEGATIVE &&
           CGAL::coplanar_orientation(pc, pd, pa, pb) == CGAL::NEGATIVE;
  }

  bool try_flip(uint64_t key, std::vector<uint64_t>& stack) {
    const auto it = edges_.find(key);
    if (it == edges_.end()) return false;
    uint32_t f = it->second[0], g = it->second[1];
    if (!outer_pair(f, g)) return false;
    uint32_t a = static_cast<uint32_t>(key >> 32), b = static_cast<uint32_t>(key);
    if (!next_is(m_.triangles[f], a, b)) std::swap(f, g);  // f = (a, b, c), g = (b, a, d)
    if (!next_is(m_.triangles[f], a, b) || !next_is(m_.triangles[g], b, a)) return false;
    const uint32_t c = third(m_.triangles[f], a, b), d = third(m_.triangles[g], a, b);
    if (c == d || edges_.count(edge_key(c, d))) return false;
    if (CGAL::orientation(point(a), point(b), point(c), point(d)) != CGAL::COPLANAR) return false;
    const Tri nf{a, d, c}, ng{d, b, c};
    const double before = std::min(min_angle_deg(m_.positions, m_.triangles[f]),
                                   min_angle_deg(m_.positions, m_.triangles[g]));
    const double after = std::min(min_angle_deg(m_.positions, nf), min_angle_deg(m_.positions, ng));
    if (!(after > before + gain_) || !convex(a, b, c, d)) return false;
    m_.triangles[f] = nf;
    m_.triangles[g] = ng;
    edges_.erase(key);
    edges_[edge_key(c, d)] = {f, g};
    replace_face(edges_, a, d, g, f);
    replace_face(edges_, b, c, f, g);
    for (uint64_t k : {edge_key(a, d), edge_key(d, b), edge_key(b, c), edge_key(c, a)})
      stack.push_back(k);
    return true;
  }

  Part& part_;
  TriMesh& m_;
  double gain_;
  EdgeFaces edges_;
};

// One part: split (when kept) and flipped.
OuterFlipStats flip_part(Part& p, const OuterFlipOptions& o) {
  auto small = [&](const Part& q) {
    size_t n = 0;
    for (const Tri& t : q.mesh.triangles) n += min_angle_deg(q.mesh.positions, t) < o.small_angle_deg;
    return n;
  };
  OuterFlipStats s;
  s.small_angle_before = small(p);
  Part split;
  const size_t added = o.split_strips && s.small_angle_before > 0 ? detail::split_outer_strips(p, o, split) : 0;
  s.flips = PartFlipper(p, o.min_improvement_deg).run();
  s.small_angle_after = small(p);
  if (added > 0) {
    const size_t flips = PartFlipper(split, o.min_improvement_deg).run();
    if (const size_t after = small(split); after < s.small_angle_after) {
      p = std::move(split);
      s.flips = flips, s.split_vertices = added, s.small_angle_after = after;
    }
  }
  return s;
}

}  // namespace

OuterFlipStats flip_outer_faces(PartSet& set, const OuterFlipOptions& options) {
  std::vector<OuterFlipStats> per(set.parts.size());  // parts are independent
  tbb::parallel_for(size_t{0}, set.parts.size(), [&](size_t i) {
    if (set.parts[i].face_neighbor.size() == set.parts[i].mesh.triangles.size())
      per[i] = flip_part(set.parts[i], options);
  });
  OuterFlipStats s;
  for (size_t i = 0; i < per.size(); ++i) {
    s.flips += per[i].flips;
    s.split_vertices += per[i].split_vertices;
    s.small_angle_before += per[i].small_angle_before;
    s.small_angle_after += per[i].small_angle_after;
    Part& p = set.parts[i];  // the splits' vertices: numbered after the tet mesh's
    for (size_t v = p.global_vertex.size(); v < p.mesh.positions.size(); ++v) {
      p.global_vertex.push_back(static_cast<uint32_t>(set.positions.size()));
      set.positions.push_back(p.mesh.positions[v]);
    }
  }
  return s;
}

}  // namespace volseg
