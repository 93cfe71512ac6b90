// Eqs. 9-11 of §3.3 on one interface: the Laplacian vector d_i, its weights,
// and the fitness f* = A + gamma * sum |d_i|.
#include <algorithm>
#include <cmath>

#include "detail/vec3_ops.h"
#include "smooth/interface_mesh.h"

namespace volseg::smooth {

// Eq. 9: d_v = sum_j w_vj v_j - v_v with the normalised weights of Eq. 10.
Vec3 laplacian(const IfaceMesh& m, const std::vector<Vec3>& p, uint32_t v) {
  const uint32_t b = m.adj_off[v], e = m.adj_off[v + 1];
  Vec3 c{0, 0, 0};
  for (uint32_t k = b; k < e; ++k) c = add(c, scale(p[m.adj[k]], m.w[k]));
  return sub(c, p[v]);
}

// Eq. 10 for the free vertices: omega = 1 (the paper), or omega_ij = cot a +
// cot b of the corners facing edge ij (the area gradient's weights), clamped
// at 0 so each d stays a step towards a convex combination of neighbours.
void set_weights(IfaceMesh& m, const std::vector<Vec3>& p, LaplacianWeights kind) {
  for (uint32_t v : m.free) {
    const uint32_t b = m.adj_off[v], e = m.adj_off[v + 1];
    double sum = 0;
    for (uint32_t k = b; k < e; ++k) {
      double om = 1;
      if (kind == LaplacianWeights::kCotangent) {
        om = 0;
        for (uint32_t o : m.opposite[k]) {
          if (o == kNone) continue;
          const Vec3 a = sub(p[v], p[o]), c = sub(p[m.adj[k]], p[o]);
          const double s = norm(cross(a, c));
          if (s > 0) om += dot(a, c) / s;
        }
        om = std::max(om, 0.0);
      }
      m.w[k] = om;
      sum += om;
    }
    for (uint32_t k = b; k < e; ++k) m.w[k] = sum > 0 ? m.w[k] / sum : 1.0 / (e - b);
  }
}

// Eq. 11: f* = A + gamma * sum |d_i|, d_i on the given (candidate) positions,
// summed over the free vertices (fixed ones have no gene and a boundary-biased d).
double fitness(const IfaceMesh& m, const std::vector<Vec3>& p, double gamma) {
  double a = 0;
  for (const Tri& t : m.tris) a += tri_area(p[t[0]], p[t[1]], p[t[2]]);
  double l = 0;
  for (uint32_t v : m.free) l += norm(laplacian(m, p, v));
  return a + gamma * l;
}

// Each local vertex's share of surface_metrics' (metrics.h) Σ |H| A_v: the

}  // namespace volseg::smooth
