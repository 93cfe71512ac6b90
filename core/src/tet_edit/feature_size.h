// The tet-mesh editing layer's minimum feature size (issue 21, docs/method.md
// "Minimum feature size"). A cut that would put a new vertex on an edge within
// ε of one of its ends puts it at that end instead: the end is taken as on the
// cut surface (it does not move), so no edge shorter than ε and no tet flatter
// than the ratio ε / edge length is made by the cut, and the outer surface
// stays exactly the input surface (no vertex moves). The cut surface then
// leaves the plane by at most ε at the snapped vertices.
//
// Used by every plane cut (tet_edit/plane_cut.cpp: stage 4's bi-splits and
// carving, and the split's trial ranking). The other editors bisect edges at
// their midpoints (discretize's multi-label split, partition cleanup), which
// is never within ε of an end unless the edge is shorter than 2ε.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "volseg/mesh.h"
#include "volseg/tet_mesh.h"

namespace volseg::tet_edit {

struct FeatureSize {
  double on_plane_mm = 0;  // vertices this close to a cut plane are on it
  double edge_rel = 0;     // a cut point within this fraction of its edge's length of an end ...
  double min_mm = 0;       // ... or within this distance (mm) snaps to that end
  FeatureSize() = default;
  // A plane tolerance alone (no snapping along edges): the cut is exact.
  FeatureSize(double on_plane) : on_plane_mm(on_plane) {}  // NOLINT: implicit on purpose
  FeatureSize(double on_plane, double rel, double mm) : on_plane_mm(on_plane), edge_rel(rel), min_mm(mm) {}
  bool snaps_along_edges() const { return edge_rel > 0 || min_mm > 0; }
};

// The end of edge (a, b) that its cut point (sides sa, sb of opposite strict
// signs, the plane's signed distances) lies within the feature size of: 0 for
// a, 1 for b, -1 for neither.
int snap_end(const Vec3& a, const Vec3& b, double sa, double sb, const FeatureSize& f);

// Applies snap_end to every edge of `tets` crossing strictly: side(v) reads a
// vertex's side, set_zero(v) puts it on the plane. An end put on the plane
// uncrosses the edges through it, so one pass in the tets' order suffices;
// the result depends only on that order. Returns the vertices snapped.
template <class Side, class SetZero>
size_t snap_crossings(const TetMesh& m, const std::vector<uint32_t>& tets, const FeatureSize& f,
                      Side side, SetZero set_zero) {
  if (!f.snaps_along_edges()) return 0;
  static constexpr int kEdge[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};
  size_t snapped = 0;
  for (uint32_t t : tets)
    for (const auto& e : kEdge) {
      const uint32_t a = m.tets[t][e[0]], b = m.tets[t][e[1]];
      const double sa = side(a), sb = side(b);
      if (!((sa < 0 && sb > 0) || (sa > 0 && sb < 0))) continue;
      const int end = snap_end(m.positions[a], m.positions[b], sa, sb, f);
      if (end < 0) continue;
      set_zero(end == 0 ? a : b);
      ++snapped;
    }
  return snapped;
}

}  // namespace volseg::tet_edit
