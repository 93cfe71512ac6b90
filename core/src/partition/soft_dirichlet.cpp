#include "partition/soft_dirichlet.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "detail/vec3_ops.h"
#include "partition/surface_graph.h"

namespace volseg::detail {

std::vector<std::vector<double>> soft_region_data(const TetMesh& m, const TetTopology& topo, double tau) {
  const uint32_t K = topo.num_regions;
  const size_t nv = m.positions.size();
  // Regions around each surface vertex (of its boundary faces).
  std::vector<std::vector<uint32_t>> around(nv);
  for (const BoundaryFace& b : m.boundary)
    for (int k = 0; k < 3; ++k) {
      auto& list = around[m.tets[b.tet][kTetFace[b.local][k]]];
      const uint32_t r = topo.boundary_region[b.tet];
      if (std::find(list.begin(), list.end(), r) == list.end()) list.push_back(r);
    }
  const SurfaceGraph g = surface_graph(m);
  std::vector<std::vector<double>> signed_d(K);
  for (uint32_t r = 0; r < K; ++r) {
    std::vector<uint32_t> loop;
    for (uint32_t v = 0; v < nv; ++v)
      if (around[v].size() > 1 && std::find(around[v].begin(), around[v].end(), r) != around[v].end())
        loop.push_back(v);
    signed_d[r] = distances(g, loop);
    for (uint32_t v = 0; v < nv; ++v) {
      if (around[v].empty()) continue;
      const bool inside = std::find(around[v].begin(), around[v].end(), r) != around[v].end();
      double& d = signed_d[r][v];
      if (!std::isfinite(d)) d = inside ? 1e300 : -1e300;  // no loop: indicator
      else if (!inside) d = -d;
    }
  }
  std::vector<std::vector<double>> out(K, std::vector<double>(nv, 0.0));
  for (uint32_t v = 0; v < nv; ++v) {
    if (around[v].empty()) continue;
    double top = -std::numeric_limits<double>::infinity();
    for (uint32_t r = 0; r < K; ++r) top = std::max(top, signed_d[r][v]);
    double sum = 0;
    for (uint32_t r = 0; r < K; ++r) sum += out[r][v] = std::exp((signed_d[r][v] - top) / tau);
    for (uint32_t r = 0; r < K; ++r) out[r][v] /= sum;
  }
  return out;
}

}  // namespace volseg::detail
