#include "partition/rim_refinement.h"

#include <algorithm>
#include <utility>

#include "tet_edit/edge_bisection.h"

namespace volseg::detail {
namespace {

// The interface edges with exactly one end on the surface, each once.
std::vector<std::pair<uint32_t, uint32_t>> rim_edges(const TetMesh& m, const std::vector<uint8_t>& on_surface,
                                                     const std::vector<uint32_t>& region) {
  std::vector<std::pair<uint32_t, uint32_t>> out;
  for (uint32_t t = 0; t < m.tets.size(); ++t) {
    for (int f = 0; f < 4; ++f) {
      const int32_t n = m.neighbors[t][f];
      if (n < 0 || static_cast<uint32_t>(n) < t || region[n] == region[t]) continue;
      for (int k = 0; k < 3; ++k) {
        uint32_t a = m.tets[t][kTetFace[f][k]], b = m.tets[t][kTetFace[f][(k + 1) % 3]];
        if (on_surface[a] == on_surface[b]) continue;
        out.push_back({std::min(a, b), std::max(a, b)});
      }
    }
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

}  // namespace

uint64_t refine_interface_rims(TetMesh& m, const TetTopology& topo, std::vector<uint32_t>& region, uint32_t levels) {
  std::vector<uint8_t> on_surface(m.positions.size(), 0);
  for (uint32_t v = 0; v < m.positions.size(); ++v) on_surface[v] = topo.on_surface(v);
  if (m.neighbors.size() != m.tets.size()) build_neighbors(m);
  uint64_t split = 0;
  for (uint32_t level = 0; level < levels; ++level) {
    const auto edges = rim_edges(m, on_surface, region);
    if (edges.empty()) break;
    split += tet_edit::bisect_all(m, edges, &region);
    on_surface.resize(m.positions.size(), 0);  // midpoints of interior edges are interior
  }
  return split;
}

}  // namespace volseg::detail
