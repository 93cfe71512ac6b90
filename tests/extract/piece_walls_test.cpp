// Split pieces below the printable minimum (issue 25 item 3): the walls a
// bi-split's cut leaves (extract/piece_walls.cpp), recorded per split, and
// with split_clean_tries the plane choice that prefers a plane leaving none
// thinner than min_piece_thickness_mm (split.cpp's choose_plane).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>

#include "extract/internal.h"
#include "extract/piece_walls.h"
#include "stage4_cases.h"
#include "volseg/extract.h"
#include "volseg/thickness.h"

namespace volseg {
namespace {

using test::Case;

// The thinnest wall-thickness sample of each piece a split made, measured as
// the delivered parts are (thickness.h). The scene has one part, so a piece's
// only loops are where the cut meets its surface.
double thinnest_piece_wall(const Case& c, const SplitRecord& rec) {
  double thinnest = std::numeric_limits<double>::infinity();
  for (uint32_t piece : rec.pieces) {
    Context ctx;
    auto st = part_thickness(c.parts.parts[piece], ThicknessOptions{}, ctx);
    EXPECT_TRUE(st.ok()) << st.error().to_string();
    if (st.ok() && st->samples.size() > st->misses) thinnest = std::min(thinnest, st->min_mm);
  }
  return thinnest;
}

// One split of part 0 of `c` (nothing else in place), o_i along +z.
SplitRecord split_alone(Case& c, const ExtractOptions& opt) {
  Context ctx;
  const std::vector<char> in_r(c.parts.parts.size(), 0);
  auto attempt = extract::split_part(c.tets, c.region, c.region_label, c.parts, 0, in_r, Vec3{0, 0, 1},
                                     extract::fibonacci_sphere(opt.direction_samples), opt, 0, ctx);
  EXPECT_TRUE(attempt.ok()) << attempt.error().to_string();
  if (!attempt.ok()) return {};
  EXPECT_TRUE(attempt->done) << attempt->reason;
  return attempt->record;
}

// A bar 16 × 3 × 3 mm in 0.5 mm cubes. With o_i along z the paper's plane
// (normal o_i × r_i, r_i the bar's diagonal) runs from corner to corner at
// 10.6° to the long sides: two long wedges, thin far from their sharp edges
// too. Planes rotated further about o_i cross the bar at steeper angles.
Case long_bar() {
  return test::box_case(32, 6, 6, {0.5, 0.5, 0.5}, {0, 0, 0}, [](const Vec3&) { return 0u; }, {0});
}

// A slab cut off thinner than the wall is thin; the block it came off is not.
TEST(ExtractPieceWallsTest, ASlabThinnerThanTheWallIsThin) {
  Case c = test::box_case(8, 8, 8, {0.5, 0.5, 0.5}, {0, 0, 0},
                          [](const Vec3& p) { return p[0] < 0.5 ? 1u : 0u; }, {0, 0});
  ASSERT_EQ(c.parts.parts.size(), 2u);
  Context ctx;
  auto walls = extract::measure_cut_walls(c.parts, {{0.5, 0, 0}, {1, 0, 0}}, 1.0, ctx);
  ASSERT_TRUE(walls.ok()) << walls.error().to_string();
  ASSERT_EQ(walls->min_mm.size(), 2u);
  EXPECT_GE(walls->min_mm[0], 1.0) << "the block";
  EXPECT_NEAR(walls->min_mm[1], 0.5, 1e-9) << "the slab: from its outer side to the cut";
  EXPECT_EQ(walls->thin, 1u);
  EXPECT_NEAR(walls->thinnest_mm, 0.5, 1e-9);
  EXPECT_GT(walls->thin_samples, 0u) << "the slab's samples ending on the cut";
  EXPECT_LT(walls->thin_samples, walls->samples) << "the block's are not thin";
  // Half a millimetre is enough for a wall of 0.4 mm.
  auto thinner = extract::measure_cut_walls(c.parts, {{0.5, 0, 0}, {1, 0, 0}}, 0.4, ctx);
  ASSERT_TRUE(thinner.ok());
  EXPECT_EQ(thinner->thin, 0u);
  // Rays that end elsewhere are not the cut's: against another plane the
  // slab's thin samples do not count.
  auto elsewhere = extract::measure_cut_walls(c.parts, {{2.5, 0, 0}, {1, 0, 0}}, 1.0, ctx);
  ASSERT_TRUE(elsewhere.ok());
  EXPECT_EQ(elsewhere->thin, 0u);
  EXPECT_EQ(elsewhere->thin_samples, 0u);
  EXPECT_EQ(elsewhere->samples, walls->samples) << "the same pieces, the same samples";
}

TEST(ExtractPieceWallsTest, ThePlaneChosenLeavesNoWallBelowTheMinimumAtTheCut) {
  Case before = long_bar();
  ExtractOptions old_rule;
  old_rule.split_clean_tries = 0;  // the best-ranked plane, whatever its walls
  const SplitRecord was = split_alone(before, old_rule);
  const double was_wall = thinnest_piece_wall(before, was);
  Case after = long_bar();
  ExtractOptions rule;
  EXPECT_GT(rule.split_clean_tries, 0) << "the rule is on by default";
  // On this bar every plane ties, and the next-ranked ones are thin too: the
  // default's one more plane keeps a thin one, six find a clean one (the
  // default stays 1: with 2-6 scaling-knot-400k needs 6 splits instead of 1).
  rule.split_clean_tries = 6;
  const SplitRecord now = split_alone(after, rule);
  const double now_wall = thinnest_piece_wall(after, now);
  std::printf("[ split ] before: trial %d, normal (%.3f %.3f %.3f), thinnest %.3f mm; "
              "after: trial %d, normal (%.3f %.3f %.3f), thinnest %.3f mm (recorded %.3f, %u thin)\n",
              was.plane_trial, was.normal[0], was.normal[1], was.normal[2], was_wall, now.plane_trial,
              now.normal[0], now.normal[1], now.normal[2], now_wall, now.thinnest_wall_mm,
              now.thin_pieces);
  EXPECT_LT(was_wall, 0.5) << "the scene: the best-ranked plane leaves thin wedges";
  EXPECT_EQ(was.plane_trial, 0) << "the paper's plane (every plane ties: nothing else is in place)";
  EXPECT_EQ(was.thin_pieces, 2u) << "recorded with the rule off too: both wedges";
  EXPECT_NEAR(was.thinnest_wall_mm, was_wall, 1e-9);
  EXPECT_GE(now_wall, 1.0);
  EXPECT_EQ(now.thin_pieces, 0u);
  EXPECT_NEAR(now.thinnest_wall_mm, now_wall, 1e-9) << "the record is the delivered pieces' walls";
  EXPECT_GE(now.pieces.size(), 2u);
}

// Walls a little under the minimum print: the same bar with a minimum of
// 0.3 mm, where the paper's plane's thinnest wall (0.19 mm) is more than half
// of it, keeps the paper's plane, its thin pieces recorded.
TEST(ExtractPieceWallsTest, APlaneWhoseWallsAreAboveHalfTheMinimumStaysChosen) {
  Case c = long_bar();
  ExtractOptions opt;
  opt.split_clean_tries = 6;  // as above: enough tries to reach a clean plane on this bar
  opt.min_piece_thickness_mm = 0.3;
  const SplitRecord rec = split_alone(c, opt);
  EXPECT_EQ(rec.plane_trial, 0) << "the paper's plane, as with the rule off";
  EXPECT_GE(rec.thin_pieces, 1u) << "its wedges are below 0.3 mm at the cut";
  EXPECT_GE(rec.thinnest_wall_mm, 0.15);
  EXPECT_LT(rec.thinnest_wall_mm, 0.3);
  // Below half the minimum (0.19 mm against 0.4 mm) the plane is passed over.
  Case c2 = long_bar();
  opt.min_piece_thickness_mm = 0.4;
  const SplitRecord rec2 = split_alone(c2, opt);
  EXPECT_NE(rec2.plane_trial, 0);
  EXPECT_GE(rec2.thinnest_wall_mm, 0.4);
}

TEST(ExtractPieceWallsTest, TheCleanTriesAreChecked) {
  for (int v : {-1, 101}) {
    ExtractOptions bad;
    bad.split_clean_tries = v;
    const Status s = extract::check_options(bad);
    ASSERT_FALSE(s.ok());
    EXPECT_NE(s.error().message.find("split_clean_tries"), std::string::npos) << s.error().message;
  }
}

}  // namespace
}  // namespace volseg
