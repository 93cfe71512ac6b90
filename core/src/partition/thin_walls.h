// The partition's thickness step (issue 21, docs/method-partition.md "Wall
// thickness under the patches"): where another part's tets reach closer than
// the minimum wall thickness to a region's painted faces, deep in the solid
// (far from that part's own paint), they go to the region, so that no part is
// a thin skin under its own patch. §3.3's thickness rule keeps a thickness;
// this step makes one.
#pragma once

#include <cstdint>
#include <vector>

#include "partition/patch_hulls.h"
#include "partition/topology.h"
#include "volseg/context.h"
#include "volseg/regions.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"

namespace volseg::detail {

struct ThinWallStats {
  uint64_t ray_tets = 0;    // tets the rays entered, counted per ray
  uint64_t moved_tets = 0;  // tets given to the region whose paint they were too close to
};

// Mirrors the wall-thickness measure (thickness.h, Fig. 20): from points on
// every boundary face of region r at least min_thickness_mm (along the
// surface edges) from r's loops, at most min_thickness_mm apart, a ray runs
// along the face's inward normal for min_thickness_mm, tet by tet (the
// measure's samples start at that distance too, by default). Every tet it
// enters that is in another
// region s and not forced (topo.fixed) is claimed for r, unless one of s's
// own rays enters it too (the donor keeps what its own paint needs); of
// several regions the one whose ray enters it least deep claims it. A ray
// stops at the outer surface and at a tet forced into another region (the
// paint itself is that close: nothing behind it would help). The claims are
// decided on the partition as given; the claimed tets then move as fronts
// grown from their claimants' parts (a tet moves once it shares a face with
// its claimant), so a move never makes an island of the claimant. The tets
// move whole: the mesh is not changed, only tet_region (a cut of the moved
// tets at 1.05 min_thickness_mm, tried, lost the LQFP's plan and added tets:
// docs/method-partition.md). A donor may still be left disconnected or a
// vertex non-manifold: the cleanup must run after this. min_thickness_mm <= 0:
// nothing moves. With hulls (patch_hulls.h), a region claims only the tets
// its hull admits: a small patch's part grows within its hull.
Status thicken_thin_walls(const TetMesh& mesh, const TetTopology& topo, const Regions& regions,
                          double min_thickness_mm, std::vector<uint32_t>& tet_region, ThinWallStats& stats,
                          Context& ctx, const std::vector<PatchHull>* hulls = nullptr);

}  // namespace volseg::detail
