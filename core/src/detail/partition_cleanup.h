// Shared tet-mesh topology for the partition stage, and the cleanup that
// turns a proposal into valid parts (one face-connected solid per region,
// containing its boundary tets, with a closed 2-manifold boundary).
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

// Checks that tets, surface faces and regions fit together (sizes, indices,
// boundary faces on open tet faces) and builds the vertex stars and the
// forced regions. Errors are kInternal: stage 1 broke an invariant.
Result<TetTopology> build_tet_topology(const TetMesh& mesh, size_t num_input_faces, const Regions& regions);

// Conforming bisection of each edge (p, q) with every tet around it (the
// child keeping p replaces the tet, the one keeping q is appended); boundary
// faces through the edge are halved and both halves keep their input face.
// Edges whose tets another bisection in the same call already changed are
// skipped, as are edges no longer in the mesh. Rebuilds neighbours, boundary
// records and tet labels; `tet_region`, if given, grows with the mesh (children
// take their parent's region). Returns the number of edges bisected.
size_t bisect_edges(TetMesh& mesh, const std::vector<std::pair<uint32_t, uint32_t>>& edges,
                    std::vector<uint32_t>* tet_region = nullptr);

// Bisects the listed edges until each is gone (several passes: bisect_edges
// skips edges next to one it just split). Returns the number bisected.
size_t bisect_all(TetMesh& mesh, const std::vector<std::pair<uint32_t, uint32_t>>& edges,
                  std::vector<uint32_t>* tet_region = nullptr);

// The edges whose bisection leaves the star of v touching the surface only
// where v itself does: every edge from v to a surface vertex that is not a
// surface edge, and, for v on the surface, every edge of v's link from a
// vertex off the surface to one on it. The tets around v then carry only the
// contacts of v's own surface neighbourhood, and their forced cells no
// longer meet across v's link (see docs/method-partition.md).
void star_split_edges(const TetMesh& mesh, const TetTopology& topo, uint32_t v,
                      std::vector<std::pair<uint32_t, uint32_t>>& out);

double tet_face_area(const TetMesh& mesh, uint32_t tet, int local_face);

// The cells around one vertex: its tets, plus one virtual "outside" cell
// adjacent to the tets' boundary faces through the vertex. Two cells are
// adjacent when they share a face containing the vertex.
struct VertexStar {
  std::vector<uint32_t> tets;                // star tets, ascending
  std::vector<std::array<int32_t, 3>> adj;   // per tet: the cells across its 3 faces through v
  std::vector<int32_t> outside_adj;          // tets adjacent to the outside cell
  bool has_outside = false;                  // the outside cell is index tets.size()
  uint32_t num_cells() const { return static_cast<uint32_t>(tets.size()) + (has_outside ? 1 : 0); }
};
void build_vertex_star(const TetMesh& mesh, const TetTopology& topo, uint32_t v, VertexStar& star);

// First region whose cells, or whose complement's cells, are not face-connected
// in the star of v (the part's boundary is then not a disk at v); kNoRegion if
// none. `cell_region` is scratch.
uint32_t star_violation(const VertexStar& star, const std::vector<uint32_t>& tet_region,
                        std::vector<uint32_t>& cell_region);

// Splits each listed tet (duplicates ignored) into four around its centroid:
// sub-tet k is the parent with vertex k moved to the centroid, so it keeps
// the parent's face k and its orientation. Neighbours, boundary faces and
// tet labels stay consistent (each boundary face moves to its sub-tet, the
// other three sub-tets are interior); new vertices and tets are appended.
// tet_region grows with the mesh, children taking their parent's region.
// Returns the number of tets split.
size_t split_at_centroids(TetMesh& mesh, std::vector<uint32_t> tets, std::vector<uint32_t>& tet_region);

struct CleanupStats {
  uint64_t island_tets = 0, islands = 0;
  uint64_t join_tets = 0, joins = 0;
  uint64_t manifold_tets = 0, manifold_fixes = 0;
  uint64_t initial_nonmanifold_vertices = 0;
  uint32_t rounds = 0;
};

// Where the cleanup is stuck for lack of free tets, and what refinement may
// give it room.
struct Stuck {
  std::vector<uint32_t> vertices;  // vertices no reassignment makes manifold (star_split_edges)
  std::vector<uint32_t> tets;      // tets whose split_at_centroids() gives room
  void clear() { vertices.clear(), tets.clear(); }
};

// tet_region must have every tet assigned and the fixed tets in their region.
// Alternates (a) connectivity (islands to their best neighbour, split boundary
// tets joined by cheapest paths) and (b) per-vertex manifold repair until both
// hold, at most max_rounds times; fails with kPartitionFailed naming the
// vertex / region it could not fix. When the failure is for lack of free
// tets (boundary tets of other regions wall a piece in, or fix a vertex's
// star), `stuck` says where.
Status cleanup_partition(const TetMesh& mesh, const TetTopology& topo, uint32_t max_rounds,
                         std::vector<uint32_t>& tet_region, CleanupStats& stats, Stuck& stuck, Context& ctx);

struct Defects {
  uint64_t unassigned = 0, nonconforming = 0, extra_components = 0, nonmanifold_vertices = 0;
  std::string first;  // description of the first defect found
};
Defects find_defects(const TetMesh& mesh, const TetTopology& topo, const std::vector<uint32_t>& tet_region);

}  // namespace volseg::detail
