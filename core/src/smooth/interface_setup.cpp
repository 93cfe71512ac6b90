// Each interface's smoothing setup: its local mesh, the components that
// must be kept (no fixed vertex: they would shrink to a point), its vertex
// counts and the distance along it from its outer loop (frozen-band stats).
#include <functional>
#include <limits>
#include <queue>
#include <utility>

#include "smooth/smoother.h"

namespace volseg::smooth {

void Smoother::build_interface(size_t i, std::vector<uint32_t>& local_of) {
  IfaceMesh& m = ifaces_[i];
  build_iface_mesh(ps_.interfaces[i].triangles, local_of, m);
  const size_t n = m.global.size();

  InterfaceSmoothStats& s = stats_.interfaces[i];
  s.a = ps_.interfaces[i].a;
  s.b = ps_.interfaces[i].b;
  s.vertices = n;
  // Components without a fixed vertex would shrink to a point (a minimal
  // surface without boundary): keep them.
  std::vector<uint32_t> comp(n, kNone);
  for (uint32_t s0 = 0; s0 < n; ++s0) {
    if (comp[s0] != kNone) continue;
    std::vector<uint32_t> stack{s0}, members;
    comp[s0] = s0;
    bool anchored = false;
    while (!stack.empty()) {
      const uint32_t v = stack.back();
      stack.pop_back();
      members.push_back(v);
      if (role_[m.global[v]] != kFree) anchored = true;
      for (uint32_t k = m.adj_off[v]; k < m.adj_off[v + 1]; ++k)
        if (comp[m.adj[k]] == kNone) comp[m.adj[k]] = s0, stack.push_back(m.adj[k]);
    }
    if (!anchored)
      for (uint32_t v : members) role_[m.global[v]] = kKept;
  }
  for (uint32_t v = 0; v < n; ++v) {
    const uint8_t r = role_[m.global[v]];
    if (r == kFree) m.free.push_back(v);
    if (r == kOuter) s.outer_vertices++;
    if (r == kJunctionCurve || r == kJunctionFixed) s.junction_vertices++;
    if (r == kKept || r == kFrozen) s.kept_vertices++;
  }
  s.free_vertices = m.free.size();
  if (o_.method == SmoothMethod::kDifferentialEvolution && o_.de_scope == DeScope::kVertex) colour_free_vertices(m);
  // Distance along the interface from its outer loop (Dijkstra over edges).
  m.loop_dist.assign(n, std::numeric_limits<double>::infinity());
  using QE = std::pair<double, uint32_t>;
  std::priority_queue<QE, std::vector<QE>, std::greater<>> q;
  for (uint32_t v = 0; v < n; ++v)
    if (role_[m.global[v]] == kOuter) m.loop_dist[v] = 0, q.emplace(0.0, v);
  while (!q.empty()) {
    auto [d, v] = q.top();
    q.pop();
    if (d > m.loop_dist[v]) continue;
    for (uint32_t k = m.adj_off[v]; k < m.adj_off[v + 1]; ++k) {
      const uint32_t w = m.adj[k];
      const double nd = d + norm(sub(pos_[m.global[w]], pos_[m.global[v]]));
      if (nd < m.loop_dist[w]) m.loop_dist[w] = nd, q.emplace(nd, w);
    }
  }
}

}  // namespace volseg::smooth
