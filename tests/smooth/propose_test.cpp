// The DE proposals of both scopes (SmoothOptions::de_scope: kInterface, the
// default, and kVertex): the same positions on one thread as on all, the
// thickness bound kept; and a measurement of one against the other.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdio>

#include "grid_scene.h"
#include "test_support.h"
#include "volseg/metrics.h"
#include "volseg/smooth.h"

namespace volseg {
namespace {

// Three parts around a tilted axis (a junction curve) on an n^3 grid.
test::GridScene sectors(int n) {
  const double m = 0.5 * n;
  return test::partition_grid(test::make_tet_grid(n, n, n), [m](const Vec3& p) {
    const double a = std::atan2(p[1] - m + 0.3 * (p[2] - m), p[0] - m);
    return a < -1.0 ? 0u : (a < 1.3 ? 1u : 2u);
  }, {0, 1, 2});
}

class SmoothDeScope : public ::testing::TestWithParam<DeScope> {};

TEST_P(SmoothDeScope, SamePositionsOnOneThreadAndOnAll) {
  // Large enough that kVertex's colour classes are split between threads (> 32 vertices).
  const test::GridScene s = sectors(28);
  SmoothOptions o;
  o.de_scope = GetParam();
  o.min_thickness_mm = 1.5;
  Context ctx;
  Result<SmoothResult> one = make_error(ErrorCode::kInternal, "not run");
  {
    tbb::global_control only(tbb::global_control::max_allowed_parallelism, 1);
    one = smooth_interfaces(s.g.tets, s.ps, s.g.input, o, ctx);
  }
  auto all = smooth_interfaces(s.g.tets, s.ps, s.g.input, o, ctx);
  o.parallel = false;
  auto serial = smooth_interfaces(s.g.tets, s.ps, s.g.input, o, ctx);
  ASSERT_TRUE(one.ok() && all.ok() && serial.ok());
  EXPECT_GT(all->stats.iterations, 1u);
  EXPECT_EQ(one->positions, all->positions);
  EXPECT_EQ(serial->positions, all->positions);
  EXPECT_EQ(one->stats.fitness, all->stats.fitness);
  EXPECT_EQ(one->stats.fitness_evaluations, all->stats.fitness_evaluations);
  size_t moved = 0;
  for (size_t v = 0; v < s.ps.positions.size(); ++v) moved += all->positions[v] != s.ps.positions[v];
  EXPECT_GT(moved, 500u);
}

TEST_P(SmoothDeScope, ThicknessBoundHolds) {
  // A minimum thicker than the grid step: many interface vertices start too close.
  const test::GridScene s = sectors(14);
  for (bool literal : {false, true}) {
    SmoothOptions o;
    o.de_scope = GetParam();
    o.min_thickness_mm = 2.5;
    if (literal) o.allow_moves_away = false, o.backtracking = 0;
    Context ctx;
    auto r = smooth_interfaces(s.g.tets, s.ps, s.g.input, o, ctx);
    ASSERT_TRUE(r.ok()) << r.error().to_string();
    uint64_t rejected = 0;
    for (const InterfaceSmoothStats& i : r->stats.interfaces) rejected += i.thickness_rejections;
    EXPECT_GT(rejected, 0u);  // the bound binds
    size_t moved = 0;
    for (size_t v = 0; v < s.ps.positions.size(); ++v) {
      if (r->positions[v] == s.ps.positions[v]) continue;
      ++moved;
      const double after = test::surface_distance(s.g.input, r->positions[v]);
      if (after >= o.min_thickness_mm) continue;
      // Only a vertex too close already may stay too close, and it got no closer.
      const double before = test::surface_distance(s.g.input, s.ps.positions[v]);
      EXPECT_FALSE(literal) << "vertex " << v << " at " << after;
      EXPECT_LT(before, o.min_thickness_mm) << "vertex " << v << " now violates: " << after;
      EXPECT_GE(after, before - 1e-12) << "vertex " << v << " got closer";
    }
    EXPECT_GT(moved, 0u);
  }
}

INSTANTIATE_TEST_SUITE_P(BothScopes, SmoothDeScope, ::testing::Values(DeScope::kInterface, DeScope::kVertex),
                         [](const auto& p) { return p.param == DeScope::kVertex ? "Vertex" : "Interface"; });

// kVertex against kInterface (docs/method.md §3.3): area, mean |H|, f* per
// iteration, rejections, evaluations and time. Numbers only.
TEST(SmoothMeasure, DISABLED_VertexAgainstInterfaceDe) {
  const test::GridScene s = sectors(16);
  SmoothOptions vertex, whole;
  vertex.de_scope = DeScope::kVertex;
  Context ctx;
  auto a = smooth_interfaces(s.g.tets, s.ps, s.g.input, vertex, ctx);
  auto b = smooth_interfaces(s.g.tets, s.ps, s.g.input, whole, ctx);
  ASSERT_TRUE(a.ok() && b.ok());
  for (size_t i = 0; i < s.ps.interfaces.size(); ++i) {
    const InterfaceSmoothStats &va = a->stats.interfaces[i], &wb = b->stats.interfaces[i];
    if (!va.free_vertices) continue;
    for (const auto* st : {&va, &wb}) {
      std::printf("  rej thick %lu inv %lu fit %lu qual %lu evals %lu f:", (unsigned long)st->thickness_rejections,
                  (unsigned long)st->inversion_rejections, (unsigned long)st->fitness_rejections,
                  (unsigned long)st->quality_rejections, (unsigned long)st->fitness_evaluations);
      for (double f : st->fitness) std::printf(" %.2f", f);
      std::printf("\n");
    }
    std::printf("[ measure ] interface %zu: area %.2f / %.2f, mean |H| %.4f / %.4f (vertex / interface DE), "
                "%u / %u iterations\n",
                i, va.area_after_mm2, wb.area_after_mm2, va.mean_abs_h_after, wb.mean_abs_h_after, va.iterations,
                wb.iterations);
  }
  std::printf("[ measure ] smooth %.3f s / %.3f s (vertex / interface DE)\n", a->stats.seconds, b->stats.seconds);
}

}  // namespace
}  // namespace volseg
