// Each interface vertex's |H| A_v as surface_metrics (metrics.h) sums it: used
// by monotone.cpp to find which moves raised an interface's mean |H|.
#include <algorithm>
#include <cmath>

#include "detail/vec3_ops.h"
#include "smooth/interface_mesh.h"

namespace volseg::smooth {

std::vector<double> vertex_abs_h(const IfaceMesh& m, const std::vector<Vec3>& pos) {
  const size_t n = m.global.size();
  std::vector<Vec3> lap(n, Vec3{0, 0, 0});
  std::vector<double> area(n, 0), h(n, -1);
  for (const Tri& t : m.tris) {
    const Vec3* p[3] = {&pos[m.global[t[0]]], &pos[m.global[t[1]]], &pos[m.global[t[2]]]};
    const double a = tri_area(*p[0], *p[1], *p[2]);
    for (int k = 0; k < 3; ++k) area[t[k]] += a / 3;
    if (a <= 0) continue;
    for (int k = 0; k < 3; ++k) {
      const int i = (k + 1) % 3, j = (k + 2) % 3;
      const Vec3 ei = sub(*p[i], *p[k]), ej = sub(*p[j], *p[k]);
      const double cot = dot(ei, ej) / norm(cross(ei, ej));
      const Vec3 d = scale(sub(*p[j], *p[i]), 0.5 * cot);
      lap[t[i]] = add(lap[t[i]], d);
      lap[t[j]] = sub(lap[t[j]], d);
    }
  }
  // Boundary as surface_metrics has it: an edge not used by exactly two triangles.
  std::vector<uint8_t> uses(m.adj.size(), 0), boundary(n, 0);
  for (const Tri& t : m.tris)
    for (int k = 0; k < 3; ++k) {
      const uint32_t u = std::min(t[k], t[(k + 1) % 3]), v = std::max(t[k], t[(k + 1) % 3]);
      const auto b = m.adj.begin() + m.adj_off[u], e = m.adj.begin() + m.adj_off[u + 1];
      uint8_t& c = uses[std::lower_bound(b, e, v) - m.adj.begin()];
      c = static_cast<uint8_t>(std::min(c + 1, 3));
    }
  for (uint32_t v = 0; v < n; ++v)
    for (uint32_t k = m.adj_off[v]; k < m.adj_off[v + 1]; ++k)
      if (v < m.adj[k] && uses[k] != 2) boundary[v] = 1, boundary[m.adj[k]] = 1;
  for (uint32_t v = 0; v < n; ++v)
    if (!boundary[v] && area[v] > 0) h[v] = norm(lap[v]) / 2;
  return h;
}

}  // namespace volseg::smooth
