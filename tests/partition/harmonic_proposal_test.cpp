// The harmonic proposal solves its fields side by side (CG in lockstep, up to
// 8 fields a group, each step parallel inside, its neighbour lists built in
// parallel): each
// field must come out bit for bit as it does solved alone, and nothing may
// depend on the thread count.
#include "partition/partition_support.h"

#include <tbb/global_control.h>

#include "partition/harmonic_proposal.h"

namespace volseg::ptest {
namespace {

struct Proposal {
  std::vector<uint32_t> region;
  std::vector<std::vector<double>> fields;
  detail::HarmonicStats stats;
};

Proposal propose(const Case& c, const detail::TetTopology& topo) {
  Proposal p;
  Context ctx;
  PartitionOptions o;
  const Status s = detail::harmonic_proposal(c.tets, topo, o, p.region, p.stats, ctx, &p.fields);
  EXPECT_TRUE(s.ok()) << s.error().to_string();
  return p;
}

TEST(HarmonicProposal, FieldsSideBySideEqualEachSolvedAlone) {
  // Six regions: five fields, each converging after its own count.
  const Case c = discretized_case(fixtures::cube_six_colors(), 20'000);
  auto topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
  ASSERT_TRUE(topo.ok()) << topo.error().to_string();
  ASSERT_EQ(topo->num_regions, 6u);
  const Proposal p = propose(c, *topo);
  ASSERT_EQ(p.fields.size(), 6u);
  EXPECT_EQ(p.stats.fields_solved, 5u);
  std::set<uint32_t> counts;
  for (uint32_t r = 0; r < 6; ++r) {
    if (p.stats.region_iterations[r] == 0) continue;  // the derived field: 1 - the others
    counts.insert(p.stats.region_iterations[r]);
    Context ctx;
    auto alone = detail::harmonic_field(c.tets, *topo, PartitionOptions{}, r, detail::FieldSolver::kPcg, ctx);
    ASSERT_TRUE(alone.ok()) << alone.error().to_string();
    EXPECT_EQ(alone->iterations, p.stats.region_iterations[r]) << "region " << r;
    ASSERT_EQ(alone->values.size(), p.fields[r].size());
    size_t differ = 0;
    for (size_t v = 0; v < alone->values.size(); ++v) differ += alone->values[v] != p.fields[r][v];
    EXPECT_EQ(differ, 0u) << "region " << r << ": vertices whose field differs from the field solved alone";
  }
  std::printf("[ measure  ] cube six colours, %zu tets: CG iterations per field %s\n", c.tets.num_tets(),
              [&] {
                std::string s;
                for (uint32_t n : p.stats.region_iterations) s += std::to_string(n) + " ";
                return s;
              }().c_str());
}

TEST(HarmonicProposal, SameProposalOnOneThreadAndOnAll) {
  const Case c = discretized_case(fixtures::torus_two_bands(20, 7, 48, 16), 20'000);
  auto topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
  ASSERT_TRUE(topo.ok()) << topo.error().to_string();
  ASSERT_GT(topo->num_regions, 2u);
  const Proposal all = propose(c, *topo);
  Proposal one;
  {
    tbb::global_control serial(tbb::global_control::max_allowed_parallelism, 1);
    one = propose(c, *topo);
  }
  EXPECT_EQ(one.region, all.region);
  EXPECT_EQ(one.fields, all.fields);
  EXPECT_EQ(one.stats.iterations, all.stats.iterations);
}

}  // namespace
}  // namespace volseg::ptest
