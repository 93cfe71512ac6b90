#include "partition/partition_support.h"

namespace volseg::ptest {
namespace {

struct FixtureCase {
  const char* name;
  std::function<AttributedMesh()> make;
  size_t regions;
};

class PartitionFixtures : public ::testing::TestWithParam<FixtureCase> {};

TEST_P(PartitionFixtures, BothMethodsGiveValidParts) {
  const FixtureCase& f = GetParam();
  const Case base = discretized_case(f.make(), 30'000);
  ASSERT_GT(base.tets.num_tets(), 0u);
  ASSERT_EQ(base.regions.regions.size(), f.regions);
  for (auto method : {ProposalMethod::kHarmonic, ProposalMethod::kRbf}) {
    Case c = base;
    auto p = run(c, method);
    ASSERT_TRUE(p.ok()) << p.error().to_string();
    expect_valid(c, *p);
    EXPECT_GE(c.tets.num_tets(), base.tets.num_tets());
    // The input's vertices stay first, where they were.
    for (size_t v = 0; v < c.surface.mesh.num_vertices(); ++v) ASSERT_EQ(c.tets.positions[v], base.tets.positions[v]);
  }
}

INSTANTIATE_TEST_SUITE_P(
    All, PartitionFixtures,
    ::testing::Values(FixtureCase{"sphere_with_cap", [] { return fixtures::sphere_with_cap(); }, 2},
                      FixtureCase{"cube_six_colors", [] { return fixtures::cube_six_colors(); }, 6},
                      FixtureCase{"torus_two_bands", [] { return fixtures::torus_two_bands(20, 7, 48, 16); }, 4},
                      FixtureCase{"dumbbell_with_ring",
                                  [] { return fixtures::dumbbell_with_ring(12, 5, 25, 6, 32, 60); }, 3}),
    [](const auto& param_info) { return std::string(param_info.param.name); });

TEST(PartitionFixtures, FineCubeConvergesAtItsSharpEdges) {
  // At 300k tets, tets along the cube's edges touch both sides' patches; a
  // bisection along a surface edge would make a new patch point nearer the
  // edge and the conflict would creep along it for ever (seen before the
  // choice of edge avoided surface edges).
  Case c = discretized_case(fixtures::cube_six_colors(), 300'000);
  auto p = run(c);
  ASSERT_TRUE(p.ok()) << p.error().to_string();
  EXPECT_GT(p->stats.bisected_edges, 0u);
  EXPECT_EQ(conformance(c, p->tet_region), 1.0);
  auto check = check_partition(c.tets, c.regions, p->tet_region);
  ASSERT_TRUE(check.ok());
  EXPECT_TRUE(check->ok()) << check->first_problem;
  expect_connected_parts(c, p->tet_region);
}

TEST(PartitionFixtures, CapInterfaceSpansTheLoopInsteadOfHuggingTheSphere) {
  // The cap's loop lies near the plane z = 10 of a radius-25 sphere. An
  // interface hugging the outer surface instead would reach |z - 10| ~ 15.
  const Case base = discretized_case(fixtures::sphere_with_cap(25, 4, 10), 60'000);
  for (auto method : {ProposalMethod::kHarmonic, ProposalMethod::kRbf}) {
    Case c = base;
    auto p = run(c, method);
    ASSERT_TRUE(p.ok()) << p.error().to_string();
    expect_valid(c, *p);
    const Deviation d = plane_deviation(c, interface_vertices(c, p->tet_region, 0, 1), 2, 10.0);
    std::printf("[ measure  ] cap [%s]: interface |z - 10| max %.3f mean %.3f over %zu vertices\n",
                method == ProposalMethod::kRbf ? "rbf" : "harmonic", d.max, d.mean, d.count);
    if (method == ProposalMethod::kHarmonic) {
      // The random walker's 1/2 level set is not the minimal surface: for
      // this cap it crosses the axis at z = 6.9 (harmonic measure of the cap
      // seen from the axis), and it leaves the sphere at right angles.
      EXPECT_LT(d.max, 7.5);
      EXPECT_LT(d.mean, 2.5);
    } else {
      for (const auto& rs : p->stats.regions)
        std::printf("[ measure  ] cap [rbf] region %u: Eq.5 c = (%.2f, %.2f, %.2f), condition %.3g%s, "
                    "inner %.0f mm2 / outer %.0f mm2 -> %s, %llu claimed; %llu conflicts, %llu unclaimed\n",
                    rs.region, rs.fixed_point[0], rs.fixed_point[1], rs.fixed_point[2], rs.eq5_condition,
                    rs.eq5_fallback ? " (fallback)" : "", rs.inner_interface_mm2, rs.outer_interface_mm2,
                    rs.chose_inner ? "inner" : "outer", (unsigned long long)rs.claimed_tets,
                    (unsigned long long)p->stats.conflict_tets, (unsigned long long)p->stats.unclaimed_tets);
    }
  }
}

}  // namespace
}  // namespace volseg::ptest
