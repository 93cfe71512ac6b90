// The collapse after stage 4's loop (extract_loop.cpp) keeps the plan's
// clearances on the interface faces it changes. A part the loop gave up on
// has no clearance to keep: the slivers at its interfaces go too, so its
// files are float32-clean (issue 21: on the KiCad LQFP the given-up parts
// kept faces whose corners fall together in float32, and PrusaSlicer and
// the delivery check flagged them).
#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "stage4_cases.h"
#include "tet_edit/plane_cut.h"
#include "volseg/extract.h"

namespace volseg {
namespace {

using namespace test;  // NOLINT: the shared cases

TEST(ExtractCollapse, SliversAtAGivenUpPartGoToo) {
  // The locked ring, cut by six slanted planes 50-200 nm above grid vertices
  // on its interface with the bar (x = ±1, y = ±1.8): float32's step there
  // is 120-240 nm, so the cuts' vertices fall together with the grid's in a
  // file (28 pairs). Main's filter refused their collapses against the
  // ring's failed direction and left them.
  Case c = ring_on_bar();
  Context ctx;
  const std::array<std::array<double, 2>, 4> corners{{{1, 1.8}, {-1, -1.8}, {1, -1.8}, {-1, 1.8}}};
  for (int i = 0; i < 6; ++i) {
    const double s = 5e-8 * (1 + i % 4);
    const Vec3 n = unit({0.3 * std::sin(i), 0.2 * std::cos(3 * i), 1});
    const tet_edit::Plane plane{{corners[i % 4][0], corners[i % 4][1], -1.1 + 1.1 * (i / 4) + s}, n};
    auto cut = tet_edit::cut_region(c.tets, c.region, 1, plane, 1e-12, ctx);
    ASSERT_TRUE(cut.ok()) << cut.error().to_string();
  }
  finish(c);
  ASSERT_GT(float32_merges(c.parts), 0u) << "the reproducer: the cuts' files would be degenerate";

  ExtractOptions opt;
  opt.max_splits = 0;  // the ring cannot leave: it is given up
  const ExtractionPlan plan = run(c, opt);
  ASSERT_EQ(plan.unextractable, std::vector<uint32_t>{1});
  EXPECT_GT(plan.collapsed_edges, 0u);
  expect_valid(c);
  EXPECT_EQ(float32_merges(c.parts), 0u) << "vertices of a given-up part still fall together in float32";
}

}  // namespace
}  // namespace volseg
