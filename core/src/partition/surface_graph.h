// The outer surface of a tet mesh as a vertex graph, and distances along its
// edges (used by soft_dirichlet's signed loop distances and thin_walls' rays).
#pragma once

#include <cstdint>
#include <vector>

#include "volseg/tet_mesh.h"

namespace volseg::detail {

// Surface vertex graph from the boundary faces (CSR, each edge both ways).
struct SurfaceGraph {
  std::vector<uint32_t> start, to;
  std::vector<double> len;
};

SurfaceGraph surface_graph(const TetMesh& m);

// Distances along the graph from the sources (multi-source Dijkstra); +inf
// where no source is reached (vertices off the surface among them).
std::vector<double> distances(const SurfaceGraph& g, const std::vector<uint32_t>& sources);

}  // namespace volseg::detail
