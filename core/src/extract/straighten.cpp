// Straightening (internal.h): interior interface vertices of the faces that
// block d slide until those faces clear d, every incident tet kept positive.
#include "extract/internal.h"

#include <algorithm>
#include <cmath>

namespace volseg::extract {
namespace {

class Straightener {
 public:
  Straightener(TetMesh& tets, const std::vector<uint32_t>& tet_region, const PartSet& set,
               uint32_t part, const std::vector<char>& in_r_part, const Vec3& d,
               const ExtractOptions& opt)
      : tets_(tets), tet_region_(tet_region), d_(d), rp_(set.parts[part].region),
        target_(2 * opt.min_clearance) {  // a margin over the filter's ε
    uint32_t regions = 0;  // every region with tets is a part
    for (const Part& q : set.parts) regions = std::max(regions, q.region + 1);
    in_r_.assign(regions, 0);
    movable_region_.assign(regions, 0);
    for (const Part& q : set.parts) {
      if (q.region >= regions) continue;
      if (q.index < in_r_part.size() && in_r_part[q.index]) in_r_[q.region] = 1;
      if (q.index == part || (q.index < in_r_part.size() && in_r_part[q.index]))
        movable_region_[q.region] = 1;
    }
  }
  double face_clearance(uint32_t t, int f) const { return tet_face_clearance(tets_, t, f, d_, -1.0); }
  bool blocking(uint32_t t, int f) const { return face_clearance(t, f) < target_; }
  // The vertices of the blocking faces that may move, with their stars.
  size_t collect(const std::vector<std::pair<uint32_t, int>>& faces, tet_edit::VertexStars& stars);
  // One round over the candidates; the vertices moved for the first time are counted.
  bool round(std::vector<char>& moved, size_t& moved_vertices);
  bool has_candidates() const { return !candidates_.empty(); }

 private:
  // face f of a tet of the part, against a part in place
  bool shared(uint32_t t, int f) const {
    const int32_t nb = tets_.neighbors[t][f];
    return tet_region_[t] == rp_ && nb >= 0 && in_r_[tet_region_[static_cast<size_t>(nb)]];
  }
  bool at(uint32_t t, int f, uint32_t v) const {
    const auto& tt = tets_.tets[t];
    return tt[kTetFace[f][0]] == v || tt[kTetFace[f][1]] == v || tt[kTetFace[f][2]] == v;
  }
  std::pair<int, double> score(const std::vector<uint32_t>& star, uint32_t v) const;
  std::vector<Vec3> move_directions(const std::vector<uint32_t>& star, uint32_t v) const;
  bool move(uint32_t v, const std::vector<uint32_t>& star);

