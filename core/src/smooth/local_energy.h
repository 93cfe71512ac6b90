// The part of Eq. 11 that one vertex's gene changes (the incremental energy of
// the per-vertex DE). Moving free vertex v to q_v + alpha d changes only
//   the areas of its triangles:  A_t(alpha) = |A x B + alpha d x (A - B)| / 2,
//     A, B the other two corners relative to q_v (the alpha^2 term is d x d = 0);
//   |d_v|:                       |lap_v - alpha d|;
//   |d_j| of each free neighbour: |lap_j + alpha w_jv d|,
// all norms of affine functions of alpha: E_v(alpha) = sum_k c_k |u_k + alpha w_k|,
// convex in alpha, and f*(alpha) - f*(0) = E_v(alpha) - E_v(0) exactly (in
// exact arithmetic). Vertices of one colour (vertex_colouring.cpp) share no
// term, so their changes add up.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "smooth/interface_mesh.h"

namespace volseg::smooth {

struct OneRingEnergy {
  struct Term {
    Vec3 u, w;
    double c;
  };
  std::vector<Term> terms;

  double operator()(double alpha) const {
    double e = 0;
    for (const Term& t : terms) {
      const double x = t.u[0] + alpha * t.w[0], y = t.u[1] + alpha * t.w[1], z = t.u[2] + alpha * t.w[2];
      e += t.c * std::sqrt(x * x + y * y + z * z);
    }
    return e;
  }
};

// The terms of free local vertex v moved along d from q (local positions of
// m, weights m.w as they are); replaces out.terms.
void one_ring_energy(const IfaceMesh& m, const std::vector<Vec3>& q, uint32_t v, const Vec3& d, double gamma,
                     OneRingEnergy& out);

}  // namespace volseg::smooth
