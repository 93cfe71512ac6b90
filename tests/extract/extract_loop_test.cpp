// refine_extraction as a whole (extract/extract_loop.cpp): honest reports, bad input, cancellation, timings, the fixtures.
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

#include "volseg/discretize.h"
#include "volseg/fixtures.h"
#include "volseg/partition.h"
#include "volseg/regions.h"

namespace volseg {
namespace {

using namespace test;  // NOLINT: the shared cases
using test::TetGrid;
using test::expect_plan_holds;
using test::sampled_sweep_collision;

// A voxel ball in a box: every piece of the box keeps cavity walls parallel
// to any direction it could leave in, so the strict local filter (ε > 0)
// cannot pass; the plan must say so, not claim success.
TEST(ExtractTest, BallInVoxelBoxIsReportedHonestly) {
  Case c = box_case(8, 8, 8, {1, 1, 1}, {0, 0, 0},
                    [&](const Vec3& p) { return ball_in_box(p, 1, 0); }, {0, 1});
  ExtractOptions opt;
  opt.max_splits = 4;
  ExtractionPlan plan = run(c, opt);
  expect_valid(c);
  expect_plan_holds(c.parts, plan, 0);
  std::printf("[ ball in box ] verified %d, %zu splits, %zu parts, unextractable %zu\n",
              plan.verified ? 1 : 0, plan.splits.size(), c.parts.parts.size(),
              plan.unextractable.size());
  EXPECT_GE(plan.splits.size(), 1u) << "the closed box must be opened";
  for (const SplitRecord& s : plan.splits) EXPECT_EQ(s.label, 0u) << "the ball itself is never cut first";
}


TEST(ExtractTest, BadInputAndCancellation) {
  Case c = ring_on_bar();
  Context ctx;
  {
    std::vector<uint32_t> short_region(3, 0);
    Case d = c;
    auto r = refine_extraction(d.tets, short_region, d.region_label, d.parts, {}, ctx);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidOption);
  }
  {
    Case d = c;
    d.parts.positions.pop_back();
    auto r = refine_extraction(d.tets, d.region, d.region_label, d.parts, {}, ctx);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidOption);
  }
  {
    Case d = c;
    ExtractOptions bad;
    bad.min_clearance = -1;
    auto r = refine_extraction(d.tets, d.region, d.region_label, d.parts, bad, ctx);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidOption);
  }
  for (double v : {0.0, -0.5, std::nan("")}) {
    Case d = c;
    ExtractOptions bad;
    bad.carve_max_new_tets = v;
    auto r = refine_extraction(d.tets, d.region, d.region_label, d.parts, bad, ctx);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().message.find("carve_max_new_tets"), std::string::npos) << r.error().message;
  }
  {
    Case d = c;
    Context cancelled;
    cancelled.cancel();
    auto r = refine_extraction(d.tets, d.region, d.region_label, d.parts, {}, cancelled);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, ErrorCode::kCancelled);
  }
}


