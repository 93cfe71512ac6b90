#include "volseg/fixtures.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "test_support.h"

namespace volseg {
namespace {

void expect_closed_outward(const AttributedMesh& m) {
  EXPECT_EQ(m.mesh.face_labels.size(), m.mesh.triangles.size());
  EXPECT_TRUE(test::topology(m.mesh).closed_manifold_oriented());
  EXPECT_GT(signed_volume(m.mesh), 0);
  for (uint32_t l : used_labels(m.mesh)) EXPECT_NE(m.palette.find(l), nullptr) << l;
}

TEST(Fixtures, SphereWithCap) {
  auto m = fixtures::sphere_with_cap(25, 4, 10);
  expect_closed_outward(m);
  EXPECT_EQ(m.mesh.num_faces(), 5120u);
  EXPECT_EQ(used_labels(m.mesh).size(), 2u);
  // Inscribed polyhedron: a little under the ball's volume.
  double ball = 4.0 / 3.0 * std::numbers::pi * 25 * 25 * 25;
  EXPECT_NEAR(signed_volume(m.mesh) / ball, 1.0, 0.01);
}

TEST(Fixtures, CubeSixColors) {
  auto m = fixtures::cube_six_colors(20, 4);
  expect_closed_outward(m);
  EXPECT_NEAR(signed_volume(m.mesh), 8000.0, 1e-9);
  EXPECT_EQ(used_labels(m.mesh).size(), 6u);
}

TEST(Fixtures, TorusTwoBands) {
  auto m = fixtures::torus_two_bands();
  expect_closed_outward(m);
  EXPECT_EQ(used_labels(m.mesh).size(), 3u);
}

TEST(Fixtures, DumbbellWithRing) {
  auto m = fixtures::dumbbell_with_ring();
  expect_closed_outward(m);
  EXPECT_EQ(used_labels(m.mesh).size(), 2u);
}

}  // namespace
}  // namespace volseg
