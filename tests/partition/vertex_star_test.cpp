#include "partition/partition_support.h"

namespace volseg::ptest {
namespace {

TEST(PartitionRefine, StarSplitLeavesOnlyTheVertexsOwnSurfaceContacts) {
  // The cleanup's last resort at a stuck vertex: afterwards an interior
  // vertex's tets touch no surface at all, and a surface vertex's tets touch
  // it only at its surface neighbours, through new interior vertices; the
  // mesh stays consistent and no tet gains a second region's contact.
  const double h = 20.0 / 6;
  for (const bool on_surface : {false, true}) {
    SCOPED_TRACE(on_surface ? "loop vertex" : "interior vertex");
    Case c = box_case(box_with_top(20, 6, 0.1), 20, 6);  // loop at z = 0
    const uint32_t v = on_surface ? vertex_at(c.tets, {-10, 0, 0}) : vertex_at(c.tets, {-10 + h, -10 + h, 0});
    auto topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
    ASSERT_TRUE(topo.ok());
    ASSERT_TRUE(topo->conflicts.empty());
    ASSERT_EQ(topo->on_surface(v), on_surface);
    const double volume = total_volume(c.tets);
    const size_t nv = c.tets.positions.size(), nt = c.tets.num_tets();
    std::vector<uint32_t> reg(nt);
    for (size_t i = 0; i < nt; ++i) reg[i] = static_cast<uint32_t>(i % 2);
    const std::vector<uint32_t> reg_before = reg;
    std::vector<std::pair<uint32_t, uint32_t>> edges;
    detail::star_split_edges(c.tets, *topo, v, edges);
    ASSERT_FALSE(edges.empty());
    EXPECT_EQ(tet_edit::bisect_all(c.tets, edges, &reg), edges.size());
    expect_consistent_mesh(c.tets, c.surface.mesh);
    EXPECT_NEAR(total_volume(c.tets), volume, 1e-9 * volume);
    ASSERT_EQ(reg.size(), c.tets.num_tets());
    for (size_t i = 0; i < nt; ++i) EXPECT_EQ(reg[i], reg_before[i]);  // parents keep their index and region
    topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
    ASSERT_TRUE(topo.ok());
    EXPECT_TRUE(topo->conflicts.empty());
    size_t star = 0;
    for (uint32_t k = topo->star_start[v]; k < topo->star_start[v + 1]; ++k, ++star) {
      const uint32_t t = topo->star_tets[k];
      if (!on_surface) {
        EXPECT_EQ(topo->fixed[t], detail::kNoRegion) << "tet " << t;
      }
      for (uint32_t s : c.tets.tets[t]) {
        if (s == v || !topo->on_surface(s)) continue;
        EXPECT_TRUE(on_surface && topo->is_surface_edge(v, s)) << "tet " << t << " reaches surface vertex " << s;
        for (uint32_t w : c.tets.tets[t]) {
          if (w != v && !topo->on_surface(w)) {
            EXPECT_GE(w, nv) << "old interior vertex " << w << " next to " << s;
          }
        }
      }
    }
    EXPECT_GT(star, 0u);
  }
}


}  // namespace
}  // namespace volseg::ptest
