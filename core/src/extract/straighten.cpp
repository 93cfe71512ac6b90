#include "extract/internal.h"

#include <algorithm>
#include <cmath>

namespace volseg::extract {

StraightenResult straighten_part(TetMesh& tets, const std::vector<uint32_t>& tet_region,
                                 tet_edit::VertexStars& stars, const PartSet& set, uint32_t part,
                                 const std::vector<char>& in_r_part, const Vec3& d,
                                 const ExtractOptions& opt) {
  StraightenResult out;
  const uint32_t rp = set.parts[part].region;
  uint32_t regions = 0;  // every region with tets is a part
  for (const Part& q : set.parts) regions = std::max(regions, q.region + 1);
  std::vector<char> in_r(regions, 0), movable_region(regions, 0);
  for (const Part& q : set.parts) {
    if (q.region >= regions) continue;
    if (q.index < in_r_part.size() && in_r_part[q.index]) in_r[q.region] = 1;
    if (q.index == part || (q.index < in_r_part.size() && in_r_part[q.index]))
      movable_region[q.region] = 1;
  }
  const size_t nv = tets.positions.size();
  const double target = 2 * opt.min_clearance;  // a margin over the filter's ε
  auto face_clearance = [&](uint32_t t, int f) { return tet_face_clearance(tets, t, f, d, -1.0); };
  auto shared = [&](uint32_t t, int f) {  // face f of a tet of the part, against a part in place
    const int32_t nb = tets.neighbors[t][f];
    return tet_region[t] == rp && nb >= 0 && in_r[tet_region[static_cast<size_t>(nb)]];
  };
  // Blocking faces at v and their worst clearance.
  auto score = [&](const std::vector<uint32_t>& star, uint32_t v) {
    std::pair<int, double> sc{0, 1.0};
    for (const uint32_t t : star) {
      if (tet_region[t] != rp) continue;
      for (int f = 0; f < 4; ++f) {
        if (!shared(t, f)) continue;
        const auto& tt = tets.tets[t];
        if (tt[kTetFace[f][0]] != v && tt[kTetFace[f][1]] != v && tt[kTetFace[f][2]] != v) continue;
        const double c = face_clearance(t, f);
        if (c < target) ++sc.first;
        sc.second = std::min(sc.second, c);
      }
    }
    return sc;
  };
  // The part's faces against parts in place, as (tet, local face): from the
  // part's mesh, not a pass over the tets (same order as such a pass).
  const std::vector<std::pair<uint32_t, int>> faces = shared_tet_faces(tets, set, part, in_r_part);
  std::vector<uint32_t> candidates;
  std::vector<const std::vector<uint32_t>*> star_of;  // per candidate: its tets
  {
    std::vector<char> seen(nv, 0);
    for (const auto& [t, f] : faces) {
      {
        if (face_clearance(t, f) >= target) continue;
        ++out.blocking_before;
        for (int k = 0; k < 3; ++k) {
          const uint32_t v = tets.tets[t][kTetFace[f][k]];
          if (seen[v] || stars.outer(v)) continue;
          seen[v] = 1;
          const std::vector<uint32_t>& star = stars.at(tets, v, t);
          bool ok = true;  // only parts still in place may change
          for (size_t i = 0; i < star.size() && ok; ++i) ok = movable_region[tet_region[star[i]]] != 0;
          if (ok) candidates.push_back(v), star_of.push_back(&star);
        }
      }
    }
  }
  out.blocking_after = out.blocking_before;
  if (candidates.empty()) return out;
  std::vector<char> moved(nv, 0);
  for (int round = 0; round < 6; ++round) {
    bool changed = false;
    for (size_t c = 0; c < candidates.size(); ++c) {
      const uint32_t v = candidates[c];
      const std::vector<uint32_t>& star = *star_of[c];
      const auto before = score(star, v);
      if (before.first == 0) continue;
      const Vec3 x = tets.positions[v];
      double h = 1e300;
      std::vector<double> vol0;
      for (const uint32_t t : star) {
        vol0.push_back(tet_volume(tets, t));
        for (uint32_t w : tets.tets[t])
          if (w != v) h = std::min(h, norm(sub(tets.positions[w], x)));
      }
      // Move directions: along ±d, and across each blocking face at v.
      std::vector<Vec3> dirs{d, scale(d, -1)};
      for (const uint32_t t : star) {
        if (tet_region[t] != rp) continue;
        for (int f = 0; f < 4; ++f) {
          if (!shared(t, f) || face_clearance(t, f) >= target) continue;
          const auto& tt = tets.tets[t];
          if (tt[kTetFace[f][0]] != v && tt[kTetFace[f][1]] != v && tt[kTetFace[f][2]] != v) continue;
          const Vec3& a = tets.positions[tt[kTetFace[f][0]]];
          Vec3 n = cross(sub(tets.positions[tt[kTetFace[f][1]]], a), sub(tets.positions[tt[kTetFace[f][2]]], a));
          if (normalize(n)) dirs.push_back(n), dirs.push_back(scale(n, -1));
        }
      }
      Vec3 best_x = x;
      std::pair<int, double> best = before;
      for (double step : {0.05, 0.1, 0.2, 0.3, 0.45, 0.6}) {
        for (const Vec3& m : dirs) {
          tets.positions[v] = add(x, scale(m, step * h));
          bool positive = true;
          for (size_t i = 0; i < star.size() && positive; ++i)
            positive = tet_volume(tets, star[i]) > 0.05 * std::fabs(vol0[i]);
          if (positive) {
            const auto sc = score(star, v);
            if (sc.first < best.first || (sc.first == best.first && sc.second > best.second + 1e-9))
              best = sc, best_x = tets.positions[v];
          }
        }
        if (best.first == 0) break;  // the smallest move that clears every face here
      }
      tets.positions[v] = best_x;
      if (best_x != x) {
        changed = true;
        if (!moved[v]) moved[v] = 1, ++out.moved_vertices;
      }
    }
    if (!changed) break;
  }
  out.blocking_after = 0;
  for (const auto& [t, f] : faces)
    if (face_clearance(t, f) < target) ++out.blocking_after;
  return out;
}

}  // namespace volseg::extract
