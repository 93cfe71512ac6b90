// Direction search (extract/direction_search.cpp) through refine_extraction: parts that need no fix.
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

TEST(ExtractTest, HalvesAreNotSplitAndLeaveAwayFromEachOther) {
  struct Rule {
    const char* name;
    std::function<uint32_t(const Vec3&)> f;
    bool by_cube;
    Vec3 gradient;  // from region 0 towards region 1
  };
  std::vector<Rule> rules{
      {"axis plane", [](const Vec3& p) { return p[2] < 3 ? 0u : 1u; }, true, {0, 0, 1}},
      {"oblique staircase", [](const Vec3& p) { return p[0] + 0.4 * p[1] - 0.3 * p[2] < 2 ? 0u : 1u; }, true, {1, 0.4, -0.3}},
      {"oblique Kuhn plane", [](const Vec3& p) { return p[0] - p[2] < 0 ? 0u : 1u; }, false, {1, 0, -1}},
  };
  for (const Rule& r : rules) {
    SCOPED_TRACE(r.name);
    Case c = box_case(6, 5, 7, {1, 1, 1}, {0, 0, 0}, r.f, {0, 1}, r.by_cube);
    ExtractionPlan plan = run(c);
    EXPECT_TRUE(plan.verified) << plan.message;
    EXPECT_TRUE(plan.splits.empty());
    EXPECT_EQ(c.parts.parts.size(), 2u);
    expect_plan_holds(c.parts, plan, 0.25);
    expect_valid(c);
    // The first part off moves away from the other.
    const uint32_t first = plan.extraction_order[0];
    const double s = dot(plan.parts[first].direction, unit(r.gradient));
    EXPECT_GT(first == 0 ? -s : s, 0.2) << "direction " << plan.parts[first].direction[0] << ","
                                        << plan.parts[first].direction[1] << ","
                                        << plan.parts[first].direction[2];
  }
}

TEST(ExtractTest, KuhnPlaneHalfLeavesAlongThePlaneNormal) {
  Case c = box_case(6, 5, 7, {1, 1, 1}, {0, 0, 0},
                    [](const Vec3& p) { return p[0] - p[2] < 0 ? 0u : 1u; }, {0, 1}, false);
  ExtractionPlan plan = run(c);
  ASSERT_TRUE(plan.verified);
  const uint32_t first = plan.extraction_order[0];
  const Vec3 n = unit({1, 0, -1});  // out of region 0
  EXPECT_NEAR(dot(plan.parts[first].direction, first == 0 ? n : Vec3{-n[0], -n[1], -n[2]}), -1, 1e-9);
  EXPECT_NEAR(plan.parts[first].clearance, 1, 1e-9);
}

TEST(ExtractTest, ThreeSlabsComeOffFromTheOutside) {
  Case c = box_case(5, 6, 9, {1, 1, 1}, {0, 0, 0},
                    [](const Vec3& p) { return p[2] < 3 ? 0u : (p[2] < 6 ? 1u : 2u); }, {0, 1, 0});
  ExtractionPlan plan = run(c);
  EXPECT_TRUE(plan.verified) << plan.message;
  EXPECT_TRUE(plan.splits.empty());
  expect_plan_holds(c.parts, plan, 0.25);
  EXPECT_NE(plan.extraction_order[0], 1u) << "the middle slab is held from above and below";
}


}  // namespace
}  // namespace volseg
