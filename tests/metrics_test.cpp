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

}  // namespace
}  // namespace volseg
