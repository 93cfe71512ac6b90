// Points of our own for TetGen to insert into a kept mesh
// (core/src/tetrahedralize/interior_points.cpp, docs/method.md §3.1 "Size"):
// inside the solid only, never within the clearance of the surface, the
// same every run, about the count asked; and the plan that uses them gives
// a CAD-like kept surface the size asked, where TetGen alone does not.
#include "tetrahedralize/interior_points.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include "cad_fixtures.h"
#include "tetrahedralize/tetgen_plan.h"
#include "volseg/discretize.h"
#include "volseg/fixtures.h"
#include "volseg/validate.h"

namespace volseg::tetra {
namespace {

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

// Distance from p to triangle abc (Ericson, Real-Time Collision Detection 5.1.5).
double point_triangle_distance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = sub(b, a), ac = sub(c, a), ap = sub(p, a);
  const double d1 = dot(ab, ap), d2 = dot(ac, ap);
  auto at = [&](double v, double w) {
    Vec3 q{a[0] + v * ab[0] + w * ac[0], a[1] + v * ab[1] + w * ac[1],
           a[2] + v * ab[2] + w * ac[2]};
    return std::sqrt(dot(sub(p, q), sub(p, q)));
  };
  if (d1 <= 0 && d2 <= 0) return at(0, 0);
  const Vec3 bp = sub(p, b);
  const double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return at(1, 0);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return at(d1 / (d1 - d3), 0);
  const Vec3 cp = sub(p, c);
  const double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return at(0, 1);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return at(0, d2 / (d2 - d6));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return at(1 - w, w);
  }
  const double denom = 1 / (va + vb + vc);
  return at(vb * denom, vc * denom);
}

double distance_to(const TriMesh& m, const Vec3& p) {
  double d = INFINITY;
  for (const Tri& t : m.triangles)
    d = std::min(
        d, point_triangle_distance(p, m.positions[t[0]], m.positions[t[1]], m.positions[t[2]]));
  return d;
}

std::array<Vec3, 2> bounds(const TriMesh& m) {
  Vec3 lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
  for (const Vec3& p : m.positions)
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], p[k]), hi[k] = std::max(hi[k], p[k]);
  return {lo, hi};
}

// The needle box is a box: inside is inside its bounds, and the distance
// from the surface is checked against every triangle.
TEST(InteriorPoints, InsideAndNeverWithinTheClearance) {
  const TriMesh box = needle_box(30);
  const auto [lo, hi] = bounds(box);
  InteriorPointsOptions o;
  o.spacing_mm = 2.5;
  Context ctx;
  auto pts = interior_points(box, o, ctx);
  ASSERT_TRUE(pts.ok()) << pts.error().to_string();
  EXPECT_NEAR(pts->clearance_mm, o.clearance * std::sqrt(3.0) / 2 * o.spacing_mm, 1e-12);
  // A 20 mm box less the clearance on each side holds about 2 (20 - 2c)^3 / h^3.
  const double inner = 20 - 2 * pts->clearance_mm;
  const double expected = 2 * inner * inner * inner / std::pow(o.spacing_mm, 3);
  EXPECT_GT(static_cast<double>(pts->count()), 0.7 * expected);
  EXPECT_LT(static_cast<double>(pts->count()), 1.3 * expected);
  for (size_t i = 0; i < pts->count(); ++i) {
    const Vec3 p{pts->xyz[3 * i], pts->xyz[3 * i + 1], pts->xyz[3 * i + 2]};
    for (int k = 0; k < 3; ++k) {
      ASSERT_GT(p[k], lo[k]) << "point " << i << " outside";
      ASSERT_LT(p[k], hi[k]) << "point " << i << " outside";
    }
    ASSERT_GE(distance_to(box, p), pts->clearance_mm) << "point " << i;
  }
}

// A torus (a hole through it): the points stay in the ring, none in the hole
// or outside, each at least the clearance from the surface.
TEST(InteriorPoints, RingHoldsPointsOnlyInsideItsTube) {
  const TriMesh ring = fixtures::torus_two_bands(20, 6, 48, 24).mesh;  // R 20, r 6
  InteriorPointsOptions o;
  o.spacing_mm = 1.5;
  Context ctx;
  auto pts = interior_points(ring, o, ctx);
  ASSERT_TRUE(pts.ok()) << pts.error().to_string();
  ASSERT_GT(pts->count(), 100u);
  for (size_t i = 0; i < pts->count(); ++i) {
    const double x = pts->xyz[3 * i], y = pts->xyz[3 * i + 1], z = pts->xyz[3 * i + 2];
    const double rho = std::hypot(x, y) - 20;
    ASSERT_LT(std::hypot(rho, z), 6) << "point " << i << " outside the tube";
  }
  for (size_t i = 0; i < pts->count(); i += 7) {
    const Vec3 p{pts->xyz[3 * i], pts->xyz[3 * i + 1], pts->xyz[3 * i + 2]};
    ASSERT_GE(distance_to(ring, p), pts->clearance_mm) << "point " << i;
  }
}

