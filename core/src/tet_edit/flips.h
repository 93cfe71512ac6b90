// Flips inside one region of a tet mesh (issue 21): the editing layer's
// changes of connectivity that move no vertex. The collapse step uses them
// to make a refused collapse legal (tet_edit/collapse.h, CollapseOptions::flips);
// these entry points run one flip on a whole mesh (tests, tools).
//
// A flip replaces a cluster of tets by others filling exactly the same
// space, and is made only when
//   - every tet of the cluster is of one region (and one tet label), so no
//     interface face and no outer face is inside it: the faces on its rim,
//     which the new tets keep, are the only ones that may be part faces;
//   - every new tet is positive (CGAL's exact orientation predicate) and no
//     flatter than 1e-6 of its longest edge, or than the flattest old tet
//     (the collapse's floor, collapse_flatness.cpp);
//   - no new edge (or, for three tets, the new face) is already in the mesh.
// The flips:
//   - 2-3: two tets (a, x, y, z), (b, x, y, z) across face xyz become the
//     three around the new edge ab (flips.cpp);
//   - edge removal, n-to-2n-4: the n tets around an interior edge ab, 3 ≤ n
//     ≤ 10, become two fans, from a and from b, over a triangulation of its
//     ring of vertices, the one whose worst tet is best (Shewchuk's dynamic
//     program, "Two Discrete Optimization Algorithms for the Topological
//     Improvement of Tetrahedral Meshes"; n = 3 is the 3-2 flip, n = 4 the
//     4-4 flip) (edge_removal.cpp).
#pragma once

#include <cstdint>
#include <vector>

#include "volseg/result.h"
#include "volseg/tet_mesh.h"

namespace volseg::tet_edit {

// The 2-3 flip of the face of tet `tet` opposite its corner `corner` (0-3).
// True when made (tets, tet_region, tet_labels and the boundary records
// compacted, neighbours rebuilt), false when a rule refuses it.
Result<bool> flip_face(TetMesh& mesh, std::vector<uint32_t>& tet_region, uint32_t tet, int corner);

// Removes the edge (a, b) by the best n-to-2n-4 flip; true when made.
Result<bool> remove_edge(TetMesh& mesh, std::vector<uint32_t>& tet_region, uint32_t a, uint32_t b);

}  // namespace volseg::tet_edit
