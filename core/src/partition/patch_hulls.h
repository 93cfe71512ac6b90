// The convex hulls of the small painted patches, which bound their regions
// in the harmonic proposal and the thickness step when
// PartitionOptions::small_patch_volume > 0 (docs/method-partition.md, "Small
// patches bounded to their hulls"). A CAD pin or contact merged into its body has a patch whose
// loop lies on the body's faces; the random walker's region of it reaches
// 1-4 mm past that patch into the body (the DIP socket's legs 2-3.5 mm above
// their loop's plane, its contacts 1-4 mm around their bore), where no
// direction takes it out. Inside the convex hull of its own painting the part
// leaves as the painting does.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "partition/topology.h"
#include "volseg/mesh.h"
#include "volseg/tet_mesh.h"

namespace volseg::detail {

// Where two bounded hulls overlap, the plane between their paintings that
// parts them: this region's hull is cut back to u·p <= t (one of its planes),
// the other's to u·p >= t. u is the difference of the two paintings' pulls
// (the other's minus this one's: a pin's leg pulls down, its contact up), t
// halfway between this painting's highest and the other's lowest point along u.
struct HullSeparator {
  uint32_t other = 0;
  Vec3 u{0, 0, 1};
  double t = 0;
};

// A region's bound: the hull's facet planes (unit outward normal n, offset d:
// inside where n·p <= d + tol) and their box. Unbounded regions have none.
struct PatchHull {
  bool bounded = false;
  std::vector<std::array<double, 4>> planes;  // n[0], n[1], n[2], d
  Vec3 lo{0, 0, 0}, hi{0, 0, 0};
  double tol = 0;
  double volume = 0;
  // The painting's pull: its area-weighted mean outward normal (unit; zero
  // when the normals cancel), and its separators from the overlapping hulls.
  Vec3 pull{0, 0, 0};
  std::vector<HullSeparator> separators;

  bool contains(const Vec3& p) const;
  // All four corners inside (the tet is, the hull being convex); true when unbounded.
  bool contains_tet(const TetMesh& mesh, uint32_t tet) const;
};

// Whether region r may take the non-forced tet, by the tet's centroid: a
// small patch's hull is its region's, so inside one only the bounded regions
// whose hulls hold it may, and outside all of them only the unbounded ones
// (a body's tets inside a pin's hull, under the pin's, would lock it in).
// Without hulls, every region may.
bool admits(const std::vector<PatchHull>* hulls, uint32_t r, const TetMesh& mesh, uint32_t tet);

// Per region (topo.num_regions): the convex hull of the corners of its
// boundary faces (its painting on the tet mesh) and of the same corners moved
// depth_mm along each face's inward normal (the wall the thickness step grows
// under the paint: a flat label's hull is then the prism behind it), bounded
// when it holds at most max_volume_fraction of the mesh's volume. The large
// patches of an organic model's painting stay unbounded, as does every
// region when there is only one or max_volume_fraction is 0 (nothing is built).
// Two bounded hulls whose boxes overlap are parted when their pulls differ
// and a plane across the difference has each painting on its own side (a
// random walker's mix of a leg and its contact under the body would lock both).
std::vector<PatchHull> small_patch_hulls(const TetMesh& mesh, const TetTopology& topo, double depth_mm,
                                         double max_volume_fraction);

}  // namespace volseg::detail
