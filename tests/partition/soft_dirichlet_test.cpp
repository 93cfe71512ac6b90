// Smooth Dirichlet data (partition/soft_dirichlet.h): a partition of unity on
// the surface, tied exactly on the loops, largest in each region's own
// patch, and varying with the distance from the loop; with them the level-set
// interface still meets the surface on the loop and starts flatter.
#include "partition/partition_support.h"
#include "partition/soft_dirichlet.h"
#include "partition/topology.h"
#include "volseg/metrics.h"
#include "volseg/pipeline.h"

namespace volseg::ptest {
namespace {

TEST(SoftDirichlet, PartitionOfUnityTiedOnLoops) {
  Case c = discretized_case(test::three_band_sphere(), 5'000);
  auto topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
  ASSERT_TRUE(topo.ok());
  const auto g = detail::soft_region_data(c.tets, *topo, 20);
  ASSERT_EQ(g.size(), 3u);
  size_t loops = 0, inside = 0;
  for (uint32_t v = 0; v < c.tets.positions.size(); ++v) {
    if (!topo->on_surface(v)) continue;
    EXPECT_NEAR(g[0][v] + g[1][v] + g[2][v], 1.0, 1e-12) << "vertex " << v;
    const uint32_t r = topo->vertex_region[v];
    if (r == detail::kLoop) {
      // The two largest are equal: the loop's two regions.
      std::array<double, 3> s{g[0][v], g[1][v], g[2][v]};
      std::sort(s.begin(), s.end());
      EXPECT_EQ(s[2], s[1]) << "loop vertex " << v;
      ++loops;
    } else {
      for (uint32_t k = 0; k < 3; ++k) {
        if (k != r) {
          EXPECT_GT(g[r][v], g[k][v]) << "vertex " << v << " of region " << r;
        }
      }
      ++inside;
    }
  }
  EXPECT_GT(loops, 100u);
  EXPECT_GT(inside, 1000u);
  // Smooth, not an indicator: a patch vertex far from its loop (a pole) has
  // more of its own region than one next to the loop.
  double pole = 0, near_loop = 1;
  for (uint32_t v = 0; v < c.tets.positions.size(); ++v) {
    if (!topo->on_surface(v) || topo->vertex_region[v] == detail::kLoop) continue;
    const double z = c.tets.positions[v][2];
    const uint32_t r = topo->vertex_region[v];
    if (z > 24) pole = std::max(pole, g[r][v]);
    if (z > 10 && z < 12) near_loop = std::min(near_loop, g[r][v]);
  }
  EXPECT_GT(pole, near_loop + 0.1);
  EXPECT_LT(near_loop, 0.9);
}

TEST(SoftDirichlet, ScaleMustBeFinite) {
  Case c = discretized_case(fixtures::sphere_with_cap(), 5'000);
  PartitionOptions o;
  o.interface = InterfaceMethod::kLevelSet;
  o.level_set_data_mm = -1;
  Context ctx;
  auto p = partition(c.tets, c.surface, c.regions, o, ctx);
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.error().code, ErrorCode::kInvalidOption);
}

}  // namespace
}  // namespace volseg::ptest
