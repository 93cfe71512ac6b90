// A tet_edit test case shared by collapse_test and collapse_float32_test: a
// 4×4×4 box of two regions (x < 2 and the rest) cut exactly, each region in
// turn, by twelve slanted planes passing `offset` to 4 × `offset` mm off grid
// vertices. Small offsets leave slivers and clusters of vertices that close.
#pragma once

#include <gtest/gtest.h>

#include <cmath>

#include "stage4_cases.h"
#include "tet_edit/plane_cut.h"

namespace volseg::test {

inline Case box_with_slanted_cuts(double offset) {
  Case c = box_case(4, 4, 4, {1, 1, 1}, {0, 0, 0}, [](const Vec3& p) { return p[0] < 2 ? 0u : 1u; },
                    {0, 1});
  Context ctx;
  for (int i = 0; i < 12; ++i) {
    const double s = offset * (1 + i % 4);
    const Vec3 n = unit({0.3 * std::sin(i), 0.2 * std::cos(3 * i), 1});
    const tet_edit::Plane plane{{1.0 + 0.2 * (i % 3), 1.0 + 0.3 * (i % 2), 1.0 + s + 0.25 * (i / 4)}, n};
    auto cut = tet_edit::cut_region(c.tets, c.region, i % 2, plane, 1e-12, ctx);
    EXPECT_TRUE(cut.ok()) << cut.error().to_string();
  }
  return c;
}

}  // namespace volseg::test
