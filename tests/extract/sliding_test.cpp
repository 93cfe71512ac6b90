// Sliding contact (issue 25, CAD inputs): a part leaves along a direction
// that lies exactly in the plane of some of its shared faces, as a KiCad pin
// leaves the slot of its body; the faces it slides on bound no clearance and
// the collision test does not count the contact, while anything that is
// really in the way still collides.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "extract/collision.h"
#include "extract/internal.h"
#include "plan_check.h"
#include "stage4_cases.h"
#include "volseg/extract.h"

namespace volseg {
namespace {

using namespace test;  // NOLINT: the shared cases

// A 6 mm cube (region 0) with a peg (region 1) in a blind 2 × 2 mm hole from
// z = 2 to the top: the peg's top is its outer face, its four walls and its
// floor are shared with the body. With `lip`, the peg ends at z = 4, the
// hole is empty from z = 4 to 5, and a lip of the body (z 5-6) covers half
// the hole: the peg cannot leave upwards.
Case peg_in_hole(bool lip) {
  return carved_case(6, 6, 6, {1, 1, 1}, {0, 0, 0}, [&](const Vec3& p) {
    const bool in_hole = p[0] > 2 && p[0] < 4 && p[1] > 2 && p[1] < 4 && p[2] > 2;
    if (!in_hole) return 0;
    if (!lip) return 1;
    if (p[2] < 4) return 1;
    if (p[2] > 5 && p[0] < 3) return 0;
    return -1;
  }, {0, 1});
}

uint32_t part_of_region(const Case& c, uint32_t region) {
  for (const Part& p : c.parts.parts)
    if (p.region == region) return p.index;
  ADD_FAILURE() << "no part of region " << region;
  return 0;
}

TEST(ExtractSlidingTest, PegSlidesOutOfItsHole) {
  Case c = peg_in_hole(false);
  const uint32_t peg = part_of_region(c, 1), body = part_of_region(c, 0);
  ExtractabilityCheck up = check_extractable(c.parts, peg, {0, 0, 1}, {body});
  EXPECT_TRUE(up.ok()) << up.message;
  EXPECT_GT(up.sliding_faces, 0u) << "the walls are slid on";
  EXPECT_EQ(up.min_clearance, 1.0) << "the floor is left squarely";
  // Tilted off the x walls' planes by a little, the peg runs into one
  // (it still slides on the y walls).
  ExtractabilityCheck tilted = check_extractable(c.parts, peg, {0.01, 0, 1}, {body});
  EXPECT_FALSE(tilted.ok());
  EXPECT_GT(tilted.sliding_faces, 0u);
  EXPECT_LT(tilted.sliding_faces, up.sliding_faces);
  EXPECT_LT(tilted.min_clearance, 0.0);
  // The same motion seen from the peg: the body slides down off it, but not
  // sideways or up.
  EXPECT_TRUE(check_extractable(c.parts, body, {0, 0, -1}, {peg}).ok());
  EXPECT_FALSE(check_extractable(c.parts, body, {0, 0, 1}, {peg}).ok());
  EXPECT_FALSE(check_extractable(c.parts, body, {1, 0, 0}, {peg}).ok());

  // The loop takes the peg off first, straight up, without a split (today's
  // main needed a strictly positive clearance on every shared face).
  ExtractionPlan plan = run(c);
  expect_valid(c);
  expect_plan_holds(c.parts, plan, 0);
  EXPECT_TRUE(plan.verified) << plan.message;
  EXPECT_EQ(plan.splits.size(), 0u);
  ASSERT_EQ(plan.extraction_order.size(), 2u);
  // Whichever leaves first, the peg goes up out of the body.
  const uint32_t first = plan.extraction_order[0];
  EXPECT_NEAR(plan.parts[first].direction[2], c.parts.parts[first].region == 1 ? 1.0 : -1.0, 1e-12);
}

// Independent of the stage's test: the peg shrunk across its walls by 1 µm
// (what a fit clearance does), moved up in 0.25 mm steps, meets nothing;
// under the lip it does.
TEST(ExtractSlidingTest, ShrunkPegMovesFreelyUnlessALipCovers) {
  for (bool lip : {false, true}) {
    SCOPED_TRACE(lip ? "lip" : "open hole");
    Case c = peg_in_hole(lip);
    const uint32_t peg = part_of_region(c, 1), body = part_of_region(c, 0);
    PartSet shrunk = c.parts;
    for (Vec3& x : shrunk.parts[peg].mesh.positions)
      for (int k = 0; k < 2; ++k) x[k] = 3 + (x[k] - 3) * (1 - 1e-3);
    const double hit = sampled_sweep_collision(shrunk, peg, {0, 0, 1}, {body}, 0.25, 8);
    ExtractabilityCheck chk = check_extractable(c.parts, peg, {0, 0, 1}, {body});
    if (lip) {
      EXPECT_GT(hit, 0.0);
      EXPECT_FALSE(chk.ok()) << "the lip is in the way";
      EXPECT_GT(chk.forward_hits + chk.backward_hits + chk.edge_hits, 0u);
    } else {
      EXPECT_EQ(hit, 0.0);
      EXPECT_TRUE(chk.ok()) << chk.message;
    }
  }
}

// A slider in a window (the DIP switch's, issue 25): the peg fills its hole
// only up to z = 4 and the hole is empty above it. Leaving up, the peg
// slides on the walls; the rays from the body's rim down the walls meet the
// peg's top only on its border, where the wall's plane keeps the two apart:
// contact, not a hit (exact_tests.h touches_only). Before that test every
// such ray was a hit and the peg needed a split.
TEST(ExtractSlidingTest, SliderLeavesItsWindowPastTheRim) {
  Case c = carved_case(6, 6, 6, {1, 1, 1}, {0, 0, 0}, [&](const Vec3& p) {
    const bool in_hole = p[0] > 2 && p[0] < 4 && p[1] > 2 && p[1] < 4 && p[2] > 2;
    return !in_hole ? 0 : p[2] < 4 ? 1 : -1;
  }, {0, 1});
  const uint32_t slider = part_of_region(c, 1), body = part_of_region(c, 0);
  ExtractabilityCheck up = check_extractable(c.parts, slider, {0, 0, 1}, {body});
  EXPECT_TRUE(up.ok()) << up.message;
  EXPECT_GT(up.contact_rays, 0u) << "the rim's rays run down the walls onto the slider's top";
  EXPECT_GT(up.sliding_faces, 0u);
  // Independent of the test: the slider shrunk across its walls by 1 µm
  // moves up freely.
  PartSet shrunk = c.parts;
  for (Vec3& x : shrunk.parts[slider].mesh.positions)
    for (int k = 0; k < 2; ++k) x[k] = 3 + (x[k] - 3) * (1 - 1e-3);
  EXPECT_EQ(sampled_sweep_collision(shrunk, slider, {0, 0, 1}, {body}, 0.25, 8), 0.0);
  // Tilted by a little it runs into a wall, border contacts or not.
  EXPECT_FALSE(check_extractable(c.parts, slider, {0.01, 0, 1}, {body}).ok());
  EXPECT_FALSE(check_extractable(c.parts, slider, {0, -0.01, 1}, {body}).ok());
  // The body leaves it downwards the same way.
  EXPECT_TRUE(check_extractable(c.parts, body, {0, 0, -1}, {slider}).ok());
  ExtractionPlan plan = run(c);
  EXPECT_TRUE(plan.verified) << plan.message;
  EXPECT_EQ(plan.splits.size(), 0u);
  expect_plan_holds(c.parts, plan, 0);
}

// The pulls are mean normals: on walls whose areas round differently the
// pull of a peg in its hole is +z up to 1e-16, and that near-copy must not
// hide the axis, the one direction that slides on all four walls exactly
// (the DIP switch's sliders, issue 25).
TEST(ExtractSlidingTest, AnAxisIsKeptOverAPullThatIsItUpToRounding) {
  extract::Candidates cand;
  cand.add_dir({9.74e-17, -1.62e-17, 1});
  cand.add_dir({0, 0, 1});
  cand.add_dir({0, 1e-17, 1});  // fewer exact zeros than what is listed: the same one
  ASSERT_EQ(cand.dirs.size(), 1u);
  EXPECT_EQ(cand.dirs[0], (Vec3{0, 0, 1}));
  cand.add_dir({0.6, 0, 0.8});  // a different direction is listed after it
  EXPECT_EQ(cand.dirs.size(), 2u);
}

// The peg on a grid whose spacings are not binary fractions: its walls'
// areas round differently, the pull is off +z by the rounding, and the peg
// still leaves exactly straight up without a split.
TEST(ExtractSlidingTest, PegLeavesStraightUpWhenItsPullIsRounded) {
  const Vec3 h{0.3, 0.7, 0.1 * 3};
  Case c = carved_case(6, 6, 6, h, {0.1, 0.2, 0.3}, [&](const Vec3& p) {
    const double x = (p[0] - 0.1) / h[0], y = (p[1] - 0.2) / h[1], z = (p[2] - 0.3) / h[2];
    return x > 2 && x < 4 && y > 2 && y < 4 && z > 2 ? 1 : 0;
  }, {0, 1});
  const uint32_t peg = part_of_region(c, 1);
  std::vector<char> in_r(c.parts.parts.size(), 1);
  in_r[peg] = 0;
  const extract::SharedFaces sf = extract::shared_faces(c.parts, peg, in_r);
  Vec3 pull = scale(sf.total, -1);
  ASSERT_TRUE(normalize(pull));
  EXPECT_GT(pull[2], 1 - 1e-12);
  EXPECT_NE(pull, (Vec3{0, 0, 1})) << "the case is to round the pull";
  ExtractionPlan plan = run(c);
  EXPECT_TRUE(plan.verified) << plan.message;
  EXPECT_EQ(plan.splits.size(), 0u);
  ASSERT_EQ(plan.extraction_order.size(), 2u);
  const uint32_t first = plan.extraction_order[0];
  const Vec3 up = c.parts.parts[first].region == 1 ? Vec3{0, 0, 1} : Vec3{0, 0, -1};
  EXPECT_EQ(plan.parts[first].direction, up);
  expect_plan_holds(c.parts, plan, 0);
}

}  // namespace
}  // namespace volseg
