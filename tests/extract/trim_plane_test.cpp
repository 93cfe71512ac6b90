// Trimming a part along the plane of its loop (extract/trim_plane.cpp,
// docs/method-extraction.md "Trimming a round part along the plane of its
// loop"): a DIP socket's leg in miniature, a peg under a body whose region
// bulges through the body's bottom face and past its footprint, is locked,
// and the plane trim frees it.
#include <gtest/gtest.h>

#include <cmath>

#include "extract/internal.h"
#include "plan_check.h"
#include "stage4_cases.h"
#include "trim_cases.h"
#include "volseg/extract.h"
#include "volseg/verify.h"

namespace volseg {
namespace {

using test::carved_case;
using test::Case;
using test::outer_surface;
using test::part_of_region;
using test::run;
using test::total_volume;

// A body (region 0) filling z in (4, 10) over a 12 x 12 mm square; the peg
// (region 1) the 2 x 2 mm column x, y in (5, 7) from z = 0 up to the body's
// bottom face (its loop, z = 4), and on into the body up to z = 6, with a
// 4 x 4 mm collar from z = 5 to 6: the partition's bulge, held by the body
// above it and below it (z 4-5 around the column).
Case peg_with_bulge() {
  return carved_case(12, 12, 10, {1, 1, 1}, {0, 0, 0},
                     [](const Vec3& p) {
                       const bool column = p[0] > 5 && p[0] < 7 && p[1] > 5 && p[1] < 7;
                       if (p[2] < 4) return column ? 1 : -1;
                       if (column && p[2] < 6) return 1;
                       if (p[0] > 4 && p[0] < 8 && p[1] > 4 && p[1] < 8 && p[2] > 5 && p[2] < 6)
                         return 1;
                       return 0;
                     },
                     {0, 1});
}

ExtractOptions trim_alone(bool plane) {
  ExtractOptions opt;
  opt.max_splits = 0;
  opt.split_retries = 0;
  opt.min_piece_thickness_mm = 0.8;               // a plate of 1.6 mm: the plane goes to z = 5.6
  opt.peel = opt.straighten = opt.carve = false;  // the trim alone
  opt.trim_max_facets = 4;  // the peg's box hull (6 facets) counts as round: no hull trim
  opt.trim_plane = plane;
  opt.trim_max_tets = opt.trim_budget = 2;  // the grid is small
  return opt;
}

TEST(ExtractTrimPlaneTest, PlaneOfTheLoopRaisedWithItsOutlinesSides) {
  Case c = peg_with_bulge();
  const uint32_t peg = part_of_region(c.parts, 1);
  const extract::TrimHull hull = extract::trim_loop_plane(c.parts, peg, 1.6, 1e-7);
  ASSERT_TRUE(hull.reason.empty()) << hull.reason;
  ASSERT_TRUE(hull.plane);
  ASSERT_EQ(hull.facets.size(), 5u) << "the plane and the square's four sides";
  // No painting above within reach: the plane goes up by the plate, 1.6 mm.
  EXPECT_NEAR(hull.facets[0].normal[2], 1, 1e-12);
  EXPECT_NEAR(dot(hull.facets[0].normal, hull.facets[0].anchor), 5.6, 1e-9);
  auto inside = [&](const Vec3& x) {
    for (const extract::Plane& f : hull.facets)
      if (dot(f.normal, sub(x, f.anchor)) > 1e-9) return false;
    return true;
  };
  EXPECT_TRUE(inside({6, 6, 0}));
  EXPECT_TRUE(inside({5, 5, 4}));   // the loop's corner
  EXPECT_TRUE(inside({5, 5, -5}));  // the sides lean out below the plane
  EXPECT_FALSE(inside({5, 5, 5}));  // ... and in above it
  EXPECT_TRUE(inside({5.01, 6, 5.5}));
  EXPECT_FALSE(inside({6, 6, 5.7}));
  EXPECT_FALSE(inside({4.5, 6, 5.5}));
  // The body's loop, the rim of the peg's hole, lies in its bottom face, its
  // painting above: its plane faces down, lowered by half the gap to the
  // peg's painting (its sides' grid vertices, 1 mm below).
  const extract::TrimHull body =
      extract::trim_loop_plane(c.parts, part_of_region(c.parts, 0), 1.6, 1e-7);
  ASSERT_FALSE(body.facets.empty()) << body.reason;
  EXPECT_NEAR(body.facets[0].normal[2], -1, 1e-12);
  EXPECT_NEAR(dot(body.facets[0].normal, body.facets[0].anchor), -3.5, 1e-9);
}

TEST(ExtractTrimPlaneTest, PegBulgingThroughItsLoopsPlaneIsFreedByThePlaneTrim) {
  {
    Case c = peg_with_bulge();
    const ExtractionPlan plan = run(c, trim_alone(false));
    EXPECT_FALSE(plan.verified) << "without the plane trim nothing frees the peg: " << plan.message;
    EXPECT_EQ(plan.trimmed_parts, 0u);
  }
  Case c = peg_with_bulge();
  const auto surface_before = outer_surface(c.parts);
  const double volume_before = total_volume(c.parts);
  const ExtractionPlan plan = run(c, trim_alone(true));
  ASSERT_TRUE(plan.verified) << plan.message;
  EXPECT_EQ(plan.splits.size(), 0u);
  EXPECT_EQ(plan.trimmed_parts, 1u);
  // The peg is its column up to the raised plane, out along -z first.
  const uint32_t peg = part_of_region(c.parts, 1);
  EXPECT_NEAR(c.parts.parts[peg].volume_mm3, 2 * 2 * 5.6, 0.05);  // less the sides' lean: 0.03 mm3
  EXPECT_EQ(plan.extraction_order[0], peg);
  EXPECT_LT(plan.parts[peg].direction[2], -0.99);
  test::expect_trim_kept_surface(c.parts, surface_before, volume_before);
  test::expect_valid(c);
  test::expect_plan_holds(c.parts, plan, 0);
}

}  // namespace
}  // namespace volseg
