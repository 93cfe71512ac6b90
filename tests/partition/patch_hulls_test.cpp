// Small patches stay in their hulls (partition/patch_hulls.h,
// partition/hull_refinement.h): a patch over one edge of a 16 mm cube (the
// top where x > 4 and the +x side where z > 4) spans the wedge x + z >= 12,
// 3 % of the cube. The random walker's region of it reaches far past that
// wedge into the cube, where the part could only leave along (1, 0, 1) if it
// did not; bounded, the part keeps to the wedge (tets by their centroids)
// and its forced tets are refined towards it. Two overlapping hulls facing
// apart are parted by a plane, along which the tets are cut.
#include "partition/partition_support.h"
#include "partition/harmonic_proposal.h"
#include "partition/hull_refinement.h"
#include "partition/patch_hulls.h"
#include "tet_edit/edge_bisection.h"

namespace volseg::ptest {
namespace {

constexpr double kSize = 16, kEdge = 12;  // the cube, and the wedge's plane x + z = kEdge

Case edge_patch() {
  auto m = fixtures::cube_six_colors(kSize, 16);
  for (size_t f = 0; f < m.mesh.num_faces(); ++f) {
    const Vec3 c = face_centroid(m.mesh, f);
    m.mesh.face_labels[f] = (c[2] > 7.99 && c[0] > 4) || (c[0] > 7.99 && c[2] > 4);
  }
  m.palette.entries.resize(2);
  return box_case(std::move(m), kSize, 16);
}

uint32_t patch_region(const Case& c) {
  for (uint32_t r = 0; r < c.regions.regions.size(); ++r)
    if (c.regions.regions[r].label == 1) return r;
  ADD_FAILURE() << "no region of label 1";
  return 0;
}

Vec3 centroid(const TetMesh& m, uint32_t t) {
  Vec3 c{0, 0, 0};
  for (uint32_t v : m.tets[t])
    for (int k = 0; k < 3; ++k) c[k] += m.positions[v][k] / 4;
  return c;
}

// How far (mm) the region's tets reach past the wedge's plane.
double reach_past_wedge(const Case& c, const std::vector<uint32_t>& reg, uint32_t r) {
  double worst = 0;
  for (uint32_t t = 0; t < reg.size(); ++t) {
    if (reg[t] != r) continue;
    for (uint32_t v : c.tets.tets[t]) {
      const Vec3& p = c.tets.positions[v];
      worst = std::max(worst, (kEdge - p[0] - p[2]) / std::sqrt(2.0));
    }
  }
  return worst;
}

TEST(PatchHulls, BoundsTheSmallEdgePatchToItsWedgeOnly) {
  Case c = edge_patch();
  auto topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
  ASSERT_TRUE(topo.ok());
  ASSERT_EQ(topo->num_regions, 2u);
  const auto hulls = detail::small_patch_hulls(c.tets, *topo, 0, 0.05);
  const uint32_t r = patch_region(c);
  ASSERT_TRUE(hulls[r].bounded);
  EXPECT_NEAR(hulls[r].volume, 0.5 * 4 * 4 * kSize, 1e-6);
  EXPECT_FALSE(hulls[1 - r].bounded);  // the rest of the cube: its hull is the cube
  EXPECT_TRUE(hulls[r].contains({7, 0, 7}));
  EXPECT_FALSE(hulls[r].contains({5.9, 0, 5.9}));
  // With a tighter share the patch is not small.
  EXPECT_FALSE(detail::small_patch_hulls(c.tets, *topo, 0, 0.02)[r].bounded);
  // A flat patch spans no volume: unbounded, unless moved by a depth (its prism).
  Case flat = box_case(box_with_top(kSize, 16, 7.99), kSize, 16);
  auto ft = detail::build_tet_topology(flat.tets, flat.surface.mesh.num_faces(), flat.regions);
  ASSERT_TRUE(ft.ok());
  const uint32_t fr = patch_region(flat);
  EXPECT_FALSE(detail::small_patch_hulls(flat.tets, *ft, 0, 0.05)[fr].bounded);
  const auto prism = detail::small_patch_hulls(flat.tets, *ft, 0.5, 0.05)[fr];
  ASSERT_TRUE(prism.bounded);
  EXPECT_NEAR(prism.volume, kSize * kSize * 0.5, 1e-6);
}

TEST(PatchHulls, KeepsTheRandomWalkersRegionInsideTheHull) {
  Case c = edge_patch();
  auto topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
  ASSERT_TRUE(topo.ok());
  const uint32_t r = patch_region(c);
  const auto hulls = detail::small_patch_hulls(c.tets, *topo, 0, 0.05);
  PartitionOptions o;
  Context ctx;
  std::vector<uint32_t> free_reg, bounded_reg;
  detail::HarmonicStats st;
  ASSERT_TRUE(detail::harmonic_proposal(c.tets, *topo, o, free_reg, st, ctx).ok());
  detail::HarmonicStats bst;
  ASSERT_TRUE(detail::harmonic_proposal(c.tets, *topo, o, bounded_reg, bst, ctx, nullptr, &hulls).ok());
  uint64_t outside_free = 0, outside_bounded = 0;
  for (uint32_t t = 0; t < c.tets.num_tets(); ++t) {
    if (topo->fixed[t] != detail::kNoRegion || hulls[r].contains(centroid(c.tets, t))) continue;
    outside_free += free_reg[t] == r;
    outside_bounded += bounded_reg[t] == r;
  }
  EXPECT_GT(outside_free, 100u) << "the unbounded random walker should reach past the wedge";
  EXPECT_EQ(outside_bounded, 0u);
  EXPECT_GE(bst.hull_bounded_tets, outside_free);
  // Inside the wedge, only the patch's region takes tets.
  for (uint32_t t = 0; t < c.tets.num_tets(); ++t) {
    if (topo->fixed[t] != detail::kNoRegion || !hulls[r].contains(centroid(c.tets, t))) continue;
    EXPECT_EQ(bounded_reg[t], r);
  }
}

// Two small squares facing apart, one on the top of the cube and one under
// it (a contact over its leg), with hulls 9 mm deep: they overlap in
// |z| < 1 and are parted at z = 0, halfway between the paintings. A grid of
// 15 cells puts no vertex on that plane.
Case opposite_squares() {
  auto m = fixtures::cube_six_colors(kSize, 15);
  for (size_t f = 0; f < m.mesh.num_faces(); ++f) {
    const Vec3 c = face_centroid(m.mesh, f);
    const bool square = std::fabs(c[0]) < 1.7 && std::fabs(c[1]) < 1.7;  // 3 x 3 cells
    m.mesh.face_labels[f] = square && c[2] > 7.99 ? 1 : square && c[2] < -7.99 ? 2 : 0;
  }
  m.palette.entries.resize(3);
  return box_case(std::move(m), kSize, 15);
}

uint32_t region_of_label(const Case& c, uint32_t label) {
  for (uint32_t r = 0; r < c.regions.regions.size(); ++r)
    if (c.regions.regions[r].label == label) return r;
  ADD_FAILURE() << "no region of label " << label;
  return 0;
}

TEST(PatchHulls, PartsOverlappingHullsFacingApartAndCutsAlongThePlane) {
  Case c = opposite_squares();
  auto topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
  ASSERT_TRUE(topo.ok());
  ASSERT_TRUE(topo->conflicts.empty());
  const uint32_t top = region_of_label(c, 1), bottom = region_of_label(c, 2);
  const auto hulls = detail::small_patch_hulls(c.tets, *topo, 9, 0.05);
  ASSERT_TRUE(hulls[top].bounded && hulls[bottom].bounded) << topo->num_regions << " " << top << " " << bottom;
  EXPECT_NEAR(hulls[top].pull[2], 1, 1e-9);
  EXPECT_NEAR(hulls[bottom].pull[2], -1, 1e-9);
  ASSERT_EQ(hulls[top].separators.size(), 1u);
  ASSERT_EQ(hulls[bottom].separators.size(), 1u);
  EXPECT_EQ(hulls[top].separators[0].other, bottom);
  EXPECT_NEAR(hulls[top].separators[0].t, 0, 1e-9);
  // Each keeps its side of z = 0, where both reached before.
  EXPECT_TRUE(hulls[top].contains({0, 0, 0.5}));
  EXPECT_FALSE(hulls[top].contains({0, 0, -0.5}));
  EXPECT_TRUE(hulls[bottom].contains({0, 0, -0.5}));
  EXPECT_FALSE(hulls[bottom].contains({0, 0, 0.5}));
  // Without the depth the hulls are flat: unbounded, nothing to part.
  const auto flat = detail::small_patch_hulls(c.tets, *topo, 0, 0.05);
  EXPECT_FALSE(flat[top].bounded);

  double volume = 0;
  for (size_t t = 0; t < c.tets.num_tets(); ++t) volume += tet_volume(c.tets, t);
  Context ctx;
  auto added = detail::cut_at_separators(c.tets, hulls, ctx);
  ASSERT_TRUE(added.ok()) << added.error().message;
  EXPECT_GT(*added, 0u);
  expect_consistent_mesh(c.tets, c.surface.mesh);
  double after = 0;
  for (size_t t = 0; t < c.tets.num_tets(); ++t) after += tet_volume(c.tets, t);
  EXPECT_NEAR(after, volume, 1e-9 * volume);
  // No tet within the hulls' boxes crosses z = 0 any more; outside them the mesh is as it was.
  size_t crossing_inside = 0, crossing_outside = 0;
  for (const auto& q : c.tets.tets) {
    double lo = 1e300, hi = -1e300, reach = 0;
    for (uint32_t v : q) {
      const Vec3& p = c.tets.positions[v];
      lo = std::min(lo, p[2]), hi = std::max(hi, p[2]);
      reach = std::max({reach, std::fabs(p[0]), std::fabs(p[1])});
    }
    if (lo < -1e-9 && hi > 1e-9) ++(reach <= hulls[top].hi[0] + 1e-9 ? crossing_inside : crossing_outside);
  }
  EXPECT_EQ(crossing_inside, 0u);
  EXPECT_GT(crossing_outside, 0u);
  auto cut_topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
  ASSERT_TRUE(cut_topo.ok());
  EXPECT_TRUE(cut_topo->conflicts.empty());
  // A second cut finds nothing across the plane.
  auto again = detail::cut_at_separators(c.tets, hulls, ctx);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, 0u);
}

TEST(PatchHulls, PartitionRefinesForcedTetsTowardsTheHull) {
  Case c = edge_patch();
  const uint32_t r = patch_region(c);
  const size_t before = c.tets.num_tets();
  PartitionOptions o;
  o.small_patch_volume = 0.05;
  o.min_thickness_mm = 0;
  Context ctx;
  auto p = partition(c.tets, c.surface, c.regions, o, ctx);
  ASSERT_TRUE(p.ok()) << p.error().message;
  expect_valid(c, *p);
  EXPECT_GT(c.tets.num_tets(), before);  // the forced tets at the wedge's plane were bisected
  // The free random walker reaches 2 mm and more past the plane; bounded, a
  // tet whose centroid is inside the wedge reaches less than a tet's size.
  EXPECT_LT(reach_past_wedge(c, p->tet_region, r), 1.0);
  // With the thickness step on (1 mm), the hull is the wedge and the wall
  // under it, x + z >= 11: the part grows only inside it.
  Case t = edge_patch();
  o.min_thickness_mm = 1;
  auto q = partition(t.tets, t.surface, t.regions, o, ctx);
  ASSERT_TRUE(q.ok()) << q.error().message;
  expect_valid(t, *q);
  EXPECT_LT(reach_past_wedge(t, q->tet_region, r), 1 / std::sqrt(2.0) + 1.0);
}

}  // namespace
}  // namespace volseg::ptest
