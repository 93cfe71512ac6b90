// Tet-mesh editing layer: the 1-to-4 split of tets at their centroids (the
// partition cleanup's refinement where no reassignment can work).
#pragma once

#include <cstdint>
#include <vector>

#include "volseg/tet_mesh.h"

namespace volseg::tet_edit {

// Splits each listed tet (duplicates ignored) into four around its centroid:
// sub-tet k is the parent with vertex k moved to the centroid, so it keeps
// the parent's face k and its orientation. Neighbours, boundary faces and
// tet labels stay consistent (each boundary face moves to its sub-tet, the
// other three sub-tets are interior); new vertices and tets are appended.
// tet_region grows with the mesh, children taking their parent's region.
// Returns the number of tets split.
size_t split_at_centroids(TetMesh& mesh, std::vector<uint32_t> tets, std::vector<uint32_t>& tet_region);

}  // namespace volseg::tet_edit
