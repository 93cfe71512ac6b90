// tet_edit/feature_size.h: the minimum feature size of the cuts, on its own
// and through cut_region (tet_edit/plane_cut.cpp).
#include "tet_edit/feature_size.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "tet_edit/plane_cut.h"
#include "detail/vec3_ops.h"
#include "tet_grid.h"

namespace volseg {
namespace {

using tet_edit::FeatureSize;

TEST(TetEdit, SnapEndPicksTheNearEndWithinEpsilon) {
  const Vec3 a{0, 0, 0}, b{10, 0, 0};
  // The plane x = 0.1: the cut point is 0.1 mm from a.
  EXPECT_EQ(tet_edit::snap_end(a, b, -0.1, 9.9, FeatureSize(0, 0.05, 0)), 0);  // 0.1 < 0.5
  EXPECT_EQ(tet_edit::snap_end(a, b, -0.1, 9.9, FeatureSize(0, 0.005, 0)), -1);  // 0.1 > 0.05
  EXPECT_EQ(tet_edit::snap_end(a, b, -0.1, 9.9, FeatureSize(0, 0, 0.2)), 0);    // absolute
  EXPECT_EQ(tet_edit::snap_end(a, b, -9.95, 0.05, FeatureSize(0, 0.01, 0)), 1);  // near b
  EXPECT_EQ(tet_edit::snap_end(a, b, -5, 5, FeatureSize(0, 0.4, 1)), -1);       // the middle
  EXPECT_FALSE(FeatureSize(1e-9).snaps_along_edges());
}

// The shortest edge of the tets of the mesh, and the smallest tet volume.
void shortest(const TetMesh& m, double& edge, double& volume) {
  edge = 1e300;
  volume = 1e300;
  for (size_t t = 0; t < m.tets.size(); ++t) {
    const auto& q = m.tets[t];
    for (int i = 0; i < 4; ++i)
      for (int j = i + 1; j < 4; ++j)
        edge = std::min(edge, norm(sub(m.positions[q[i]], m.positions[q[j]])));
    volume = std::min(volume, tet_volume(m, t));
  }
}

// A plane passing 1e-4 mm above a layer of grid vertices: an exact cut makes
// edges and tets of that size, the snapped cut none below ε and the same
// total volume, every tet positive, and no vertex moved.
TEST(TetEdit, CutNearVerticesSnapsInsteadOfMakingSlivers) {
  Context ctx;
  for (const bool snap : {false, true}) {
    test::TetGrid g = test::make_tet_grid(4, 4, 4);
    std::vector<uint32_t> region(g.tets.num_tets(), 0);
    const std::vector<Vec3> before = g.tets.positions;
    double volume_before = 0;
    for (size_t t = 0; t < g.tets.num_tets(); ++t) volume_before += tet_volume(g.tets, t);
    const tet_edit::Plane plane{{0, 0, 2.0001}, {0.001, 0.002, 1}};
    const FeatureSize f = snap ? FeatureSize(1e-12, 0.05, 1e-3) : FeatureSize(1e-12);
    auto cut = tet_edit::cut_region(g.tets, region, 0, plane, f, ctx);
    ASSERT_TRUE(cut.ok()) << cut.error().to_string();
    double edge = 0, smallest = 0, volume_after = 0;
    shortest(g.tets, edge, smallest);
    for (size_t t = 0; t < g.tets.num_tets(); ++t) volume_after += tet_volume(g.tets, t);
    EXPECT_NEAR(volume_after, volume_before, 1e-9);
    EXPECT_GT(smallest, 0);
    for (size_t v = 0; v < before.size(); ++v) EXPECT_EQ(g.tets.positions[v], before[v]);
    if (snap) {
      EXPECT_GE(edge, 0.05 * 0.999) << "an edge shorter than ε";
      EXPECT_GT(cut->snapped, 0u);
      // Every tet on one side of the snapped classification.
      for (size_t t = 0; t < g.tets.num_tets(); ++t) {
        bool plus = false, minus = false;
        for (uint32_t v : g.tets.tets[t]) plus |= cut->side[v] > 0, minus |= cut->side[v] < 0;
        EXPECT_FALSE(plus && minus) << "tet " << t;
      }
    } else {
      EXPECT_LT(edge, 2e-4) << "the exact cut should make the sliver the test is about";
    }
  }
}

// pieces_across predicts what cut_region leaves with the same snapping.
TEST(TetEdit, PiecesAcrossSnapsAsTheCutDoes) {
  Context ctx;
  test::TetGrid g = test::make_tet_grid(4, 4, 4);
  std::vector<uint32_t> region(g.tets.num_tets(), 0);
  const tet_edit::Plane plane{{0, 0, 2.0001}, {0.001, 0.002, 1}};
  const FeatureSize f(1e-12, 0.05, 1e-3);
  const tet_edit::PiecesAcross pa = tet_edit::pieces_across(g.tets, region, 0, plane, f);
  auto cut = tet_edit::cut_region(g.tets, region, 0, plane, f, ctx);
  ASSERT_TRUE(cut.ok());
  const tet_edit::Pieces real = tet_edit::pieces_by_side(g.tets, region, 0, cut->side);
  ASSERT_EQ(pa.pieces.pieces.size(), real.pieces.size());
  for (size_t i = 0; i < real.pieces.size(); ++i)
    EXPECT_NEAR(pa.pieces.pieces[i].volume_mm3, real.pieces[i].volume_mm3, 1e-9);
}

}  // namespace
}  // namespace volseg
