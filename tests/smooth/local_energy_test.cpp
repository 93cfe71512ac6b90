// The per-vertex DE's incremental energy (smooth/local_energy.h) against
// Eq. 11 recomputed over the whole interface, and the colouring that lets
// vertices of one class move side by side (smooth/vertex_colouring.cpp).
#include "smooth/local_energy.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <set>

#include "grid_scene.h"
#include "smooth/interface_mesh.h"

namespace volseg::smooth {
namespace {

// The oblique staircase of smooth_test as one interface mesh, positions
// jittered (random moves), the vertices off its boundary free.
struct Case {
  IfaceMesh m;
  std::vector<Vec3> q;
};

Case staircase(LaplacianWeights weights, uint64_t seed) {
  const int n = 10;
  const double c = 0.5 * n * (1 + 0.6 + 0.3);
  const test::GridScene s = test::partition_grid(
      test::make_tet_grid(n, n, n), [c](const Vec3& p) { return p[0] + 0.6 * p[1] + 0.3 * p[2] < c ? 0u : 1u; },
      {0, 1});
  Case k;
  EXPECT_EQ(s.ps.interfaces.size(), 1u);
  std::vector<uint32_t> local_of(s.ps.positions.size(), kNone);
  build_iface_mesh(s.ps.interfaces[0].triangles, local_of, k.m);
  // Free: every vertex not on an edge used by one triangle only.
  std::map<std::pair<uint32_t, uint32_t>, int> uses;
  for (const Tri& t : k.m.tris)
    for (int e = 0; e < 3; ++e) uses[{std::min(t[e], t[(e + 1) % 3]), std::max(t[e], t[(e + 1) % 3])}]++;
  std::set<uint32_t> boundary;
  for (const auto& [e, u] : uses)
    if (u != 2) boundary.insert(e.first), boundary.insert(e.second);
  for (uint32_t v = 0; v < k.m.global.size(); ++v)
    if (!boundary.count(v)) k.m.free.push_back(v);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> jitter(-0.3, 0.3);
  for (uint32_t g : k.m.global) {
    Vec3 p = s.ps.positions[g];
    for (double& x : p) x += jitter(rng);
    k.q.push_back(p);
  }
  set_weights(k.m, k.q, weights);
  colour_free_vertices(k.m);
  return k;
}

TEST(SmoothLocalEnergy, EqualsTheWholeInterfaceRecomputedAfterRandomMoves) {
  for (LaplacianWeights weights : {LaplacianWeights::kUniform, LaplacianWeights::kCotangent}) {
    Case k = staircase(weights, 3);
    ASSERT_GT(k.m.free.size(), 50u);
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> alpha01(0, 2);
    OneRingEnergy e;
    for (int trial = 0; trial < 300; ++trial) {
      const uint32_t v = k.m.free[rng() % k.m.free.size()];
      const Vec3 d = laplacian(k.m, k.q, v);
      const double gamma = trial % 3 == 0 ? 0.0 : 0.1 * (1 + trial % 7);
      one_ring_energy(k.m, k.q, v, d, gamma, e);
      const double alpha = alpha01(rng);
      const double f0 = fitness(k.m, k.q, gamma);
      std::vector<Vec3> moved = k.q;
      moved[v] = add(k.q[v], scale(d, alpha));
      const double f1 = fitness(k.m, moved, gamma);
      ASSERT_NEAR(e(alpha) - e(0), f1 - f0, 1e-10 * f0) << "vertex " << v << " alpha " << alpha;
      // A random move of the vertex itself, so the next trials start elsewhere.
      if (trial % 2) k.q[v] = moved[v];
    }
  }
}

TEST(SmoothLocalEnergy, OneColourClassMovedAtOnceChangesEq11ByTheSumOfItsVertices) {
  Case k = staircase(LaplacianWeights::kUniform, 5);
  const size_t colours = k.m.colour_off.size() - 1;
  ASSERT_GT(colours, 1u);
  EXPECT_EQ(k.m.by_colour.size(), k.m.free.size());
  std::set<uint32_t> is_free(k.m.free.begin(), k.m.free.end());
  // No two vertices of one colour are neighbours or share a free neighbour.
  for (uint32_t v : k.m.free)
    for (uint32_t a = k.m.adj_off[v]; a < k.m.adj_off[v + 1]; ++a) {
      const uint32_t j = k.m.adj[a];
      EXPECT_NE(k.m.colour[j], k.m.colour[v]) << v << " " << j;
      if (!is_free.count(j)) continue;
      for (uint32_t b = k.m.adj_off[j]; b < k.m.adj_off[j + 1]; ++b)
        if (k.m.adj[b] != v) {
          EXPECT_NE(k.m.colour[k.m.adj[b]], k.m.colour[v]) << v << " via " << j;
        }
    }
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> alpha02(0, 2);
  OneRingEnergy e;
  for (size_t c = 0; c < colours; ++c) {
    std::vector<Vec3> moved = k.q;
    double sum = 0;
    for (uint32_t i = k.m.colour_off[c]; i < k.m.colour_off[c + 1]; ++i) {
      const uint32_t v = k.m.by_colour[i];
      EXPECT_EQ(k.m.colour[v], c);
      const Vec3 d = laplacian(k.m, k.q, v);
      one_ring_energy(k.m, k.q, v, d, 0.1, e);
      const double alpha = alpha02(rng);
      sum += e(alpha) - e(0);
      moved[v] = add(k.q[v], scale(d, alpha));
    }
    const double f0 = fitness(k.m, k.q, 0.1);
    EXPECT_NEAR(fitness(k.m, moved, 0.1) - f0, sum, 1e-10 * f0) << "colour " << c;
  }
}

}  // namespace
}  // namespace volseg::smooth