// Timings go to the test log (per 100k tets); the plan must still verify.
TEST(ExtractTest, TimingRingOnBarFine) {
  const int k = 4;  // 215,040 tets
  auto t0 = std::chrono::steady_clock::now();
  Case c = ring_on_bar(k);
  auto t1 = std::chrono::steady_clock::now();
  const size_t tets_before = c.tets.num_tets();
  ExtractionPlan plan = run(c);
  auto t2 = std::chrono::steady_clock::now();
  std::vector<uint32_t> none;
  double check_ms = 0;
  for (size_t i = 0; i < plan.extraction_order.size(); ++i) {
    auto a = std::chrono::steady_clock::now();
    std::vector<uint32_t> after(plan.extraction_order.begin() + static_cast<std::ptrdiff_t>(i) + 1,
                                plan.extraction_order.end());
    const uint32_t p = plan.extraction_order[i];
    EXPECT_TRUE(check_extractable(c.parts, p, plan.parts[p].direction, after).ok());
    check_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count();
  }
  auto ms = [](auto a, auto b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
  const double per100k = 1e5 / static_cast<double>(tets_before);
  std::printf("[ timing ] %zu tets (%zu after cuts), %zu parts, %zu splits: build %.0f ms, "
              "refine_extraction %.0f ms (%.0f ms per 100k tets), independent re-check %.0f ms "
              "(%.0f ms per 100k tets)\n",
              tets_before, c.tets.num_tets(), c.parts.parts.size(), plan.splits.size(), ms(t0, t1),
              ms(t1, t2), ms(t1, t2) * per100k, check_ms, check_ms * per100k);
  ::testing::Test::RecordProperty("refine_extraction_ms", static_cast<int>(ms(t1, t2)));
  EXPECT_TRUE(plan.verified) << plan.message;
  EXPECT_GE(plan.splits.size(), 1u);
  expect_valid(c);
}


// A fixture through the pipeline's stages 1-2 and extract_parts.
Case pipeline_case(const AttributedMesh& input, uint64_t target_tets) {
  Case c;
  Context ctx;
  DiscretizeOptions dopt;
  dopt.target_tets = target_tets;
  auto d = discretize(input.mesh, dopt, ctx);
  EXPECT_TRUE(d.ok()) << d.error().to_string();
  if (!d.ok()) return c;
  c.tets = std::move(d->tets);
  auto regions = find_regions(input.mesh);
  EXPECT_TRUE(regions.ok()) << regions.error().to_string();
  if (!regions.ok()) return c;
  auto part = partition(c.tets, input, *regions, PartitionOptions{}, ctx);
  EXPECT_TRUE(part.ok()) << part.error().to_string();
  if (!part.ok()) return c;
  c.region = std::move(part->tet_region);
  for (const Region& r : regions->regions) c.region_label.push_back(r.label);
  c.input = input.mesh;
  finish(c);
  return c;
}

struct FixtureCase {
  const char* name;
  std::function<AttributedMesh()> make;
  bool must_verify_unsplit;  // false: only an honest report is required
};

class ExtractFixtures : public ::testing::TestWithParam<int> {};

// Measured on the partition as it comes from stage 2, before smoothing:
// cube_six_colors' tet-face interfaces interlock at tet scale on about 10 %
// of their area and peeling frees none of its parts, so it is only required to
// report honestly (docs/method-extraction.md). The dumbbell's ring region gets
// the bar's whole cross-section (flat disk interfaces), so it is not locked.
FixtureCase fixture_case(int i) {
  switch (i) {
    case 0: return {"sphere_with_cap", [] { return fixtures::sphere_with_cap(25, 3, 10); }, true};
    case 1: return {"cube_six_colors", [] { return fixtures::cube_six_colors(20, 4); }, false};
    case 2: return {"torus_two_bands", [] { return fixtures::torus_two_bands(20, 7, 48, 16, 0.7); }, true};
    default: return {"dumbbell_with_ring", [] { return fixtures::dumbbell_with_ring(12, 5, 25, 6, 32, 80); }, true};
  }
}

TEST_P(ExtractFixtures, PipelineFixture) {
  const FixtureCase fc = fixture_case(GetParam());
  SCOPED_TRACE(fc.name);
  Case c = pipeline_case(fc.make(), 20'000);
  ASSERT_FALSE(c.parts.parts.empty());
  const size_t parts_before = c.parts.parts.size();
  const size_t tets_before = c.tets.num_tets();
  extract::SurroundGraph g = extract::build_surround_graph(c.parts, 0.05);
  for (const auto& ic : g.interfaces)
    std::printf("[ surround ] %s: interface %u-%u normalized %.3f\n", fc.name, ic.a, ic.b, ic.normalized);
  ExtractOptions opt;
  if (!fc.must_verify_unsplit) opt.max_splits = 4;  // keeps the honest-report case short
  auto t0 = std::chrono::steady_clock::now();
  ExtractionPlan plan = run(c, opt);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::printf("[ fixture ] %s: %zu tets, %zu -> %zu parts, %zu splits, %zu parts peeled (%zu tets), "
              "verified %d, %.0f ms (%.0f ms per 100k tets)\n",
              fc.name, tets_before, parts_before, c.parts.parts.size(), plan.splits.size(),
              plan.peeled_parts, plan.peeled_tets, plan.verified ? 1 : 0, ms,
              ms * 1e5 / static_cast<double>(tets_before));
  if (fc.must_verify_unsplit) {
    EXPECT_TRUE(plan.verified) << plan.message;
    EXPECT_TRUE(plan.splits.empty());
    EXPECT_EQ(c.parts.parts.size(), parts_before);
  } else if (!plan.verified) {
    EXPECT_FALSE(plan.unextractable.empty());
  }
  expect_valid(c);
  for (const SplitRecord& s : plan.splits)
    for (uint32_t piece : s.pieces) EXPECT_EQ(c.parts.parts[piece].label, s.label);
  expect_plan_holds(c.parts, plan, bounding_box(c.parts.positions).diagonal() / 60);
}

INSTANTIATE_TEST_SUITE_P(Fixtures, ExtractFixtures, ::testing::Range(0, 4));


}  // namespace
}  // namespace volseg
