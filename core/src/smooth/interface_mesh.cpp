// An interface's local surface mesh: local ids, CSR one-rings, uniform
// Eq. 10 weights, and the corners facing each edge (for cotangent weights).
#include <algorithm>
#include <utility>

#include "smooth/interface_mesh.h"

namespace volseg::smooth {

void build_iface_mesh(const std::vector<Tri>& triangles, std::vector<uint32_t>& local_of, IfaceMesh& m) {
  for (const Tri& t : triangles) {
    Tri l;
    for (int k = 0; k < 3; ++k) {
      uint32_t& id = local_of[t[k]];
      if (id == kNone) {
        id = static_cast<uint32_t>(m.global.size());
        m.global.push_back(t[k]);
      }
      l[k] = id;
    }
    m.tris.push_back(l);
  }
  for (uint32_t g : m.global) local_of[g] = kNone;
  const size_t n = m.global.size();
  m.tri_off.assign(n + 1, 0);
  for (const Tri& t : m.tris)
    for (uint32_t v : t) m.tri_off[v + 1]++;
  for (size_t v = 0; v < n; ++v) m.tri_off[v + 1] += m.tri_off[v];
  m.tri_of.resize(m.tri_off[n]);
  {
    std::vector<uint32_t> fill(m.tri_off.begin(), m.tri_off.end() - 1);
    for (uint32_t f = 0; f < m.tris.size(); ++f)
      for (uint32_t v : m.tris[f]) m.tri_of[fill[v]++] = f;
  }
  std::vector<std::pair<uint32_t, uint32_t>> e;
  e.reserve(m.tris.size() * 6);
  for (const Tri& t : m.tris)
    for (int k = 0; k < 3; ++k) {
      e.emplace_back(t[k], t[(k + 1) % 3]);
      e.emplace_back(t[(k + 1) % 3], t[k]);
    }
  std::sort(e.begin(), e.end());
  e.erase(std::unique(e.begin(), e.end()), e.end());
  m.adj_off.assign(n + 1, 0);
  for (const auto& [u, v] : e) m.adj_off[u + 1]++;
  for (size_t v = 0; v < n; ++v) m.adj_off[v + 1] += m.adj_off[v];
  m.adj.resize(e.size());
  for (size_t k = 0; k < e.size(); ++k) m.adj[k] = e[k].second;
  m.w.assign(e.size(), 0);
  for (uint32_t v = 0; v < n; ++v)
    for (uint32_t k = m.adj_off[v]; k < m.adj_off[v + 1]; ++k) m.w[k] = 1.0 / (m.adj_off[v + 1] - m.adj_off[v]);
  m.opposite.assign(e.size(), {kNone, kNone});
  auto entry = [&](uint32_t u, uint32_t v) {
    const auto b = m.adj.begin() + m.adj_off[u], en = m.adj.begin() + m.adj_off[u + 1];
    return static_cast<size_t>(std::lower_bound(b, en, v) - m.adj.begin());
  };
  for (const Tri& t : m.tris)
    for (int k = 0; k < 3; ++k) {
      const uint32_t u = t[k], v = t[(k + 1) % 3], o = t[(k + 2) % 3];
      for (size_t idx : {entry(u, v), entry(v, u)}) {
        auto& slot = m.opposite[idx];
        (slot[0] == kNone ? slot[0] : slot[1]) = o;  // a non-manifold edge keeps two corners
      }
    }
}

}  // namespace volseg::smooth
