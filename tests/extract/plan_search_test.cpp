// The search over split planes after a failed greedy plan (extract/plan_search.cpp).
#include <gtest/gtest.h>

#include <cstdio>

#include <tbb/global_control.h>

#include "extract/internal.h"
#include "plan_check.h"
#include "stage4_cases.h"
#include "volseg/extract.h"

namespace volseg {
namespace {

using namespace test;  // NOLINT: the shared cases

Case ball_case() {
  return box_case(8, 8, 8, {1, 1, 1}, {0, 0, 0}, [&](const Vec3& p) { return ball_in_box(p, 1, 0); },
                  {0, 1});
}

double total_volume(const Case& c) {
  double v = 0;
  for (const Part& p : c.parts.parts) v += p.volume_mm3;
  return v;
}

void print_plan(const char* what, const ExtractionPlan& plan) {
  std::printf("[ %s ] verified %d, %zu splits, %zu retries (%.3f s), choices", what,
              plan.verified ? 1 : 0, plan.splits.size(), plan.split_retries, plan.step_seconds.retries);
  for (int s : plan.split_choices) std::printf(" %d", s);
  std::printf("\n");
}

// The voxel ball in a box with one split allowed: the best-ranked plane for
// the box opens it so that two more splits are needed (the greedy plan makes
// three), so with one the greedy plan is a dead end. The runner-up plane at
// that split opens the box in one cut (the retry before it, with the trim, does
// not), and the search keeps that plan.
TEST(ExtractPlanSearch, RunnerUpPlaneFreesWhatTheGreedyPlanCannot) {
  ExtractOptions opt;
  opt.max_splits = 1;
  opt.split_retries = 0;
  Case greedy_case = ball_case();
  const ExtractionPlan greedy = run(greedy_case, opt);
  print_plan("greedy", greedy);
  ASSERT_FALSE(greedy.verified) << "the fixture needs the greedy plan to fail";
  EXPECT_EQ(greedy.split_retries, 0u);

  opt.split_retries = 6;
  Case c = ball_case();
  const double before = total_volume(c);
  const ExtractionPlan plan = run(c, opt);
  print_plan("search", plan);
  EXPECT_TRUE(plan.verified) << plan.message;
  EXPECT_GE(plan.split_retries, 1u);
  EXPECT_LE(plan.split_retries, 6u);
  ASSERT_EQ(plan.split_choices.size(), plan.splits.size());
  ASSERT_LE(plan.splits.size(), 1u);
  EXPECT_GT(plan.split_choices[0], 0) << "a runner-up plane, not the greedy one";
  EXPECT_FALSE(plan.retried_with_trim);
  EXPECT_TRUE(plan.unextractable.empty());
  EXPECT_NEAR(total_volume(c), before, 1e-9 * before);
  expect_valid(c);
  expect_plan_holds(c.parts, plan, 0);

  // Deterministic: the same search on one thread gives the same plan.
  Case again = ball_case();
  ExtractionPlan plan2;
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    plan2 = run(again, opt);
  }
  EXPECT_EQ(plan2.split_retries, plan.split_retries);
  EXPECT_EQ(plan2.split_choices, plan.split_choices);
  EXPECT_EQ(plan2.extraction_order, plan.extraction_order);
  EXPECT_EQ(again.tets.num_tets(), c.tets.num_tets());
}

// A plan the greedy run verifies pays for no retry, and the retries' budget
// does not change it.
TEST(ExtractPlanSearch, AVerifiedGreedyPlanPaysNoRetries) {
  Case a = ring_on_bar();
  const ExtractionPlan plan = run(a);
  print_plan("ring", plan);
  ASSERT_TRUE(plan.verified) << plan.message;
  EXPECT_EQ(plan.split_retries, 0u);
  EXPECT_EQ(plan.step_seconds.retries, 0.0);
  for (int s : plan.split_choices) EXPECT_EQ(s, 0);
  ExtractOptions off;
  off.split_retries = 0;
  Case b = ring_on_bar();
  const ExtractionPlan same = run(b, off);
  EXPECT_EQ(same.splits.size(), plan.splits.size());
  EXPECT_EQ(same.extraction_order, plan.extraction_order);
  EXPECT_EQ(b.tets.num_tets(), a.tets.num_tets());
}

// Without splits the only retry is the one with the trim on (the ring's
// painting is the whole ring: the trim cannot free it); without that either,
// there is nothing to retry. The failure stays reported as the greedy run
// found it.
TEST(ExtractPlanSearch, NothingToRetryWithoutSplits) {
  for (bool with_trim : {true, false}) {
    ExtractOptions opt;
    opt.max_splits = 0;
    opt.trim = false;  // as after --trim off: only then may a retry turn it on
    opt.retry_with_trim = with_trim;
    Case c = ring_on_bar();
    const size_t tets = c.tets.num_tets();
    const ExtractionPlan plan = run(c, opt);
    EXPECT_FALSE(plan.verified);
    EXPECT_FALSE(plan.retried_with_trim);
    EXPECT_EQ(plan.split_retries, with_trim ? 1u : 0u);
    EXPECT_EQ(plan.trims_tried, 0u) << "the greedy run's plan, not the retry's";
    EXPECT_EQ(c.tets.num_tets(), tets);
    ASSERT_FALSE(plan.unextractable.empty());
    EXPECT_NE(plan.parts[plan.unextractable[0]].problem.find("max_splits"), std::string::npos);
  }
  ExtractOptions bad;
  bad.split_retries = -1;
  Context ctx;
  Case d = ring_on_bar();
  auto r = refine_extraction(d.tets, d.region, d.region_label, d.parts, bad, ctx);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kInvalidOption);
}

// refine_extraction copies its input for the retries while the greedy run's
// first search reads it; the run calls before_change before it changes the
// meshes. The ring locked on its bar is split (the mesh changes in the first
// round): at the first call the meshes are still the input, and the split
// comes after it.
TEST(ExtractPlanSearch, TheGreedyRunAnnouncesItsFirstChange) {
  Case c = ring_on_bar();
  c.tets.positions = c.parts.positions;
  const Case input = c;
  int calls = 0;
  bool unchanged_at_first = false;
  extract::LoopChoices choices;
  choices.before_change = [&] {
    if (calls++ > 0) return;
    unchanged_at_first = c.tets.tets == input.tets.tets && c.tets.positions == input.tets.positions &&
                         c.tets.neighbors == input.tets.neighbors && c.region == input.region &&
                         c.region_label == input.region_label &&
                         c.parts.parts.size() == input.parts.parts.size();
  };
  Context ctx;
  auto run = extract::run_loop(c.tets, c.region, c.region_label, c.parts, ExtractOptions{}, choices, ctx);
  ASSERT_TRUE(run.ok()) << run.error().to_string();
  EXPECT_TRUE(run->plan.verified) << run->plan.message;
  ASSERT_FALSE(run->plan.splits.empty()) << "the fixture needs the run to change the mesh";
  EXPECT_GE(calls, 2) << "before the split and before the collapse";
  EXPECT_TRUE(unchanged_at_first);
  EXPECT_NE(c.tets.num_tets(), input.tets.num_tets());
}

}  // namespace
}  // namespace volseg
