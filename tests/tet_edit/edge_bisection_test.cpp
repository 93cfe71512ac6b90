#include "partition/partition_support.h"

namespace volseg::ptest {
namespace {

TEST(PartitionRefine, BisectionSeparatesContactsWithTwoPatches) {
  // After stage 1's split, Kuhn tets spanning a cube edge still touch the
  // inside of both sides' patches (a vertex or an edge of each): conflicts.
  // Bisecting the edges between the contacts removes them and keeps the
  // mesh consistent.
  Case c = box_case(fixtures::cube_six_colors(20, 4), 20, 4);
  auto topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
  ASSERT_TRUE(topo.ok());
  const size_t before = topo->conflicts.size();
  EXPECT_GT(before, 0u);  // tets spanning a cube edge touch both sides' patches
  const double volume = total_volume(c.tets);
  for (int round = 0; round < 10 && !topo->conflicts.empty(); ++round) {
    std::vector<std::pair<uint32_t, uint32_t>> edges;
    for (const auto& k : topo->conflicts) edges.push_back({k.a, k.b});
    EXPECT_GT(tet_edit::bisect_edges(c.tets, edges), 0u);
    expect_consistent_mesh(c.tets, c.surface.mesh);
    topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
    ASSERT_TRUE(topo.ok());
  }
  EXPECT_TRUE(topo->conflicts.empty());
  EXPECT_NEAR(total_volume(c.tets), volume, 1e-9 * volume);
}


}  // namespace
}  // namespace volseg::ptest
