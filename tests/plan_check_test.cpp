// The plan checks of tests/plan_check.h themselves: the interior-point sweep
// passes a part that slides out along a face it shares, which the exact sweep
// counts as meeting, and still finds a real overlap.
#include <gtest/gtest.h>

#include "plan_check.h"
#include "stage4_cases.h"

namespace volseg {
namespace {

using namespace test;  // NOLINT: the shared cases

// Two halves of a box, split at x = 3: the right half slides out along +y
// over the face they share, and runs into the left half along -x.
TEST(PlanCheckTest, SlidingAlongASharedFacePassesAPushIntoTheOtherFails) {
  Case c = box_case(6, 4, 4, {1, 1, 1}, {0, 0, 0}, [](const Vec3& p) { return p[0] > 3 ? 1u : 0u; },
                    {0, 1});
  ASSERT_EQ(c.parts.parts.size(), 2u);
  EXPECT_GT(sampled_sweep_collision(c.parts, 1, {0, 1, 0}, {0}, 0.25, 6), 0.0)
      << "the exact sweep counts the touching faces";
  const SweepPenetration slide = sampled_sweep_penetration(c.parts, 1, {0, 1, 0}, {0}, 0.25, 6);
  EXPECT_GT(slide.samples, 100u);
  EXPECT_EQ(slide.first_step, 0.0) << slide.points << " points inside";
  const SweepPenetration push = sampled_sweep_penetration(c.parts, 1, {-1, 0, 0}, {0}, 0.25, 6);
  EXPECT_EQ(push.first_step, 0.25) << "overlapping by a quarter cube at the first step";
  EXPECT_GT(push.points, 10u);
  // Oblique, mostly along the face: still into the other half.
  const SweepPenetration oblique = sampled_sweep_penetration(c.parts, 1, {-0.2, 1, 0}, {0}, 0.25, 6);
  EXPECT_GT(oblique.first_step, 0.0);
}

// The locked ring of the split tests: along the bar it slides (the faces it
// shares with the bar touch, the exact sweep reports them at the first
// step) until it meets an end block; across, it runs into the bar at once.
TEST(PlanCheckTest, RingSlidesAlongTheBarUntilItMeetsTheBlock) {
  Case c = ring_on_bar();
  ASSERT_EQ(c.parts.parts.size(), 2u);
  const double step = 0.2;
  EXPECT_EQ(sampled_sweep_collision(c.parts, 1, {0, 0, 1}, {0}, step, 12), step);
  const SweepPenetration along = sampled_sweep_penetration(c.parts, 1, {0, 0, 1}, {0}, step, 12);
  // The ring's top is at z = 2 × 1.1, the block's bottom at 5 × 1.1.
  const double gap = 3 * 1.1;
  EXPECT_GT(along.first_step, gap) << "no overlap while sliding along the bar";
  EXPECT_LE(along.first_step, gap + along.depth + step + 1e-9) << "the block is met";
  const SweepPenetration across = sampled_sweep_penetration(c.parts, 1, {1, 0, 0}, {0}, step, 12);
  EXPECT_EQ(across.first_step, step);
  // The bar moving through the ring (the remaining part's points in the mover).
  const SweepPenetration bar = sampled_sweep_penetration(c.parts, 0, {0, 1, 0}, {1}, step, 12);
  EXPECT_EQ(bar.first_step, step);
}

}  // namespace
}  // namespace volseg
