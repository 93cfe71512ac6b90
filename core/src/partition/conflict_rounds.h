// The partition's first edit: tets forced into two regions (touching the
// inside of two patches) admit no valid part, so the edge between the two
// contacts is bisected, as stage 1 does for tets with two differently
// labelled faces (paper Fig. 4), round after round until none is left.
#pragma once

#include <cstdint>
#include <vector>

#include "partition/topology.h"

namespace volseg::detail {

// Bisects each conflict's edge (a, b), in the order of the conflicts' tets,
// then finds the conflicts of the tets that round split and repeats: the
// mesh, bit for bit, of bisect_edges and a full build_tet_topology per round,
// at the cost of the tets split rather than of the mesh. conflicts: those of
// build_tet_topology(mesh, ...). Returns the number of edges bisected;
// kPartitionFailed after max_rounds rounds with conflicts left, kInternal
// if a new tet touches two regions at one point. The caller rebuilds the
// topology afterwards (mesh.boundary is current, sorted by tet).
Result<size_t> bisect_conflicts(TetMesh& mesh, const Regions& regions, std::vector<Conflict> conflicts,
                                uint32_t max_rounds, Context& ctx);

}  // namespace volseg::detail
