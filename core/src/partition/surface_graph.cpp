#include "partition/surface_graph.h"

#include <algorithm>
#include <limits>
#include <queue>
#include <utility>

#include "detail/vec3_ops.h"

namespace volseg::detail {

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

}  // namespace volseg::detail
