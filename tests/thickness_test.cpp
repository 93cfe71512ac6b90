#include "volseg/thickness.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "grid_scene.h"
#include "volseg/parts.h"

namespace volseg {
namespace {

using Scene = test::GridScene;

// Length of the first stretch of the ray p + t u (t > 0) inside `inside`,
// by marching: independent of the mesh and of CGAL.
double march(const std::function<bool(const Vec3&)>& inside, const Vec3& p, const Vec3& u) {
  const double step = 1e-3;
  double t = step / 2;
  while (t < 100) {
    const Vec3 q{p[0] + t * u[0], p[1] + t * u[1], p[2] + t * u[2]};
    if (!inside(q)) return t;
    t += step;
  }
  return INFINITY;
}

// A 10 x 10 x 2 slab split at x = 5: the part x < 5 is 2 mm thick between its
// top and bottom faces, 10 mm across y.
TEST(ThicknessTest, SlabMeasuresItsThickness) {
  Scene s = test::partition_grid(test::make_tet_grid(20, 20, 4, {0.5, 0.5, 0.5}),
                       [](const Vec3& p) { return p[0] < 5 ? 0u : 1u; }, {0, 1});
  ThicknessOptions o;
  o.spacing_mm = 0.6;  // contours at x = 4.4, 3.8, 3.2, 2.6: off the grid lines
  o.contours = 4;
  o.min_thickness_mm = 1.0;
  Context ctx;
  auto r = part_thickness(s.ps.parts[0], o, ctx);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  const ThicknessStats& st = *r;
  ASSERT_FALSE(st.samples.empty());
  EXPECT_EQ(st.misses, 0u);
  size_t across_z = 0, across_y = 0;
  for (const ThicknessSample& smp : st.samples) {
    // Geodesic distance from the loop x = 5 is exact on these flat faces.
    EXPECT_NEAR(smp.position[0], 5 - smp.distance_mm, 1e-9);
    EXPECT_NEAR(smp.distance_mm, smp.contour * o.spacing_mm, 1e-12);
    if (std::fabs(std::fabs(smp.inward[2]) - 1) < 1e-12) {
      EXPECT_NEAR(smp.thickness_mm, 2.0, 1e-9);
      ++across_z;
    } else {
      ASSERT_NEAR(std::fabs(smp.inward[1]), 1, 1e-12) << "no samples expected on the x = 0 side";
      EXPECT_NEAR(smp.thickness_mm, 10.0, 1e-9);
      ++across_y;
    }
  }
  EXPECT_GT(across_z, across_y);
  EXPECT_NEAR(st.min_mm, 2.0, 1e-9);
  EXPECT_NEAR(st.median_mm, 2.0, 1e-9);
  EXPECT_EQ(st.fraction_ok, 1.0);

  // Contours along the grid lines put samples on mesh edges: the ray must not
  // stop at the neighbouring face it starts on.
  ThicknessOptions on_grid = o;
  on_grid.spacing_mm = 0.5;
  auto g = part_thickness(s.ps.parts[0], on_grid, ctx);
  ASSERT_TRUE(g.ok());
  ASSERT_FALSE(g->samples.empty());
  for (const ThicknessSample& smp : g->samples) {
    const double expected = std::fabs(smp.inward[2]) > 0.5 ? 2.0 : 10.0;
    EXPECT_NEAR(smp.thickness_mm, expected, 1e-6) << smp.position[0] << " " << smp.position[1];
  }

  // Above the slab's thickness only the samples measured across y pass.
  o.min_thickness_mm = 3.0;
  auto r3 = part_thickness(s.ps.parts[0], o, ctx);
  ASSERT_TRUE(r3.ok());
  EXPECT_DOUBLE_EQ(r3->fraction_ok, static_cast<double>(across_y) / (across_y + across_z));
}

// A top layer 1 mm thick over y < 5 and 3 mm thick over y > 5: the fraction of
// samples thicker than 2 mm is the fraction whose ray stays in the part longer.
TEST(ThicknessTest, FractionOnAPartThinOnOneSide) {
  auto floor_z = [](double y) { return y < 5 ? 3.0 : 1.0; };
  Scene s = test::partition_grid(test::make_tet_grid(20, 20, 8, {0.5, 0.5, 0.5}),
                       [&](const Vec3& p) { return p[2] > floor_z(p[1]) ? 1u : 0u; }, {0, 1});
  const Part& top = s.ps.parts[1];
  auto inside = [&](const Vec3& q) {
    return q[0] > 0 && q[0] < 10 && q[1] > 0 && q[1] < 10 && q[2] < 4 && q[2] > floor_z(q[1]);
  };
  ThicknessOptions o;
  o.spacing_mm = 0.45;
  o.contours = 6;
  o.min_thickness_mm = 2.0;
  Context ctx;
  auto r = part_thickness(top, o, ctx);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  ASSERT_GT(r->samples.size(), 50u);
  EXPECT_EQ(r->misses, 0u);
  size_t thick = 0, thin = 0;
  for (const ThicknessSample& smp : r->samples) {
    const double expected = march(inside, smp.position, smp.inward);
    EXPECT_NEAR(smp.thickness_mm, expected, 2e-3)
        << "at " << smp.position[0] << " " << smp.position[1] << " " << smp.position[2];
    (expected >= o.min_thickness_mm ? thick : thin)++;
  }
  EXPECT_GT(thin, 0u);
  EXPECT_GT(thick, 0u);
  EXPECT_DOUBLE_EQ(r->fraction_ok, static_cast<double>(thick) / (thick + thin));
  EXPECT_NEAR(r->min_mm, 1.0, 1e-9);

  // Same input, same samples.
  auto again = part_thickness(top, o, ctx);
  ASSERT_TRUE(again.ok());
  ASSERT_EQ(again->samples.size(), r->samples.size());
  for (size_t i = 0; i < r->samples.size(); ++i) {
    EXPECT_EQ(again->samples[i].position, r->samples[i].position);
    EXPECT_EQ(again->samples[i].thickness_mm, r->samples[i].thickness_mm);
  }
}

// A 10 x 10 x 4 box. Split at x = 5 with a 4.5 mm minimum, the samples whose
// ray runs across z are thin because the box is (thin_input: the same ray
// against the input surface is 4 mm), while those across x and y reach 5 and
// 10 mm: every attainable sample meets the minimum. Split instead into a
// 1 mm floor under the rest with a 2 mm minimum, the floor's rays across z
// are 1 mm where the input gives 4 mm: attainable, and failed.
TEST(ThicknessTest, SamplesWhereTheInputItselfIsThinAreToldApart) {
  Context ctx;
  ThicknessOptions o;
  o.spacing_mm = 0.45;
  o.contours = 4;
  o.min_thickness_mm = 4.5;
  Scene halves = test::partition_grid(test::make_tet_grid(20, 20, 8, {0.5, 0.5, 0.5}),
                                      [](const Vec3& p) { return p[0] < 5 ? 0u : 1u; }, {0, 1});
  auto h = measure_thickness(halves.ps, o, ctx);
  ASSERT_TRUE(h.ok()) << h.error().to_string();
  for (const ThicknessStats& st : *h) {
    size_t across_z = 0;
    for (const ThicknessSample& smp : st.samples) {
      const bool z = std::fabs(smp.inward[2]) > 0.5;
      across_z += z;
      EXPECT_NEAR(smp.input_mm, z ? 4.0 : 10.0, 1e-6) << smp.position[0] << " " << smp.position[2];
    }
    ASSERT_GT(across_z, 0u);
    ASSERT_LT(across_z, st.samples.size());
    EXPECT_EQ(st.thin_input, across_z);
    EXPECT_LT(st.fraction_ok, 1.0);
    EXPECT_EQ(st.fraction_ok_attainable, 1.0);
  }

  o.min_thickness_mm = 2.0;
  Scene floor = test::partition_grid(test::make_tet_grid(20, 20, 8, {0.5, 0.5, 0.5}),
                                     [](const Vec3& p) { return p[2] < 1 ? 0u : 1u; }, {0, 1});
  auto f = measure_thickness(floor.ps, o, ctx);
  ASSERT_TRUE(f.ok()) << f.error().to_string();
  const ThicknessStats& st = (*f)[0];
  size_t across_z = 0;
  for (const ThicknessSample& smp : st.samples) across_z += std::fabs(smp.inward[2]) > 0.5;
  ASSERT_GT(across_z, 0u);
  EXPECT_EQ(st.thin_input, 0u);
  EXPECT_DOUBLE_EQ(st.fraction_ok_attainable, st.fraction_ok);
  EXPECT_DOUBLE_EQ(st.fraction_ok, 1.0 - static_cast<double>(across_z) / st.samples.size());

  // part_thickness alone has no input surface: nothing is thin_input.
  auto alone = part_thickness(floor.ps.parts[0], o, ctx);
  ASSERT_TRUE(alone.ok());
  EXPECT_EQ(alone->thin_input, 0u);
  for (const ThicknessSample& smp : alone->samples) EXPECT_TRUE(std::isinf(smp.input_mm));
}

// measure_thickness measures the parts side by side, the largest first: each
// part's stats must be part_thickness's of that part alone, bit for bit and
// in part order (input_mm aside, which only the set gives), and of two
// malformed parts the first in part order is the one reported.
TEST(ThicknessTest, PartsMeasuredSideBySideAreEachMeasuredAlone) {
  Scene s = test::partition_grid(test::make_tet_grid(16, 12, 6, {0.5, 0.5, 0.5}),
                                 [](const Vec3& p) {
                                   if (p[0] < 1.5) return 0u;
                                   if (p[0] < 5.5) return p[2] < 1.2 ? 1u : 2u;
                                   return p[1] < 2 ? 3u : 4u;
                                 },
                                 {0, 1, 2, 3, 4});
  ThicknessOptions o;
  o.spacing_mm = 0.35;
  o.contours = 6;
  Context ctx;
  auto all = measure_thickness(s.ps, o, ctx);
  ASSERT_TRUE(all.ok()) << all.error().to_string();
  ASSERT_EQ(all->size(), s.ps.parts.size());
  size_t sampled = 0;
  for (size_t i = 0; i < s.ps.parts.size(); ++i) {
    auto alone = part_thickness(s.ps.parts[i], o, ctx);
    ASSERT_TRUE(alone.ok());
    const ThicknessStats& st = (*all)[i];
    EXPECT_EQ(st.part, alone->part);
    EXPECT_EQ(st.misses, alone->misses);
    EXPECT_EQ(st.min_mm, alone->min_mm);
    EXPECT_EQ(st.median_mm, alone->median_mm);
    EXPECT_EQ(st.fraction_ok, alone->fraction_ok);
    ASSERT_EQ(st.samples.size(), alone->samples.size()) << "part " << i;
    sampled += !st.samples.empty();
    for (size_t k = 0; k < st.samples.size(); ++k) {
      EXPECT_EQ(st.samples[k].face, alone->samples[k].face);
      EXPECT_EQ(st.samples[k].position, alone->samples[k].position);
      EXPECT_EQ(st.samples[k].thickness_mm, alone->samples[k].thickness_mm);
    }
  }
  EXPECT_GE(sampled, 4u) << "most parts have samples";
  PartSet broken = s.ps;
  broken.parts[3].face_neighbor.pop_back();
  broken.parts[1].face_neighbor.pop_back();
  auto bad = measure_thickness(broken, o, ctx);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("part 1"), std::string::npos) << bad.error().message;
  // Global ids are the input surface's alone (built beside the parts): an
  // error value, never a read out of range.
  PartSet stray = s.ps;
  stray.parts[2].global_vertex[0] = static_cast<uint32_t>(stray.positions.size());
  auto off = measure_thickness(stray, o, ctx);
  ASSERT_FALSE(off.ok());
  EXPECT_EQ(off.error().code, ErrorCode::kInvalidOption);
  EXPECT_NE(off.error().message.find("part 2"), std::string::npos) << off.error().message;
}

TEST(ThicknessTest, EnclosedPartHasNoSamplesAndBadOptionsAreErrors) {
  Scene s = test::partition_grid(test::make_tet_grid(8, 8, 8), [](const Vec3& p) {
    const double dx = p[0] - 4, dy = p[1] - 4, dz = p[2] - 4;
    return dx * dx + dy * dy + dz * dz < 2.5 * 2.5 ? 1u : 0u;
  }, {0, 1});
  Context ctx;
  auto all = measure_thickness(s.ps, {}, ctx);
  ASSERT_TRUE(all.ok()) << all.error().to_string();
  ASSERT_EQ(all->size(), 2u);
  // The shell's outer faces never meet an interface face: no loops, no samples.
  EXPECT_TRUE((*all)[0].samples.empty());
  EXPECT_TRUE((*all)[1].samples.empty());

  ThicknessOptions bad;
  bad.spacing_mm = 0;
  EXPECT_EQ(part_thickness(s.ps.parts[0], bad, ctx).error().code, ErrorCode::kInvalidOption);
  bad = {};
  bad.contours = 0;
  EXPECT_EQ(part_thickness(s.ps.parts[0], bad, ctx).error().code, ErrorCode::kInvalidOption);
  Part broken = s.ps.parts[0];
  broken.mesh.triangles[0][1] = 1u << 30;
  EXPECT_EQ(part_thickness(broken, {}, ctx).error().code, ErrorCode::kInvalidOption);

  Context cancelled;
  cancelled.cancel();
  EXPECT_EQ(measure_thickness(s.ps, {}, cancelled).error().code, ErrorCode::kCancelled);
}

}  // namespace
}  // namespace volseg
