// The bi-split's wedge estimate (issue 21, the thickness goal): a split plane
// that meets the surface at a grazing angle leaves a thin wedge on its acute
// side; split.cpp estimates that surface per plane and, when the chosen
// plane leaves too much of it, tilts or moves the plane (thicken_wedges).
#include <gtest/gtest.h>

#include <cmath>

#include "extract/internal.h"
#include "volseg/extract.h"

namespace volseg {
namespace {

// Where a plane crosses a surface face at the angle a, the strip of the
// face within wall / tan a of the crossing is thinner than the wall.
TEST(ExtractSplitWedgeTest, ThinWedgeAreaGrowsAsThePlaneGrazesTheFace) {
  const std::array<Vec3, 3> face{Vec3{0, 0, 0}, Vec3{10, 0, 0}, Vec3{0, 10, 0}};
  auto area = [&](double deg) {  // the plane through x = 2, its normal tilted `deg` from +x towards +z
    const double a = deg * extract::kPi / 180;
    const Vec3 n{std::cos(a), 0, std::sin(a)};
    double side[3];
    for (int k = 0; k < 3; ++k) side[k] = n[0] * (face[k][0] - 2) + n[2] * face[k][2];
    return extract::thin_wedge_area(face, side, n, 1.0);
  };
  // Square to the face: no wedge. The crossing is 8 long (x = 2, y 0-8).
  EXPECT_NEAR(area(0), 0, 1e-12);
  EXPECT_NEAR(area(60), 8 / std::tan(30 * extract::kPi / 180), 1e-9);  // 30° between plane and face
  EXPECT_NEAR(area(80), 8 / std::tan(10 * extract::kPi / 180), 1e-9);
  EXPECT_GT(area(80), area(60));
  EXPECT_NEAR(area(89.9), 8 * 20.0, 1e-9);  // nearly in the face: at most 20 walls wide
  // Twice the wall, twice the strip.
  double side[3] = {-2 * std::cos(1.0), 8 * std::cos(1.0), -2 * std::cos(1.0)};
  const Vec3 n{std::cos(1.0), 0, std::sin(1.0)};
  EXPECT_NEAR(extract::thin_wedge_area(face, side, n, 2.0), 2 * extract::thin_wedge_area(face, side, n, 1.0),
              1e-9);
  // A plane that misses the face leaves nothing there.
  double away[3] = {1, 2, 3};
  EXPECT_EQ(extract::thin_wedge_area(face, away, Vec3{0, 0, 1}, 1.0), 0.0);
}

TEST(ExtractSplitWedgeTest, TheThinFractionLimitIsChecked) {
  for (double v : {-0.1, 1.5, std::nan("")}) {
    ExtractOptions bad;
    bad.split_max_thin_fraction = v;
    const Status s = extract::check_options(bad);
    ASSERT_FALSE(s.ok());
    EXPECT_NE(s.error().message.find("split_max_thin_fraction"), std::string::npos) << s.error().message;
  }
  ExtractOptions off;
  off.split_max_thin_fraction = 1;  // the step off
  EXPECT_TRUE(extract::check_options(off).ok());
}

}  // namespace
}  // namespace volseg
