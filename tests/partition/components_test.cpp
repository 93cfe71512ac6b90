// partition/components.h: the components found block by block side by side
// are those of one serial search, numbered alike (by their smallest tet).
#include "partition/partition_support.h"

#include <random>

#include "partition/components.h"

namespace volseg::ptest {
namespace {

// The serial search, numbering components in the order of their smallest tet.
detail::Components serial_components(const TetMesh& m, const detail::TetTopology& topo,
                                     const std::vector<uint32_t>& reg) {
  detail::Components c;
  const uint32_t nt = static_cast<uint32_t>(m.tets.size());
  c.of_tet.assign(nt, detail::kNoRegion);
  for (uint32_t seed = 0; seed < nt; ++seed) {
    if (c.of_tet[seed] != detail::kNoRegion) continue;
    const uint32_t id = c.count();
    c.region.push_back(reg[seed]);
    c.first_tet.push_back(seed);
    c.size.push_back(0);
    c.fixed_count.push_back(0);
    std::vector<uint32_t> stack{seed};
    c.of_tet[seed] = id;
    while (!stack.empty()) {
      const uint32_t t = stack.back();
      stack.pop_back();
      ++c.size[id];
      c.fixed_count[id] += topo.fixed[t] != detail::kNoRegion;
      for (int32_t nb : m.neighbors[t])
        if (nb >= 0 && c.of_tet[nb] == detail::kNoRegion && reg[nb] == reg[seed]) c.of_tet[nb] = id, stack.push_back(nb);
    }
  }
  return c;
}

// Each component's tets listed once, ascending, in its CSR row.
void expect_rows_list_the_components(const detail::Components& c) {
  ASSERT_EQ(c.start.size(), c.count() + 1u);
  ASSERT_EQ(c.tets.size(), c.of_tet.size());
  std::vector<std::vector<uint32_t>> want(c.count());
  for (uint32_t t = 0; t < c.of_tet.size(); ++t) want[c.of_tet[t]].push_back(t);
  for (uint32_t i = 0; i < c.count(); ++i)
    EXPECT_EQ(std::vector<uint32_t>(c.tets.begin() + c.start[i], c.tets.begin() + c.start[i + 1]), want[i]) << i;
}

TEST(PartitionComponents, BlocksSideBySideGiveTheSerialComponents) {
  Case c = box_case(box_with_top(20, 10, 0.1), 20, 10);
  auto topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
  ASSERT_TRUE(topo.ok());
  const size_t nt = c.tets.num_tets();
  ASSERT_GT(nt, 1000u);
  std::mt19937 rng(7);
  // Slabs of tets (components crossing the blocks), random tets (many small
  // ones), and a single region (one component spanning every block).
  std::vector<std::vector<uint32_t>> cases(3, std::vector<uint32_t>(nt));
  for (size_t t = 0; t < nt; ++t) {
    const Vec3& p = c.tets.positions[c.tets.tets[t][0]];
    cases[0][t] = static_cast<uint32_t>(p[2] / 5) % 2;
    cases[1][t] = rng() % 3;
    cases[2][t] = 0;
  }
  for (const auto& reg : cases) {
    detail::Components got;
    detail::compute_components(c.tets, *topo, reg, got);
    const detail::Components want = serial_components(c.tets, *topo, reg);
    EXPECT_GT(want.count(), 0u);
    EXPECT_EQ(got.of_tet, want.of_tet);
    EXPECT_EQ(got.region, want.region);
    EXPECT_EQ(got.size, want.size);
    EXPECT_EQ(got.fixed_count, want.fixed_count);
    EXPECT_EQ(got.first_tet, want.first_tet);
    expect_rows_list_the_components(got);
  }
}

}  // namespace
}  // namespace volseg::ptest
