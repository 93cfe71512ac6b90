// The bi-split's trial planes and their ranking (extract/split_planes.cpp).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "extract/split_planes.h"
#include "volseg/extract.h"
#include "volseg/parts.h"

namespace volseg {
namespace {

using extract::PlaneScore;
using extract::rank_planes;

// The first split of knot-300k with the level set (part 2, 37.6k mm³, its
// lock small: local planes were added), four of its 30 estimates: a local
// plane chipping 10 % off the part, with the best worst clearance; the
// plane across the part tilted toward o_i (the one that frees the knot in
// one split); an even cut with a worse clearance; a plane with fewer
// pieces passing.
std::vector<PlaneScore> knot_first_split() {
  return {{true, true, 1, 0.500, -0.0718},   // 0: fewer passing
          {true, true, 2, 0.895, -0.0718},   // 1: the local chip
          {true, true, 2, 0.637, -0.2411},   // 2: the tilted plane across the part
          {true, true, 2, 0.597, -0.5504},   // 3: even, a worse clearance
          {true, false, 0, 1, -3},           // 4: one piece after merging
          {false, false, 0, 1, -3}};         // 5: a tet in the plane: its cut decides
}

TEST(ExtractSplitRank, OnASmallLockChipsRankAfterCutsAcrossThePart) {
  const std::vector<size_t> order = rank_planes(knot_first_split(), true);
  // Inexact first; then 2 pieces passing: the two cuts across the part by
  // clearance, then the chip (89.5 % of the part in one piece); then fewer
  // passing; the unusable last.
  EXPECT_EQ(order, (std::vector<size_t>{5, 2, 3, 1, 0, 4}));
}

TEST(ExtractSplitRank, OnALargeLockTheClearanceDecidesAsBefore) {
  // Much of the shared area blocks o_i (the LQFP's body among its pins):
  // the chips get no penalty.
  const std::vector<size_t> order = rank_planes(knot_first_split(), false);
  EXPECT_EQ(order, (std::vector<size_t>{5, 1, 2, 3, 0, 4}));
}

TEST(ExtractSplitRank, APlaneCuttingAQuarterOffIsNoChip) {
  // The shares of dragon-300k's first split with the level set: the local
  // plane that frees it in one split keeps 73 % of the part, a more even
  // cut 57 % (and needs 2 splits); the other figures made up. Cutting a
  // quarter off is no chip: the clearance decides.
  const std::vector<PlaneScore> dragon{{true, true, 1, 0.57, -0.30}, {true, true, 1, 0.73, -0.10}};
  EXPECT_EQ(rank_planes(dragon, true), (std::vector<size_t>{1, 0}));
}

TEST(ExtractSplitRank, TiesGoToTheEarlierTrial) {
  const std::vector<PlaneScore> same(4, PlaneScore{true, true, 1, 0.5, -0.2});
  for (bool even_first : {false, true})
    EXPECT_EQ(rank_planes(same, even_first), (std::vector<size_t>{0, 1, 2, 3}));
}

TEST(ExtractSplitRank, ThePlaneAcrossThePartIsAlsoTriedTiltedTowardTheBlockedDirection) {
  PartSet set;
  Part p;
  for (int i = 0; i < 8; ++i) {
    set.positions.push_back({(i & 1) * 20.0, (i & 2) * 2.0, (i & 4) * 1.0});
    p.global_vertex.push_back(static_cast<uint32_t>(i));
  }
  Vec3 o{0.3, 0.2, 1};
  normalize(o);
  const extract::PaperPlane pp = extract::paper_plane(set.positions, o);
  const ExtractOptions opt;
  const std::vector<tet_edit::Plane> planes = extract::trial_planes(set, p, pp, opt);
  ASSERT_EQ(planes.size(), 15u);
  for (size_t i = 0; i < 13; ++i) EXPECT_NEAR(dot(planes[i].normal, o), 0, 1e-12) << "trial " << i;
  const double c = std::cos(M_PI / 8), s = std::sin(M_PI / 8);
  for (size_t i : {13, 14}) {
    const double sign = i == 13 ? 1 : -1;
    EXPECT_NEAR(dot(planes[i].normal, pp.m0), c, 1e-12);
    EXPECT_NEAR(dot(planes[i].normal, o), sign * s, 1e-12);
    EXPECT_NEAR(dot(planes[i].normal, pp.n0), 0, 1e-12);
    EXPECT_NEAR(norm(sub(planes[i].anchor, pp.anchor)), 0, 1e-12) << "through the interface centroid";
  }
  ExtractOptions fewer;
  fewer.plane_trials = 13;  // the trials before session 27
  EXPECT_EQ(extract::trial_planes(set, p, pp, fewer).size(), 13u);
}

// A small lock: a 1,000 mm² face shared with a part in place that clears
// o_i = +z, and a 10 mm² one that blocks it (1 % of the shared area). The
// local planes go through the blocking face's centroid, normal to o_i, to
// the paper's normal and to the third axis, at offsets 0, ±2 and ±4 mean
// edges; a lock of half the shared area adds none.
TEST(ExtractSplitRank, LocalPlanesGoThroughASmallLocksBlockingFaces) {
  PartSet set;
  set.positions = {{0, 0, 0}, {0, 50, 0}, {40, 0, 0}, {1, 1, 5}, {5, 1, 5}, {1, 6, 5}};
  Part p;
  p.global_vertex = {0, 1, 2, 3, 4, 5};
  p.mesh.positions = set.positions;
  p.mesh.triangles = {{0, 1, 2}, {3, 4, 5}};  // facing -z (clears +z), facing +z (blocks)
  p.face_neighbor = {1, 1};
  const std::vector<char> in_place{0, 1};
  const Vec3 o{0, 0, 1};
  const extract::PaperPlane pp = extract::paper_plane(set.positions, o);
  const ExtractOptions opt;
  std::vector<tet_edit::Plane> planes;
  ASSERT_TRUE(extract::add_local_planes(set, p, in_place, o, pp, 0.5, opt, planes));
  ASSERT_EQ(planes.size(), 15u);
  const Vec3 c{7.0 / 3, 8.0 / 3, 5};
  EXPECT_NEAR(norm(sub(planes[0].anchor, c)), 0, 1e-12);
  EXPECT_NEAR(dot(planes[0].normal, o), 1, 1e-12);
  for (size_t i = 0; i < planes.size(); ++i) {
    const double off = dot(sub(planes[i].anchor, c), planes[i].normal);
    EXPECT_NEAR(norm(sub(planes[i].anchor, add(c, scale(planes[i].normal, off)))), 0, 1e-12) << i;
    const double offsets[5] = {0, 1, 1, 2, 2};  // 0, ±2, ±4 mean edges of 0.5 mm
    EXPECT_NEAR(std::abs(off), offsets[i % 5], 1e-12) << i;
  }
  // Grow the blocking face to 1,000 mm² too: half the shared area blocks.
  set.positions[4] = {41, 1, 5};
  set.positions[5] = {1, 51, 5};
  planes.clear();
  EXPECT_FALSE(extract::add_local_planes(set, p, in_place, o, pp, 0.5, opt, planes));
  EXPECT_TRUE(planes.empty());
}

}  // namespace
}  // namespace volseg
