#include "partition/partition_support.h"

namespace volseg::ptest {
namespace {

TEST(PartitionRbf, Eq5FixedPointOfALoopOnASphereIsItsCentre) {
  // method-notes §3.2.1: every chord of a curve on a sphere is perpendicular
  // to the radius, so Eq. (5) is minimised (to zero) by the centre and the
  // system is well conditioned: the normals become the sphere's own.
  auto m = fixtures::sphere_with_cap(25, 4, 10);
  auto regions = find_regions(m.mesh);
  ASSERT_TRUE(regions.ok());
  PartitionOptions o;
  for (const Region& r : regions->regions) {
    auto fit = detail::fit_region_rbf(m.mesh, r, o, 1.0);
    ASSERT_TRUE(fit.ok()) << fit.error().to_string();
    EXPECT_FALSE(fit->fallback);
    EXPECT_LT(fit->condition, 10.0);
    EXPECT_LT(std::hypot(fit->c[0], fit->c[1], fit->c[2]), 0.5);
    EXPECT_LT(fit->residual, 1e-6);
    // Interpolation: f = 0 on the loop.
    for (uint32_t v : r.loops[0]) EXPECT_NEAR(fit->f(m.mesh.positions[v]), 0.0, 1e-6);
  }
  // The control point cap samples the loop evenly.
  o.rbf_max_control_points = 20;
  auto capped = detail::fit_region_rbf(m.mesh, regions->regions[0], o, 1.0);
  ASSERT_TRUE(capped.ok());
  EXPECT_EQ(capped->samples, 20u);
}

TEST(PartitionRbf, PlanarLoopFallsBackToTheCentroid) {
  // A loop in a plane makes the Eq. (5) system singular (all chords in the
  // plane): the paper's fallback, the centroid of the region's points.
  Case c = box_case(box_with_top(20, 8, 5.0), 20, 8);  // z = 5 is a grid line: a planar loop
  PartitionOptions o;
  for (const Region& r : c.regions.regions) {
    auto fit = detail::fit_region_rbf(c.surface.mesh, r, o, 1.0);
    ASSERT_TRUE(fit.ok());
    EXPECT_TRUE(fit->fallback) << "condition " << fit->condition;
  }
}


}  // namespace
}  // namespace volseg::ptest
