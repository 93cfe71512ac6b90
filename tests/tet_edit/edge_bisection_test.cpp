#include "partition/partition_support.h"

#include <algorithm>

#include "tet_edit/edge_bisection.h"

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

// EdgeSplitter keeps the tets around each vertex in one pool, moving a list
// that outgrows its room to the pool's end. Round after round of splits near
// one corner (lists outgrow their room several times) give the same mesh, bit
// for bit, as a fresh split_edges per round, and the lists stay the tets that
// hold each edge.
TEST(PartitionRefine, SplitterRoundsMatchFreshSplitsWhileListsMove) {
  Case kept = box_case(fixtures::cube_six_colors(4, 4), 4, 4);
  Case fresh = box_case(fixtures::cube_six_colors(4, 4), 4, 4);
  tet_edit::EdgeSplitter splitter(kept.tets);
  size_t done = 0;
  for (int round = 0; round < 8; ++round) {
    // Two opposite edges of each tet at the corner nearest the origin.
    std::vector<tet_edit::EdgeCut> cuts;
    for (uint32_t t = 0; t < kept.tets.num_tets(); ++t) {
      const auto& tet = kept.tets.tets[t];
      const Vec3& a = kept.tets.positions[tet[0]];
      if (a[0] + a[1] + a[2] < 1.5) {
        cuts.push_back({tet[0], tet[1], 0.5});
        cuts.push_back({tet[2], tet[3], 0.3});
      }
    }
    const size_t n = splitter.split(cuts);
    EXPECT_EQ(n, tet_edit::split_edges(fresh.tets, cuts));
    done += n;
    ASSERT_EQ(kept.tets.tets, fresh.tets.tets) << "round " << round;
    ASSERT_EQ(kept.tets.neighbors, fresh.tets.neighbors) << "round " << round;
    ASSERT_EQ(kept.tets.positions, fresh.tets.positions) << "round " << round;
    std::vector<std::vector<uint32_t>> at(kept.tets.positions.size());
    for (uint32_t t = 0; t < kept.tets.num_tets(); ++t)
      for (uint32_t v : kept.tets.tets[t]) at[v].push_back(t);
    std::vector<uint32_t> listed;
    for (const auto& cut : cuts) {
      splitter.tets_of_edge(cut.p, cut.q, listed);
      std::vector<uint32_t> truth;
      for (uint32_t t : at[cut.p])
        if (std::count(kept.tets.tets[t].begin(), kept.tets.tets[t].end(), cut.q)) truth.push_back(t);
      ASSERT_EQ(listed, truth) << "edge " << cut.p << "-" << cut.q << " after round " << round;
    }
  }
  EXPECT_GT(done, 100u);
  splitter.finish();
  EXPECT_EQ(kept.tets.boundary.size(), fresh.tets.boundary.size());
  for (size_t i = 0; i < kept.tets.boundary.size() && i < fresh.tets.boundary.size(); ++i) {
    EXPECT_EQ(kept.tets.boundary[i].tet, fresh.tets.boundary[i].tet);
    EXPECT_EQ(kept.tets.boundary[i].local, fresh.tets.boundary[i].local);
    EXPECT_EQ(kept.tets.boundary[i].input_face, fresh.tets.boundary[i].input_face);
  }
  EXPECT_EQ(kept.tets.tet_labels, fresh.tets.tet_labels);
  expect_consistent_mesh(kept.tets, kept.surface.mesh);
}

}  // namespace
}  // namespace volseg::ptest
