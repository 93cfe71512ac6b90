// The collapse step keeps each part's surface a closed manifold: the link
// condition holds in each region's complex too (tet_edit/collapse.cpp,
// links_stay), not only in the whole mesh's. (A property test: these boxes
// pass with the whole mesh's condition alone too; the pinch it guards
// against was seen once, on the sample under a load that changed its
// TetGen mesh, and caught by stage 4's part check.)
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "detail/rebuild_parts.h"
#include "extract/internal.h"
#include "stage4_cases.h"
#include "tet_edit/collapse.h"
#include "tet_edit/plane_cut.h"

namespace volseg {
namespace {

using namespace test;  // NOLINT: the shared cases

// Three regions of a 4×4×4 box (whole cubes, slanted staircases) meeting along a line, each cut by slanted
// planes a few µm off grid vertices (needles, caps and short edges on the
// interfaces and on the outer surface), then the step with its small-angle pass.
TEST(TetEditCollapseRegions, EveryPartStaysAClosedManifold) {
  size_t seeds_failed = 0, collapsed = 0;
  for (int seed = 0; seed < 40; ++seed) {
    Case c = box_case(4, 4, 4, {1, 1, 1}, {0, 0, 0},
                      [](const Vec3& p) { return p[0] + 0.5 * p[2] < 3 ? 0u : (p[1] - 0.3 * p[2] < 1.6 ? 1u : 2u); }, {0, 1, 2});
    Context ctx;
    for (int i = 0; i < 10; ++i) {
      const int k = seed * 10 + i;
      const Vec3 n = unit({std::sin(1.3 * k), std::cos(2.1 * k), 0.5 + std::sin(0.7 * k)});
      const Vec3 x{double(k % 5), double((k / 5) % 5), double((k / 3) % 5)};
      const double off = 2.5e-3 * (1 + k % 4);
      const tet_edit::Plane plane{{x[0] + off * n[0], x[1] + off * n[1], x[2] + off * n[2]}, n};
      auto cut = tet_edit::cut_region(c.tets, c.region, static_cast<uint32_t>(k % 3), plane, 1e-12, ctx);
      ASSERT_TRUE(cut.ok()) << cut.error().to_string();
    }
    tet_edit::CollapseOptions co;
    co.min_edge_rel = 0.025;
    co.min_angle_deg = 1;
    auto r = tet_edit::collapse_short_edges(c.tets, c.region, co, ctx);
    ASSERT_TRUE(r.ok()) << r.error().to_string();
    collapsed += r->collapsed;
    auto parts = detail::rebuild_parts(c.tets, c.region, c.region_label, ctx);
    ASSERT_TRUE(parts.ok()) << parts.error().to_string();
    bool ok = true;
    for (const Part& p : parts->parts) {
      VerifyOptions vo;
      vo.self_intersections = false;
      const PartCheck pc = check_part(p, vo);
      if (!(extract::valid_solid(pc) && pc.single_label)) {
        ok = false;
        std::printf("seed %d: %s\n", seed, pc.message.c_str());
      }
    }
    seeds_failed += !ok;
  }
  std::printf("[ measure ] %zu seeds failed, %zu collapses\n", seeds_failed, collapsed);
  EXPECT_EQ(seeds_failed, 0u);
}

}  // namespace
}  // namespace volseg
