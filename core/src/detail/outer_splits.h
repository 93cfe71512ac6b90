// Exact splits of long axis-parallel outer edges at needles, before the
// outer flips (outer_flips.h; core/src/outer_splits.cpp), and what both share.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "detail/vec3_ops.h"
#include "volseg/outer_flips.h"

namespace volseg::detail {

// An undirected edge's key, smaller end in the high half.
inline uint64_t surface_edge_key(uint32_t a, uint32_t b) {
  return (static_cast<uint64_t>(std::min(a, b)) << 32) | std::max(a, b);
}

// The smallest corner angle of triangle t, degrees.
inline double min_angle_deg(const std::vector<Vec3>& p, const Tri& t) {
  double smallest = 180;
  for (int k = 0; k < 3; ++k) {
    const Vec3& o = p[t[k]];
    const Vec3 u = sub(p[t[(k + 1) % 3]], o), w = sub(p[t[(k + 2) % 3]], o);
    smallest = std::min(smallest, std::atan2(norm(cross(u, w)), dot(u, w)) * 180 / 3.14159265358979323846);
  }
  return smallest;
}

// Splits each edge of an outer face of p with an angle below
// o.small_angle_deg that is parallel to a coordinate axis and has two outer
// faces of p, into pieces no longer than the face's height over it /
// tan(o.piece_angle_deg) (at most o.max_pieces), in `out`, a copy of p made
// only when there is such an edge: new local vertices exactly on the edge,
// appended to out.mesh.positions (not to global_vertex: the caller numbers
// them), the faces at it split into fans with the same label,
// face_neighbor, face_input and face_tet. Returns the vertices added; 0
// (out untouched) when there is none or p's per-face arrays do not match
// its faces.
size_t split_outer_strips(const Part& p, const OuterFlipOptions& o, Part& out);

}  // namespace volseg::detail
