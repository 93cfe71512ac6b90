// The inversion guard's tet test (smooth/tet_guard.h): its filtered sign is
// CGAL's exact one, and the tets it finds failing around moved vertices are
// exactly those a check of every tet of the mesh finds, on random moves.
#include "smooth/tet_guard.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <random>
#include <set>

#include "detail/vec3_ops.h"
#include "smooth/smoother.h"
#include "tet_grid.h"

namespace volseg::smooth {
namespace {

double det_of(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  return dot(sub(b, a), cross(sub(c, a), sub(d, a)));
}

TEST(SmoothTetGuard, FilteredSignIsTheExactSign) {
  std::mt19937_64 rng(25);
  std::uniform_int_distribution<int> lattice(-3, 3);
  std::uniform_real_distribution<double> unit(-1, 1);
  size_t positive = 0, flat = 0, disagree_in_floating_point = 0;
  for (int i = 0; i < 200000; ++i) {
    std::array<Vec3, 4> p;
    if (i % 2 == 0) {
      // Lattice points: many exactly flat tets.
      for (Vec3& x : p) x = {0.1 * lattice(rng), 0.1 * lattice(rng), 0.1 * lattice(rng)};
    } else {
      // Nearly flat: d on the plane of a, b, c (rounded), then nudged by 1e-18 .. 1e-12 along the normal.
      for (int k = 0; k < 3; ++k) p[k] = {1000 + unit(rng), 1000 + unit(rng), 1000 + unit(rng)};
      const double s = unit(rng), t = unit(rng);
      const Vec3 n = cross(sub(p[1], p[0]), sub(p[2], p[0]));
      const double nudge = std::pow(10.0, -18 + 6 * (0.5 + 0.5 * unit(rng))) * (unit(rng) < 0 ? -1 : 1);
      p[3] = add(add(p[0], add(scale(sub(p[1], p[0]), s), scale(sub(p[2], p[0]), t))), scale(n, nudge));
    }
    const double det = det_of(p[0], p[1], p[2], p[3]);
    const bool exact = positively_oriented(p[0], p[1], p[2], p[3]);
    ASSERT_EQ(positive_given_det(p[0], p[1], p[2], p[3], det), exact) << i;
    positive += exact;
    flat += det == 0;
    disagree_in_floating_point += (det > 0) != exact;
  }
  // The cases that need the exact predicate were there.
  EXPECT_GT(positive, 1000u);
  EXPECT_GT(flat, 1000u);
  EXPECT_GT(disagree_in_floating_point, 0u);
}

// Every tet with a corner in `moved` that the guard refuses at p, checked one by one.
std::set<std::array<uint32_t, 4>> full_check(const TetMesh& tets, const std::vector<Vec3>& p0,
                                             const std::vector<Vec3>& p, const std::vector<uint8_t>& moved,
                                             double ratio) {
  std::set<std::array<uint32_t, 4>> bad;
  for (const auto& q : tets.tets) {
    if (!moved[q[0]] && !moved[q[1]] && !moved[q[2]] && !moved[q[3]]) continue;
    const double vol0 = det_of(p0[q[0]], p0[q[1]], p0[q[2]], p0[q[3]]) / 6;
    const double vol = det_of(p[q[0]], p[q[1]], p[q[2]], p[q[3]]) / 6;
    if (!(vol > ratio * vol0 && positively_oriented(p[q[0]], p[q[1]], p[q[2]], p[q[3]]))) bad.insert(q);
  }
  return bad;
}

TEST(SmoothTetGuard, FailingAroundMovedVerticesIsTheFullCheck) {
  const test::TetGrid g = test::make_tet_grid(14, 14, 14);
  const std::vector<Vec3>& p0 = g.tets.positions;
  const size_t n = p0.size();
  const double ratio = 0.02;
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> unit(-1, 1);
  std::vector<uint8_t> movable(n);
  for (size_t v = 0; v < n; ++v) movable[v] = rng() % 3 != 0;
  TetGuard guard;
  guard.build(g.tets, p0, movable, ratio);
  std::vector<uint8_t> marks(n, 0);
  size_t refused = 0, accepted = 0;
  for (int round = 0; round < 60; ++round) {
    // Moves of every size: small, inverting, and onto a lattice neighbour (exactly flat tets).
    std::vector<Vec3> p = p0;
    std::vector<uint32_t> verts;
    std::vector<uint8_t> moved(n, 0);
    const double size = 0.05 * (1 + round % 20);
    for (uint32_t v = 0; v < n; ++v) {
      if (!movable[v] || rng() % 4 != 0) continue;
      if (rng() % 5 == 0) p[v] = add(p0[v], {double(rng() % 2), double(rng() % 2), 0});
      else p[v] = add(p0[v], {size * unit(rng), size * unit(rng), size * unit(rng)});
      verts.push_back(v);
      moved[v] = 1;
    }
    ASSERT_GT(verts.size(), 256u);  // enough for failing()'s parallel path
    const std::set<std::array<uint32_t, 4>> want = full_check(g.tets, p0, p, moved, ratio);
    for (bool parallel : {false, true}) {
      std::vector<uint32_t> bad;
      guard.failing(verts, p, marks, parallel, bad);
      std::set<std::array<uint32_t, 4>> got;
      for (uint32_t k : bad) got.insert(guard.tet(k).q);
      EXPECT_EQ(got.size(), bad.size()) << "a tet reported twice, round " << round;
      EXPECT_EQ(got, want) << "round " << round << (parallel ? " parallel" : " serial");
      EXPECT_EQ(std::count(marks.begin(), marks.end(), 0), static_cast<long>(n));
    }
    refused += want.size();
    size_t around = 0;
    for (const auto& q : g.tets.tets) around += moved[q[0]] || moved[q[1]] || moved[q[2]] || moved[q[3]];
    accepted += around - want.size();
  }
  EXPECT_GT(refused, 100u);
  EXPECT_GT(accepted, 100u);
}

}  // namespace
}  // namespace volseg::smooth
