// Cutting a set of tets exactly to a convex polyhedron given by its facets
// (tet_edit's plane cut, one facet after the other). Stage 4's carving cuts
// the material under a locking tet this way (extract/carve_cone.h decides
// what to cut and whether to keep it).
#pragma once

#include <cstdint>
#include <vector>

#include "volseg/context.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"
#include "tet_edit/feature_size.h"
#include "tet_edit/plane_cut.h"

namespace volseg::tet_edit {

struct ConvexCut {
  std::vector<uint32_t> inside;  // the tets left inside every facet (cut pieces included)
  size_t cuts = 0;               // facets that crossed a tet and were cut along
  size_t new_tets = 0;           // tets the cuts added, in the set and around it
};

// `inside` lists the tets of region `region`. Each facet (outward unit normal:
// x is inside when normal·(x - anchor) <= 0) that crosses one of them by more
// than feature.on_plane_mm is cut along (cut_region, with the feature size's
// snapping); after each facet the tets beyond it go to region `outside`. The
// tets left inside keep `region`. Stops early when nothing is left inside.
// records and scratch as for cut_region (both required: the carvings make
// many cuts on one mesh).
Result<ConvexCut> cut_to_convex(TetMesh& mesh, std::vector<uint32_t>& tet_region, uint32_t region,
                                uint32_t outside, std::vector<uint32_t> inside,
                                const std::vector<Plane>& facets, const FeatureSize& feature,
                                Context& ctx, BoundaryIndex& records, CutScratch& scratch);

}  // namespace volseg::tet_edit
