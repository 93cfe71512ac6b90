// The cleanup that turns a proposal into valid parts (one face-connected
// solid per region, containing its boundary tets, with a closed 2-manifold
// boundary): connectivity repair (connectivity_repair.cpp) and per-vertex
// manifold repair (manifold_repair.cpp) alternate until both hold.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "partition/topology.h"
#include "partition/vertex_star.h"

namespace volseg::detail {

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
// With assignment_only, only unassigned and nonconforming tets: for a
// tet_region the cleanup has just settled on (its last round found one
// component per region and no non-manifold vertex), the rest is known.
Defects find_defects(const TetMesh& mesh, const TetTopology& topo, const std::vector<uint32_t>& tet_region,
                     bool assignment_only = false);


// (a) Islands to their neighbour, split boundary tets joined. Returns whether
// anything changed; tets whose split would give room go to `room`.
Result<bool> fix_connectivity(const TetMesh& mesh, const TetTopology& topo, std::vector<uint32_t>& tet_region,
                              CleanupStats& stats, std::vector<uint8_t>& join_flips, std::vector<uint32_t>& room,
                              Context& ctx);

// (b) Worklist of violating vertices until none is left. Returns whether
// anything changed. Vertices no local reassignment can fix are collected in
// `stuck` (with their stars' tets) and the result is kPartitionFailed.
Result<bool> fix_manifold(const TetMesh& mesh, const TetTopology& topo, std::vector<uint32_t>& tet_region,
                          CleanupStats& stats, bool first_round, Stuck& stuck, Context& ctx);

// Tets whose centroid split gives the cleanup room at a stuck vertex: the
// star's boundary tets (each leaves one boundary sub-tet and three free ones),
// or all its tets if none has a boundary face.
void room_at_vertex(const VertexStar& star, const TetTopology& topo, std::vector<uint32_t>& room);

}  // namespace volseg::detail
