// Forced tets past a small patch's hull (patch_hulls.h), made smaller. A tet
// touching a patch's interior vertex must take that patch's region
// (topology.h), and on a coarse mesh it reaches a tet's size past the patch:
// the DIP socket's leg collars are 0.4 mm wide annuli under 1.7 mm tets, whose
// forced tets reach up to 0.5 mm past their loop into the body and lock the
// legs in it.
#pragma once

#include <cstdint>
#include <vector>

#include "partition/patch_hulls.h"
#include "partition/topology.h"
#include "volseg/context.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"

namespace volseg::detail {

// One pass: bisects every interior edge of a forced tet of a bounded region
// that joins a corner inside the region's hull to one outside it (a pass
// halves how far such a tet reaches). Only interior edges: the surface and
// its regions stay as they are, and a child has a subset of its parent's
// surface contacts, so no conflict appears. The topology must be rebuilt
// after. Returns the number of edges bisected.
size_t refine_forced_to_hulls(TetMesh& mesh, const TetTopology& topo, const std::vector<PatchHull>& hulls);

// Cuts every tet that straddles the plane parting two bounded hulls
// (HullSeparator) within the two hulls' boxes exactly along it (tet_edit's
// plane cut; a cut point within 1 µm of an edge's end goes through the end),
// so that the tets there, forced ones included, lie on one side each and
// the two parts meet in that plane instead of a tet-sized staircase (a leg
// moving down and its contact moving up lock each other on one). No vertex
// moves: the surface and its regions stay as they are, and a child touches
// the surface only where its parent did or on its parent's surface edges.
// The topology must be rebuilt after. Returns the number of tets added.
Result<size_t> cut_at_separators(TetMesh& mesh, const std::vector<PatchHull>& hulls, Context& ctx);

}  // namespace volseg::detail
