// partition/conflict_rounds.h: the rounds that find only the split tets'
// conflicts give the mesh of a bisect_edges and a full topology build per
// round, bit for bit, and leave no conflict.
#include "partition/partition_support.h"
#include "test_support.h"

#include "partition/conflict_rounds.h"

namespace volseg::ptest {
namespace {

TEST(PartitionConflictRounds, MatchBisectionsWithAFullRebuildPerRound) {
  // Kuhn tets spanning the cube's edges touch the inside of two sides'
  // patches; their bisections make new conflicts for more than one round.
  for (uint64_t target : {20'000, 60'000}) {
    Case c = discretized_case(fixtures::cube_six_colors(), target);
    const size_t nf = c.surface.mesh.num_faces();
    auto topo = detail::build_tet_topology(c.tets, nf, c.regions);
    ASSERT_TRUE(topo.ok()) << topo.error().message;
    ASSERT_FALSE(topo->conflicts.empty());

    TetMesh reference = c.tets;
    size_t reference_bisected = 0, rounds = 0;
    for (auto t = topo; !t->conflicts.empty(); ++rounds) {
      ASSERT_LT(rounds, 40u);
      std::vector<std::pair<uint32_t, uint32_t>> edges;
      for (const detail::Conflict& k : t->conflicts) edges.push_back({k.a, k.b});
      reference_bisected += tet_edit::bisect_edges(reference, edges);
      t = detail::build_tet_topology(reference, nf, c.regions);
      ASSERT_TRUE(t.ok()) << t.error().message;
    }
    EXPECT_GT(rounds, 1u) << target << ": a single round tests no later one";
    std::printf("target %llu: %zu rounds, %zu edges\n", (unsigned long long)target, rounds, reference_bisected);

    Context ctx;
    auto bisected = detail::bisect_conflicts(c.tets, c.regions, topo->conflicts, 40, ctx);
    ASSERT_TRUE(bisected.ok()) << bisected.error().message;
    EXPECT_EQ(*bisected, reference_bisected);
    test::expect_same_tet_mesh(c.tets, reference);
    expect_consistent_mesh(c.tets, c.surface.mesh);
    auto after = detail::build_tet_topology(c.tets, nf, c.regions);
    ASSERT_TRUE(after.ok());
    EXPECT_TRUE(after->conflicts.empty());
  }
}

TEST(PartitionConflictRounds, TooFewRoundsFailWithTheConflictsLeft) {
  Case c = discretized_case(fixtures::cube_six_colors(), 20'000);
  auto topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
  ASSERT_TRUE(topo.ok());
  Context ctx;
  auto r = detail::bisect_conflicts(c.tets, c.regions, topo->conflicts, 1, ctx);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kPartitionFailed);
  EXPECT_NE(r.error().message.find("after 1 bisection rounds"), std::string::npos) << r.error().message;

  TetMesh untouched = c.tets;
  auto none = detail::bisect_conflicts(c.tets, c.regions, {}, 1, ctx);
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(*none, 0u);
  test::expect_same_tet_mesh(c.tets, untouched);
}

}  // namespace
}  // namespace volseg::ptest