TEST(InteriorPoints, SamePointsEveryRunAndOthersForAnotherSeed) {
  const TriMesh box = needle_box(30);
  InteriorPointsOptions o;
  o.spacing_mm = 3;
  Context ctx;
  auto a = interior_points(box, o, ctx), b = interior_points(box, o, ctx);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->xyz, b->xyz);
  o.seed += 1;
  auto c = interior_points(box, o, ctx);
  ASSERT_TRUE(c.ok());
  EXPECT_NE(a->xyz, c->xyz);
}

TEST(InteriorPoints, CountAskedWithinTheSlack) {
  const TriMesh box = needle_box(30);
  Context ctx;
  for (size_t count : {500u, 5'000u, 20'000u}) {
    auto pts = interior_points_for_count(box, count, 8000, InteriorPointsOptions{}, ctx);
    ASSERT_TRUE(pts.ok()) << pts.error().to_string();
    EXPECT_NEAR(static_cast<double>(pts->count()), static_cast<double>(count),
                kCountSlack * static_cast<double>(count) + 1)
        << "spacing " << pts->spacing_mm;
  }
}

TEST(InteriorPoints, BadSpacingIsATypedError) {
  const TriMesh box = needle_box(4);
  Context ctx;
  for (double h : {0.0, -1.0, std::nan(""), 1e-4}) {
    InteriorPointsOptions o;
    o.spacing_mm = h;
    auto pts = interior_points(box, o, ctx);
    ASSERT_FALSE(pts.ok()) << h;
    EXPECT_EQ(pts.error().code, ErrorCode::kInvalidOption);
  }
  InteriorPointsOptions o;
  o.jitter = o.clearance;  // could move a point across the surface
  EXPECT_FALSE(interior_points(box, o, ctx).ok());
}

// The pin plate is kept; TetGen keeping its big needle faces refines almost
// nothing near them, whatever the bound. With our points inserted the count
// lands within the tolerance of the target, the same every run, the
// boundary still exactly the input's triangles, nothing thrown away.
TEST(KeptFill, PinPlateGetsTheAskedSize) {
  const TriMesh slab = pin_plate();
  {
    AttributedMesh am;
    am.mesh = slab;
    am.mesh.face_labels.assign(slab.triangles.size(), 0);
    am.mesh.face_labels[0] = 1;  // two labels, as validate() wants
    Context vctx;
    const ValidationResult v = validate(am, ValidateOptions{}, vctx);
    ASSERT_TRUE(v.report.ok()) << v.report.first_error().to_string();
    EXPECT_FALSE(v.report.flipped);
    EXPECT_NEAR(v.report.volume_mm3, (40 * 20 + 12 * 8) * 2, 1e-6);
  }
  DiscretizeOptions o;
  o.target_tets = 30'000;
  uint64_t first = 0;
  for (int run = 0; run < 2; ++run) {
    Context ctx;
    auto d = discretize(slab, o, ctx);
    ASSERT_TRUE(d.ok()) << d.error().to_string();
    EXPECT_EQ(d->stats.tetgen_boundary, "keep") << d->stats.tetgen_choice_reason;
    EXPECT_GT(d->stats.interior_points, 0u) << d->stats.interior_points_reason;
    EXPECT_NE(d->stats.interior_points_reason.find("points inserted"), std::string::npos);
    for (const std::string& w : ctx.warnings())  // a fill that worked is no warning
      EXPECT_EQ(w.find("points inserted"), std::string::npos) << w;
    const double n = static_cast<double>(d->tets.num_tets());
    EXPECT_GE(n, (1 - kCountTolerance) * static_cast<double>(o.target_tets))
        << d->stats.tetgen_switches;
    EXPECT_LE(n, (1 + kCountTolerance) * static_cast<double>(o.target_tets))
        << d->stats.tetgen_switches;
    EXPECT_EQ(d->stats.discarded_seconds, 0);
    EXPECT_EQ(d->tets.boundary.size(), slab.triangles.size());
    if (run == 0)
      first = d->tets.num_tets();
    else
      EXPECT_EQ(d->tets.num_tets(), first) << "not deterministic";
  }
}

// Asked for fewer than the kept surface forces: no points, no bound, and the
// warning names the smallest size (TetGen's count), which is what is used.
TEST(KeptFill, FewerThanTheSurfaceForcesGetsTheSmallestAndSaysSo) {
  const TriMesh slab = pin_plate();
  DiscretizeOptions o;
  o.target_tets = 100;
  Context ctx;
  auto d = discretize(slab, o, ctx);
  ASSERT_TRUE(d.ok()) << d.error().to_string();
  EXPECT_EQ(d->stats.interior_points, 0u);
  expect_surface_bound_used_and_said(*d, ctx);
}

}  // namespace
}  // namespace volseg::tetra
