#include "partition/soft_dirichlet.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <utility>

#include "detail/vec3_ops.h"

namespace volseg::detail {
namespace {

// Surface vertex graph from the boundary faces (CSR, each edge both ways).
struct SurfaceGraph {
  std::vector<uint32_t> start, to;
  std::vector<double> len;
};

SurfaceGraph surface_graph(const TetMesh& m) {
  std::vector<std::pair<uint32_t, uint32_t>> e;
  e.reserve(6 * m.boundary.size());
  for (const BoundaryFace& b : m.boundary)
    for (int k = 0; k < 3; ++k) {
      const uint32_t u = m.tets[b.tet][kTetFace[b.local][k]], v = m.tets[b.tet][kTetFace[b.local][(k + 1) % 3]];
      e.push_back({u, v}), e.push_back({v, u});
    }
  std::sort(e.begin(), e.end());
  e.erase(std::unique(e.begin(), e.end()), e.end());
  SurfaceGraph g;
  g.start.assign(m.positions.size() + 1, 0);
  for (const auto& [u, v] : e) ++g.start[u + 1];
  for (size_t v = 0; v < m.positions.size(); ++v) g.start[v + 1] += g.start[v];
  for (const auto& [u, v] : e) g.to.push_back(v), g.len.push_back(norm(sub(m.positions[u], m.positions[v])));
  return g;
}

// Distances along the graph from the sources (multi-source Dijkstra).
std::vector<double> distances(const SurfaceGraph& g, const std::vector<uint32_t>& sources) {
  std::vector<double> d(g.start.size() - 1, std::numeric_limits<double>::infinity());
  using Item = std::pair<double, uint32_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> q;
  for (uint32_t s : sources) d[s] = 0, q.push({0, s});
  while (!q.empty()) {
    const auto [du, u] = q.top();
    q.pop();
    if (du > d[u]) continue;
    for (uint32_t k = g.start[u]; k < g.start[u + 1]; ++k)
      if (du + g.len[k] < d[g.to[k]]) d[g.to[k]] = du + g.len[k], q.push({d[g.to[k]], g.to[k]});
  }
  return d;
}

}  // namespace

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
