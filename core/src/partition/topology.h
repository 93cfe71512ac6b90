// The partition stage's view of the tet mesh: vertex stars, the region each
// boundary tet must keep, and the tets the surface forces into a region (or
// into two: conflicts). Built once per version of the mesh.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "volseg/context.h"
#include "volseg/regions.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"

namespace volseg::detail {

inline constexpr uint32_t kNoRegion = 0xFFFFFFFFu;
inline constexpr uint32_t kOutside = kNoRegion - 1;  // region of the virtual outside cell of a star
inline constexpr uint32_t kLoop = kNoRegion - 2;  // vertex_region of a surface vertex on a loop

// A tet that would have to belong to two regions: its surface contact
// includes a face, an edge or a vertex inside region_a's patch and one inside
// region_b's. Bisecting the edge (a, b) separates the two contacts.
struct Conflict {
  uint32_t tet = 0;
  uint32_t a = 0, b = 0;  // tet vertices touching region_a's and region_b's contact
  uint32_t region_a = 0, region_b = 0;
};

struct TetTopology {
  uint32_t num_regions = 0;
  std::vector<uint32_t> star_start, star_tets;  // tets around each vertex, ascending (CSR)
  std::vector<uint32_t> boundary_region;        // #T region of the tet's boundary faces, or kNoRegion
  // #T region the tet must take, or kNoRegion: that of its boundary faces, or
  // of a surface vertex or edge inside one region's patch that it touches
  // (any other region there would put more than two faces of the part's
  // boundary on that edge, or split the part's boundary at that vertex).
  std::vector<uint32_t> fixed;
  std::vector<uint32_t> region_fixed_count;     // #regions tets with a boundary face of each region
  std::vector<Conflict> conflicts;              // tets forced into two regions (fixed: kNoRegion)
  // #V kNoRegion off the surface, the region of a vertex inside one patch, kLoop on a loop.
  std::vector<uint32_t> vertex_region;
  std::vector<uint64_t> surface_edges;  // sorted keys (min << 32 | max) of the boundary faces' edges

  uint32_t star_size(uint32_t v) const { return star_start[v + 1] - star_start[v]; }
  bool on_surface(uint32_t v) const { return vertex_region[v] != kNoRegion; }
  bool is_surface_edge(uint32_t a, uint32_t b) const;
};

// How much of the neighbour table build_tet_topology checks: kMutual, that
// every neighbour names the tet back (a random read per tet face, a third of
// the build at 1M tets); kIndices, only sizes, indices and the open faces' count,
// for the partition's rebuilds after its own edits (tet_edit keeps the
// neighbours mutual, and tests/tet_edit check that it does).
enum class AdjacencyCheck { kMutual, kIndices };

// Checks that tets, surface faces and regions fit together (sizes, indices,
// boundary faces on open tet faces) and builds the vertex stars and the
// forced regions. Errors are kInternal: stage 1 broke an invariant.
Result<TetTopology> build_tet_topology(const TetMesh& mesh, size_t num_input_faces, const Regions& regions,
                                       AdjacencyCheck adjacency = AdjacencyCheck::kMutual);

double tet_face_area(const TetMesh& mesh, uint32_t tet, int local_face);

}  // namespace volseg::detail
