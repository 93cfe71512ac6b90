#include "partition/partition_support.h"

namespace volseg::ptest {
namespace {

TEST(PartitionRefine, CentroidSplitKeepsTheMeshConsistent) {
  Case c = box_case(fixtures::cube_six_colors(20, 4), 20, 4);
  const double volume = total_volume(c.tets);
  const size_t nt = c.tets.num_tets(), nb = c.tets.boundary.size();
  std::vector<uint32_t> reg(nt);
  for (size_t i = 0; i < nt; ++i) reg[i] = static_cast<uint32_t>(i % 3);
  std::vector<uint32_t> list;
  for (const BoundaryFace& b : c.tets.boundary) list.push_back(b.tet);
  list.push_back(0);  // duplicates are ignored
  const size_t split = tet_edit::split_at_centroids(c.tets, list, reg);
  EXPECT_LE(split, list.size());
  EXPECT_EQ(c.tets.num_tets(), nt + 3 * split);
  EXPECT_EQ(reg.size(), c.tets.num_tets());
  EXPECT_EQ(c.tets.boundary.size(), nb);
  EXPECT_NEAR(total_volume(c.tets), volume, 1e-9 * volume);
  expect_consistent_mesh(c.tets, c.surface.mesh);
  // Children inherit their parent's region; each boundary face is in exactly
  // one sub-tet, which holds no other.
  for (size_t i = nt; i < c.tets.num_tets(); ++i) EXPECT_LT(reg[i], 3u);
  std::map<uint32_t, int> faces_per_tet;
  for (const BoundaryFace& b : c.tets.boundary) ++faces_per_tet[b.tet];
  for (auto [t, n] : faces_per_tet) EXPECT_TRUE(t < nt || n == 1) << "tet " << t;
}


}  // namespace
}  // namespace volseg::ptest
