// partition/topology.h: the vertex stars built block by block are the serial
// CSR, and the rebuild's lighter adjacency check gives the same topology.
#include "partition/partition_support.h"

namespace volseg::ptest {
namespace {

TEST(PartitionTopology, StarsListEveryTetAroundEachVertexAscending) {
  Case c = box_case(box_with_top(20, 6, 0.1), 20, 6);
  auto topo = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
  ASSERT_TRUE(topo.ok()) << topo.error().message;
  const size_t nv = c.tets.positions.size();
  ASSERT_GT(c.tets.num_tets(), 64u);  // more tets than blocks: every block holds some
  std::vector<std::vector<uint32_t>> serial(nv);
  for (uint32_t t = 0; t < c.tets.num_tets(); ++t)
    for (uint32_t v : c.tets.tets[t]) serial[v].push_back(t);
  ASSERT_EQ(topo->star_start.size(), nv + 1);
  for (uint32_t v = 0; v < nv; ++v) {
    const std::vector<uint32_t> star(topo->star_tets.begin() + topo->star_start[v],
                                     topo->star_tets.begin() + topo->star_start[v + 1]);
    EXPECT_EQ(star, serial[v]) << "vertex " << v;
  }
}

TEST(PartitionTopology, RebuildAfterOwnEditsGivesTheFullBuildsTopology) {
  Case c = box_case(box_with_top(20, 6, 0.1), 20, 6);
  auto full = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions);
  auto light = detail::build_tet_topology(c.tets, c.surface.mesh.num_faces(), c.regions,
                                          detail::AdjacencyCheck::kIndices);
  ASSERT_TRUE(full.ok());
  ASSERT_TRUE(light.ok());
  EXPECT_EQ(light->star_start, full->star_start);
  EXPECT_EQ(light->star_tets, full->star_tets);
  EXPECT_EQ(light->fixed, full->fixed);
  EXPECT_EQ(light->boundary_region, full->boundary_region);
  EXPECT_EQ(light->vertex_region, full->vertex_region);
  EXPECT_EQ(light->surface_edges, full->surface_edges);
  EXPECT_EQ(light->conflicts.size(), full->conflicts.size());
}

TEST(PartitionTopology, BrokenNeighboursAreInternalErrors) {
  Case c = box_case(box_with_top(20, 6, 0.1), 20, 6);
  // Tet 0 names as a neighbour a tet that does not name it back: only the
  // full check reads the other side.
  TetMesh one_sided = c.tets;
  int k = 0;
  while (one_sided.neighbors[0][k] < 0) ++k;
  const int32_t other = one_sided.neighbors[0][k];
  int32_t stranger = 1;
  while (stranger == other || std::find(one_sided.neighbors[stranger].begin(), one_sided.neighbors[stranger].end(),
                                        0) != one_sided.neighbors[stranger].end())
    ++stranger;
  one_sided.neighbors[0][k] = stranger;
  auto r = detail::build_tet_topology(one_sided, c.surface.mesh.num_faces(), c.regions);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kInternal);
  EXPECT_NE(r.error().message.find("disagree on adjacency"), std::string::npos) << r.error().message;

  // An index out of range is caught by both.
  TetMesh out_of_range = c.tets;
  out_of_range.neighbors[0][k] = static_cast<int32_t>(out_of_range.num_tets());
  for (auto check : {detail::AdjacencyCheck::kMutual, detail::AdjacencyCheck::kIndices}) {
    auto e = detail::build_tet_topology(out_of_range, c.surface.mesh.num_faces(), c.regions, check);
    ASSERT_FALSE(e.ok());
    EXPECT_NE(e.error().message.find("has neighbour"), std::string::npos) << e.error().message;
  }
}

TEST(PartitionTopology, MutualNeighboursOptionSkipsOnlyTheBackCheck) {
  // PartitionOptions::neighbors_mutual (segment() sets it after discretize's
  // check): the same partition on a sound mesh; on a one-sided table only
  // the default, full check fails.
  Case sound = box_case(box_with_top(20, 6, 4.0), 20, 6);
  Case trusted = sound;
  PartitionOptions o;
  Context ctx;
  auto full = partition(sound.tets, sound.surface, sound.regions, o, ctx);
  o.neighbors_mutual = true;
  auto light = partition(trusted.tets, trusted.surface, trusted.regions, o, ctx);
  ASSERT_TRUE(full.ok()) << full.error().to_string();
  ASSERT_TRUE(light.ok()) << light.error().to_string();
  EXPECT_EQ(light->tet_region, full->tet_region);
  EXPECT_EQ(trusted.tets.tets, sound.tets.tets);

  Case broken = box_case(box_with_top(20, 6, 4.0), 20, 6);
  int k = 0;
  while (broken.tets.neighbors[0][k] < 0) ++k;
  const int32_t other = broken.tets.neighbors[0][k];
  int32_t stranger = 1;
  while (stranger == other || std::find(broken.tets.neighbors[stranger].begin(), broken.tets.neighbors[stranger].end(),
                                        0) != broken.tets.neighbors[stranger].end())
    ++stranger;
  broken.tets.neighbors[0][k] = stranger;
  PartitionOptions checked;
  auto e = partition(broken.tets, broken.surface, broken.regions, checked, ctx);
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.error().message.find("disagree on adjacency"), std::string::npos) << e.error().message;
}

}  // namespace
}  // namespace volseg::ptest
