#include "volseg/metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "volseg/fixtures.h"

namespace volseg {
namespace {

TEST(Metrics, SphereHasMeanCurvatureOneOverRadius) {
  auto m = fixtures::sphere_with_cap(25, 4, 100).mesh;  // closed: every vertex interior
  SurfaceMetrics s = surface_metrics(m.positions, m.triangles);
  EXPECT_EQ(s.interior_vertices, m.num_vertices());
  EXPECT_NEAR(s.mean_abs_curvature, 1.0 / 25, 0.02 / 25);
  EXPECT_NEAR(s.area_mm2, 4 * std::numbers::pi * 25 * 25, 0.01 * 4 * std::numbers::pi * 625);
}

TEST(Metrics, FlatGridHasZeroCurvatureAndExcludesBoundary) {
  std::vector<Vec3> p;
  std::vector<Tri> t;
  const int n = 6;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) p.push_back({1.0 * i, 1.0 * j, 3.0});
  auto id = [&](int i, int j) { return static_cast<uint32_t>(i * (n + 1) + j); };
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      t.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      t.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  SurfaceMetrics s = surface_metrics(p, t);
  EXPECT_EQ(s.interior_vertices, static_cast<size_t>((n - 1) * (n - 1)));
  EXPECT_NEAR(s.mean_abs_curvature, 0, 1e-12);
  EXPECT_NEAR(s.area_mm2, n * n, 1e-9);
  // Lifting one interior vertex bends the surface: curvature appears.
  p[id(3, 3)][2] += 0.5;
  EXPECT_GT(surface_metrics(p, t).mean_abs_curvature, 0.01);
}

// A quarter cylinder of radius r (|H| = 1 / (2r)) joined tangentially to a
// flat strip of the same arc length (|H| = 0), both w mm wide: the surface's
// mean |H| is 1 / (4r). The strip has `strip_refine` times the cylinder's
// vertex spacing in each direction, so it holds most of the vertices.
void cylinder_and_strip(double r, double w, int n, int strip_refine, std::vector<Vec3>& p, std::vector<Tri>& t) {
  const double arc = r * std::numbers::pi / 2;
  // Columns along the profile: the cylinder from angle π/2 to 0 in n steps,
  // then the strip (x from 0 to -arc at z = r) in n * strip_refine steps.
  std::vector<std::pair<Vec3, int>> columns;  // profile point (x, z) and rows across
  for (int i = 0; i <= n; ++i) {
    const double a = std::numbers::pi / 2 * (n - i) / n;  // ends at angle 0, where the strip starts
    columns.push_back({{r * std::sin(a), 0, r - r * std::cos(a)}, n});
  }
  const int m = n * strip_refine;
  for (int i = 1; i <= m; ++i) columns.push_back({{-arc * i / m, 0, 0}, m});
  // Rows: each column has its own row count; join columns with the coarser
  // spacing by fans where the counts differ.
  std::vector<std::vector<uint32_t>> ids;
  for (const auto& [q, rows] : columns) {
    ids.emplace_back();
    for (int j = 0; j <= rows; ++j) {
      ids.back().push_back(static_cast<uint32_t>(p.size()));
      p.push_back({q[0], w * j / rows, q[2]});
    }
  }
  for (size_t c = 0; c + 1 < ids.size(); ++c) {
    const auto &a = ids[c], &b = ids[c + 1];
    const size_t na = a.size() - 1, nb = b.size() - 1;
    // Walk both columns by their y, always advancing the one whose next
    // vertex is lower (a strip triangulation of two polylines).
    size_t i = 0, j = 0;
    while (i < na || j < nb) {
      const bool step_a = j == nb || (i < na && static_cast<double>(i + 1) / na <= static_cast<double>(j + 1) / nb);
      if (step_a) t.push_back({a[i], a[i + 1], b[j]}), ++i;
      else t.push_back({a[i], b[j + 1], b[j]}), ++j;
    }
  }
}

// The mean |H| is a mean over the surface (issue 21): where most vertices
// lie must not matter. A mean over the vertices reads the finely meshed
// flat strip's 0 for nearly all of them.
TEST(Metrics, MeanCurvatureIsOverTheAreaNotTheVertices) {
  const double r = 10, expected = 1 / (4 * r);
  for (int refine : {1, 4}) {
    std::vector<Vec3> p;
    std::vector<Tri> t;
    cylinder_and_strip(r, 20, 24, refine, p, t);
    const SurfaceMetrics s = surface_metrics(p, t);
    const double arc = r * std::numbers::pi / 2;
    EXPECT_NEAR(s.area_mm2, 2 * arc * 20, 0.01 * 2 * arc * 20);
    // Within 10 %: the column where the two meet reads half of each side.
    EXPECT_NEAR(s.mean_abs_curvature, expected, 0.1 * expected) << "strip refined " << refine << "x";
    // (A mean over the vertices gave 0.0029 with the strip refined 4x: its
    // vertices outnumber the cylinder's 15 to 1.)
  }
}

// An n x n grid of unit squares in the plane z = 0, bent up by `bend_deg`
// about the line x = n/2 (0: flat).
void bent_grid(int n, double bend_deg, std::vector<Vec3>& p, std::vector<Tri>& t) {
  const double c = std::cos(bend_deg * std::numbers::pi / 180), s = std::sin(bend_deg * std::numbers::pi / 180);
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const double x = i - n / 2.0;
      p.push_back(x <= 0 ? Vec3{x, double(j), 0} : Vec3{x * c, double(j), x * s});
    }
  auto id = [&](int i, int j) { return static_cast<uint32_t>(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      t.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      t.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
}

FoldMetrics bent_grid_folds(double bend_deg) {
  std::vector<Vec3> p;
  std::vector<Tri> t;
  bent_grid(8, bend_deg, p, t);
  return fold_metrics(p, t, 30, 1);
}

TEST(FoldMetrics, FlatGridNeitherFoldsNorExceedsItsDisk) {
  const FoldMetrics m = bent_grid_folds(0);
  EXPECT_EQ(m.fold_fraction, 0);
  EXPECT_NEAR(m.flatness, 1, 1e-12);
  EXPECT_NEAR(m.min_edge_mm, 1, 1e-12);
}

TEST(FoldMetrics, BentGridFoldsOnlyAtTheBendAndOnlyPastTheAngle) {
  const FoldMetrics m = bent_grid_folds(60);
  // Only the 8 edges on the bend fold.
  EXPECT_GT(m.fold_fraction, 0);
  EXPECT_LT(m.fold_fraction, 0.1);
  EXPECT_GT(m.rim_fold_fraction, 0);       // the bend reaches the grid's boundary
  EXPECT_GT(m.interior_fold_fraction, 0);  // and crosses its middle
  // Two halves of area 32 with normals 60° apart: |vector area| = 32 sqrt(3).
  EXPECT_NEAR(m.flatness, 2 / std::sqrt(3.0), 1e-9);
  EXPECT_EQ(bent_grid_folds(20).fold_fraction, 0);  // 20° is not a fold
}


// The printer-scale measure (issue 21): a sphere's 1/R, a real fold's
// integral, and a 1 µm dent on needle triangles that the cotangent
// Laplacian turns into a spike but no printer resolves.
TEST(CurvatureAtScale, SphereHasOneOverRadius) {
  auto m = fixtures::sphere_with_cap(25, 4, 100).mesh;
  EXPECT_NEAR(mean_abs_curvature_at_scale(m.positions, m.triangles, 1.0), 1.0 / 25, 0.1 / 25);
  EXPECT_NEAR(mean_abs_curvature_at_scale(m.positions, m.triangles, 3.0), 1.0 / 25, 0.1 / 25);
}

TEST(CurvatureAtScale, FlatIsZeroAndAFoldIsItsAngleOverTheArea) {
  std::vector<Vec3> p;
  std::vector<Tri> t;
  bent_grid(8, 0, p, t);
  EXPECT_NEAR(mean_abs_curvature_at_scale(p, t, 1.0), 0, 1e-12);
  p.clear(), t.clear();
  bent_grid(8, 60, p, t);
  // ∫H dA = ½ · 8 mm · π/3 over 64 mm² (less near the grid's boundary, where balls are cut).
  const double expected = 0.5 * 8 * std::numbers::pi / 3 / 64;
  const double h = mean_abs_curvature_at_scale(p, t, 1.0);
  EXPECT_GT(h, 0.8 * expected);
  EXPECT_LT(h, 1.1 * expected);
}

TEST(CurvatureAtScale, AMicronDentOnNeedlesStaysSmall) {
  std::vector<Vec3> p;
  std::vector<Tri> t;
  bent_grid(8, 0, p, t);
  // Split the diagonal of the square at (4, 4) by a vertex 1 µm from its
  // end (two needles and two slivers), lifted 1 µm.
  const auto id = [](int i, int j) { return static_cast<uint32_t>(j * 9 + i); };
  const uint32_t u = id(4, 4), w = id(5, 5), x = id(5, 4), y = id(4, 5);
  const uint32_t m = static_cast<uint32_t>(p.size());
  const double along = 1e-3 / std::sqrt(2.0);
  p.push_back({p[u][0] + along, p[u][1] + along, p[u][2] + 1e-3});
  std::vector<Tri> split;
  for (const Tri& f : t) {
    if (f == Tri{u, x, w}) split.push_back({u, x, m}), split.push_back({m, x, w});
    else if (f == Tri{u, w, y}) split.push_back({u, m, y}), split.push_back({m, w, y});
    else split.push_back(f);
  }
  ASSERT_EQ(split.size(), t.size() + 2);
  // The cotangent Laplacian makes of it 0.018 1/mm over the grid, nearly half
  // of what a 25 mm sphere has everywhere (the needles do fold by 45° along
  // their 1 mm edges: that is the surface at the scale of its vertices).
  EXPECT_GT(surface_metrics(p, split).mean_abs_curvature, 0.4 / 25);
  EXPECT_LT(mean_abs_curvature_at_scale(p, split, 1.0), 1e-3);
}

}  // namespace
}  // namespace volseg