  TetMesh& tets_;
  const std::vector<uint32_t>& tet_region_;
  const Vec3 d_;
  const uint32_t rp_;
  const double target_;
  std::vector<char> in_r_, movable_region_;
  std::vector<uint32_t> candidates_;
  std::vector<const std::vector<uint32_t>*> star_of_;  // per candidate: its tets
};

// Blocking faces at v and their worst clearance.
std::pair<int, double> Straightener::score(const std::vector<uint32_t>& star, uint32_t v) const {
  std::pair<int, double> sc{0, 1.0};
  for (const uint32_t t : star) {
    if (tet_region_[t] != rp_) continue;
    for (int f = 0; f < 4; ++f) {
      if (!shared(t, f) || !at(t, f, v)) continue;
      const double c = face_clearance(t, f);
      if (c < target_) ++sc.first;
      sc.second = std::min(sc.second, c);
    }
  }
  return sc;
}

size_t Straightener::collect(const std::vector<std::pair<uint32_t, int>>& faces,
                             tet_edit::VertexStars& stars) {
  size_t blocking_faces = 0;
  std::vector<char> seen(tets_.positions.size(), 0);
  for (const auto& [t, f] : faces) {
    if (!blocking(t, f)) continue;
    ++blocking_faces;
    for (int k = 0; k < 3; ++k) {
      const uint32_t v = tets_.tets[t][kTetFace[f][k]];
      if (seen[v] || stars.outer(v)) continue;
      seen[v] = 1;
      const std::vector<uint32_t>& star = stars.at(tets_, v, t);
      bool ok = true;  // only parts still in place may change
      for (size_t i = 0; i < star.size() && ok; ++i) ok = movable_region_[tet_region_[star[i]]] != 0;
      if (ok) candidates_.push_back(v), star_of_.push_back(&star);
    }
  }
  return blocking_faces;
}

// Move directions: along ±d, and across each blocking face at v.
std::vector<Vec3> Straightener::move_directions(const std::vector<uint32_t>& star, uint32_t v) const {
  std::vector<Vec3> dirs{d_, scale(d_, -1)};
  for (const uint32_t t : star) {
    if (tet_region_[t] != rp_) continue;
    for (int f = 0; f < 4; ++f) {
      if (!shared(t, f) || face_clearance(t, f) >= target_ || !at(t, f, v)) continue;
      const auto& tt = tets_.tets[t];
      const Vec3& a = tets_.positions[tt[kTetFace[f][0]]];
      Vec3 n = cross(sub(tets_.positions[tt[kTetFace[f][1]]], a), sub(tets_.positions[tt[kTetFace[f][2]]], a));
      if (normalize(n)) dirs.push_back(n), dirs.push_back(scale(n, -1));
    }
  }
  return dirs;
}

// v slides a fraction of its shortest edge, the smallest step that clears
// the most faces at it; every tet of its star stays positive. True if it moved.
bool Straightener::move(uint32_t v, const std::vector<uint32_t>& star) {
  const auto before = score(star, v);
  if (before.first == 0) return false;
  const Vec3 x = tets_.positions[v];
  double h = 1e300;
  std::vector<double> vol0;
  for (const uint32_t t : star) {
    vol0.push_back(tet_volume(tets_, t));
    for (uint32_t w : tets_.tets[t])
      if (w != v) h = std::min(h, norm(sub(tets_.positions[w], x)));
  }
  const std::vector<Vec3> dirs = move_directions(star, v);
  Vec3 best_x = x;
  std::pair<int, double> best = before;
  for (double step : {0.05, 0.1, 0.2, 0.3, 0.45, 0.6}) {
    for (const Vec3& m : dirs) {
      tets_.positions[v] = add(x, scale(m, step * h));
      bool positive = true;
      for (size_t i = 0; i < star.size() && positive; ++i)
        positive = tet_volume(tets_, star[i]) > 0.05 * std::fabs(vol0[i]);
      if (positive) {
        const auto sc = score(star, v);
        if (sc.first < best.first || (sc.first == best.first && sc.second > best.second + 1e-9))
          best = sc, best_x = tets_.positions[v];
      }
    }
    if (best.first == 0) break;  // the smallest move that clears every face here
  }
  tets_.positions[v] = best_x;
  return best_x != x;
}

bool Straightener::round(std::vector<char>& moved, size_t& moved_vertices) {
  bool changed = false;
  for (size_t c = 0; c < candidates_.size(); ++c) {
    const uint32_t v = candidates_[c];
    if (!move(v, *star_of_[c])) continue;
    changed = true;
    if (!moved[v]) moved[v] = 1, ++moved_vertices;
  }
  return changed;
}

}  // namespace

StraightenResult straighten_part(TetMesh& tets, const std::vector<uint32_t>& tet_region,
                                 tet_edit::VertexStars& stars, const PartSet& set, uint32_t part,
                                 const std::vector<char>& in_r_part, const Vec3& d,
                                 const ExtractOptions& opt) {
  StraightenResult out;
  Straightener st(tets, tet_region, set, part, in_r_part, d, opt);
  // The part's faces against parts in place, as (tet, local face): from the
  // part's mesh, not a pass over the tets (same order as such a pass).
  const std::vector<std::pair<uint32_t, int>> faces = shared_tet_faces(tets, set, part, in_r_part);
  out.blocking_before = st.collect(faces, stars);
  out.blocking_after = out.blocking_before;
  if (!st.has_candidates()) return out;
  std::vector<char> moved(tets.positions.size(), 0);
  for (int round = 0; round < 6; ++round)
    if (!st.round(moved, out.moved_vertices)) break;
  out.blocking_after = 0;
  for (const auto& [t, f] : faces)
    if (st.blocking(t, f)) ++out.blocking_after;
  return out;
}

}  // namespace volseg::extract
