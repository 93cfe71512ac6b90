// The surround graph and the processing order (extract/surround_graph.cpp, §3.4).
#include <gtest/gtest.h>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <random>
#include <set>

#include "detail/rebuild_parts.h"
#include "extract/carve_cone.h"
#include "extract/collision.h"
#include "extract/surround_graph.h"
#include "plan_check.h"
#include "stage4_cases.h"
#include "tet_edit/plane_cut.h"
#include "tet_edit/vertex_stars.h"
#include "tet_grid.h"
#include "volseg/extract.h"
#include "volseg/parts.h"
#include "volseg/verify.h"

namespace volseg {
namespace {

using namespace test;  // NOLINT: the shared cases
using test::TetGrid;
using test::expect_plan_holds;
using test::sampled_sweep_collision;

TEST(ExtractTest, SurroundConventionBallInBox) {
  for (bool ball_first : {false, true}) {
    SCOPED_TRACE(ball_first ? "ball is region 0" : "box is region 0");
    const uint32_t ball = ball_first ? 0 : 1, box = 1 - ball;
    Case c = box_case(8, 8, 8, {1, 1, 1}, {0, 0, 0},
                      [&](const Vec3& p) { return ball_in_box(p, ball, box); }, {0, 1});
    ASSERT_EQ(c.parts.parts.size(), 2u);
    ASSERT_EQ(c.parts.interfaces.size(), 1u);
    const extract::InterfaceConvexity ic =
        extract::interface_convexity(c.parts, c.parts.interfaces[0]);
    std::printf("[ surround ] ball in box, seen from part %u (%s): s_c %.3f, normalized %.3f\n",
                ic.a, ic.a == ball ? "ball" : "box", ic.s_c, ic.normalized);
    // From the ball the interface is convex (normals point away from c), from the box concave.
    if (ic.a == ball) EXPECT_GT(ic.normalized, 0.3);
    else EXPECT_LT(ic.normalized, -0.3);
    // The centroid of the interface is the ball's centre.
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(ic.centroid[k], 4, 0.05);
    extract::SurroundGraph g = extract::build_surround_graph(c.parts, 0.05);
    ASSERT_EQ(g.edges.size(), 1u);
    EXPECT_EQ(g.edges[0].outer, box);
    EXPECT_EQ(g.edges[0].inner, ball);
    extract::SurroundOrder o = extract::surround_order(2, g.edges, {1, 1}, {1, 1});
    EXPECT_EQ(o.order, (std::vector<uint32_t>{box, ball}));
    EXPECT_TRUE(o.cycle_breaks.empty());
  }
}

TEST(ExtractTest, SurroundRingAroundBar) {
  Case c = ring_on_bar();
  ASSERT_EQ(c.parts.parts.size(), 2u);
  extract::SurroundGraph g = extract::build_surround_graph(c.parts, 0.05);
  ASSERT_EQ(g.interfaces.size(), 1u);
  std::printf("[ surround ] ring on bar, seen from the bar: normalized %.3f\n",
              g.interfaces[0].normalized);
  ASSERT_EQ(g.edges.size(), 1u);
  EXPECT_EQ(g.edges[0].outer, 1u) << "the ring surrounds the bar";
  EXPECT_EQ(g.edges[0].inner, 0u);
}

TEST(ExtractTest, FlatInterfacesGiveNoSurroundEdge) {
  struct Rule {
    const char* name;
    std::function<uint32_t(const Vec3&)> f;
    bool by_cube;
  };
  std::vector<Rule> rules{
      {"axis plane", [](const Vec3& p) { return p[2] < 3 ? 0u : 1u; }, true},
      {"oblique staircase", [](const Vec3& p) { return p[0] + 0.4 * p[1] - 0.3 * p[2] < 2 ? 0u : 1u; }, true},
      {"oblique Kuhn plane", [](const Vec3& p) { return p[0] - p[2] < 0 ? 0u : 1u; }, false},
  };
  for (const Rule& r : rules) {
    SCOPED_TRACE(r.name);
    Case c = box_case(6, 5, 7, {1, 1, 1}, {0, 0, 0}, r.f, {0, 1}, r.by_cube);
    ASSERT_EQ(c.parts.interfaces.size(), 1u);
    extract::SurroundGraph g = extract::build_surround_graph(c.parts, 0.05);
    std::printf("[ surround ] %s: normalized %.4f\n", r.name, g.interfaces[0].normalized);
    EXPECT_LT(std::fabs(g.interfaces[0].normalized), 0.05);
    EXPECT_TRUE(g.edges.empty());
  }
}

TEST(ExtractTest, SurroundOrderStartsACycleAtTheLargestPart) {
  // 3 -> 0 -> 1 -> 2 -> 0: part 3 is outermost, then the cycle {0, 1, 2}.
  std::vector<extract::SurroundEdge> e{{3, 0, 1}, {0, 1, 1}, {1, 2, 1}, {2, 0, 1}};
  extract::SurroundOrder o = extract::surround_order(4, e, {1, 5, 2, 0.5}, {1, 1, 1, 1});
  EXPECT_EQ(o.order, (std::vector<uint32_t>{3, 1, 2, 0}));
  EXPECT_EQ(o.cycle_breaks, (std::vector<uint32_t>{1}));
  EXPECT_EQ(o.in_cycles, (std::vector<uint32_t>{0, 1, 2}));
  // Without part 1: 3 and 2 both surround 0; the larger of the two first.
  extract::SurroundOrder o2 = extract::surround_order(4, e, {1, 5, 2, 0.5}, {1, 0, 1, 1});
  EXPECT_EQ(o2.order, (std::vector<uint32_t>{2, 3, 0}));
  EXPECT_TRUE(o2.cycle_breaks.empty());
  EXPECT_TRUE(o2.in_cycles.empty());
}


}  // namespace
}  // namespace volseg
