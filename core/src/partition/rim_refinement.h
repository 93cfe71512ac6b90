// Rim refinement of level-set interfaces (issue 21, docs/method.md "Smooth
// interfaces"): the interface meets the outer surface on the painted loop,
// which zigzags along input edges, so the interface triangles touching the
// loop must fold to follow it. Bisecting the interface edges that run from
// the loop into the solid narrows that ring of triangles (each level halves
// it) and gives §3.3 free vertices next to the loop, so the zigzag fades out
// within a narrow band instead of folding whole tet-sized triangles.
#pragma once

#include <cstdint>
#include <vector>

#include "partition/topology.h"
#include "volseg/tet_mesh.h"

namespace volseg::detail {

// levels times: every edge of an interface face (a tet face between two
// regions) with exactly one end on the outer surface is bisected at its
// midpoint with every tet around it (tet_edit::bisect_all; children keep
// their parent's region). The outer surface is untouched (no edge of it is
// split) and so is every part's shape: only its tets are subdivided. topo:
// of the mesh before; tet_region grows with the mesh. Returns the edges split.
uint64_t refine_interface_rims(TetMesh& mesh, const TetTopology& topo, std::vector<uint32_t>& tet_region,
                               uint32_t levels);

}  // namespace volseg::detail
