// Bi-splits (extract/split.cpp).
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

TEST(ExtractTest, LockedRingIsSplitAndThenVerifies) {
  Case c = ring_on_bar();
  ASSERT_EQ(c.parts.parts.size(), 2u);
  const double total = c.parts.parts[0].volume_mm3 + c.parts.parts[1].volume_mm3;
  const double ring_volume = c.parts.parts[1].volume_mm3;
  // Locked before: neither along the axis nor across it.
  for (Vec3 d : {Vec3{0, 0, 1}, Vec3{0, 0, -1}, Vec3{1, 0, 0}, Vec3{0.7, 0.7, 0}, Vec3{0, 0.3, 1}}) {
    EXPECT_FALSE(check_extractable(c.parts, 1, d, {0}).ok());
    EXPECT_FALSE(check_extractable(c.parts, 0, d, {1}).ok());
  }
  ExtractionPlan plan = run(c);
  EXPECT_TRUE(plan.verified) << plan.message;
  ASSERT_GE(plan.splits.size(), 1u);
  for (const SplitRecord& s : plan.splits) {
    std::printf("[ split ] part %u: trial %d, normal (%.3f %.3f %.3f), o_i (%.3f %.3f %.3f), "
                "%zu pieces, %zu edges cut, %zu tets added\n",
                s.part, s.plane_trial, s.normal[0], s.normal[1], s.normal[2],
                s.blocked_direction[0], s.blocked_direction[1], s.blocked_direction[2],
                s.pieces.size(), s.split_edges, s.new_tets);
    EXPECT_EQ(s.label, 1u) << "only the ring needs cutting";
    EXPECT_GE(s.pieces.size(), 2u);
    EXPECT_NEAR(dot(s.normal, s.blocked_direction), 0, 1e-9) << "the plane contains o_i";
    for (uint32_t piece : s.pieces) EXPECT_EQ(c.parts.parts[piece].label, 1u);
  }
  expect_valid(c);
  double sum = 0, ring_sum = 0;
  for (const Part& p : c.parts.parts) {
    sum += p.volume_mm3;
    if (p.label == 1) ring_sum += p.volume_mm3;
  }
  EXPECT_NEAR(sum, total, 1e-9 * total);
  // A split only cuts the ring into pieces, so their volumes add up to the
  // ring's. A trim (or a peel or carving) kept before the split moves tets
  // between the ring and the bar on purpose: then only the total holds.
  if (plan.trimmed_parts == 0 && plan.peeled_parts == 0 && plan.carved_parts == 0) {
    EXPECT_NEAR(ring_sum, ring_volume, 1e-9 * total);
  }
  EXPECT_EQ(c.parts.parts[0].label, 0u);
  expect_plan_holds(c.parts, plan, 0.2);
  // The check is not blind here: the first piece out, sent the other way,
  // runs into the parts it leaves (a trimmed piece slides out along the bar
  // in contact, which only the plan's own direction allows).
  std::printf("[ ring ] %zu trimmed, %zu peeled, %zu carved\n", plan.trimmed_parts, plan.peeled_parts,
              plan.carved_parts);
  const uint32_t first = plan.extraction_order[0];
  const Vec3 d = plan.parts[first].direction;
  const std::vector<uint32_t> rest(plan.extraction_order.begin() + 1, plan.extraction_order.end());
  EXPECT_GT(sampled_sweep_penetration(c.parts, first, {-d[0], -d[1], -d[2]}, rest, 0.2, 30).first_step, 0.0);
  // The bar with its blocks goes last: it is what the ring pieces leave.
  EXPECT_EQ(plan.assembly_order[0], 0u);
}


TEST(ExtractTest, NoSplitsAllowedReportsTheLockedPart) {
  Case c = ring_on_bar();
  ExtractOptions opt;
  opt.max_splits = 0;
  ExtractionPlan plan = run(c, opt);
  EXPECT_FALSE(plan.verified);
  EXPECT_TRUE(plan.splits.empty());
  ASSERT_FALSE(plan.unextractable.empty());
  EXPECT_EQ(plan.unextractable[0], 1u) << "the ring, outermost, is the one given up";
  EXPECT_NE(plan.parts[1].problem.find("max_splits"), std::string::npos) << plan.parts[1].problem;
  EXPECT_NE(plan.message.find("unextractable"), std::string::npos);
  expect_plan_holds(c.parts, plan, 0);
}

// A part smaller than two printable pieces is not cut at all: no trial plane
// is tried, and the plan says why the part stays locked.
TEST(ExtractTest, TooSmallToSplitIsReportedWithoutTrials) {
  Case c = ring_on_bar();
  ExtractOptions opt;  // two pieces of either part would need more than the whole
  opt.min_piece_volume_mm3 = c.parts.parts[0].volume_mm3 + c.parts.parts[1].volume_mm3;
  ExtractionPlan plan = run(c, opt);
  EXPECT_FALSE(plan.verified);
  EXPECT_TRUE(plan.splits.empty());
  ASSERT_FALSE(plan.unextractable.empty());
  for (uint32_t p : plan.unextractable)
    EXPECT_NE(plan.parts[p].problem.find("below two printable pieces"), std::string::npos)
        << plan.parts[p].problem;
  EXPECT_EQ(c.parts.parts.size(), 2u);
  expect_valid(c);
  expect_plan_holds(c.parts, plan, 0);
}


}  // namespace
}  // namespace volseg
