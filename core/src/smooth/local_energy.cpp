#include "smooth/local_energy.h"

#include <algorithm>

namespace volseg::smooth {

void one_ring_energy(const IfaceMesh& m, const std::vector<Vec3>& q, uint32_t v, const Vec3& d, double gamma,
                     OneRingEnergy& out) {
  out.terms.clear();
  const Vec3& x = q[v];
  for (uint32_t k = m.tri_off[v]; k < m.tri_off[v + 1]; ++k) {
    const Tri& t = m.tris[m.tri_of[k]];
    const int c = t[0] == v ? 0 : (t[1] == v ? 1 : 2);
    const Vec3 a = sub(q[t[(c + 1) % 3]], x), b = sub(q[t[(c + 2) % 3]], x);
    out.terms.push_back({cross(a, b), cross(d, sub(a, b)), 0.5});
  }
  if (gamma == 0) return;
  out.terms.push_back({laplacian(m, q, v), scale(d, -1), gamma});
  for (uint32_t k = m.adj_off[v]; k < m.adj_off[v + 1]; ++k) {
    const uint32_t j = m.adj[k];
    if (m.colour[j] == kNone) continue;  // not free: no |d_j| term in Eq. 11
    const auto b = m.adj.begin() + m.adj_off[j], e = m.adj.begin() + m.adj_off[j + 1];
    const double w_jv = m.w[static_cast<size_t>(std::lower_bound(b, e, v) - m.adj.begin())];
    out.terms.push_back({laplacian(m, q, j), scale(d, w_jv), gamma});
  }
}

}  // namespace volseg::smooth
