// tet_mesh.cpp: build_neighbors against a pass that pairs open faces in
// (tet, local face) order, on valid grids, shuffled tets, and meshes where a
// face has three tets or a tet repeats a corner.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <random>

#include "tet_grid.h"
#include "volseg/tet_mesh.h"

namespace volseg {
namespace {

// The oracle: the first open face with a key pairs with the next one.
std::vector<std::array<int32_t, 4>> paired_in_order(const TetMesh& m) {
  std::vector<std::array<int32_t, 4>> nb(m.tets.size(), {-1, -1, -1, -1});
  std::map<std::array<uint32_t, 3>, std::pair<uint32_t, int>> open;
  for (uint32_t t = 0; t < m.tets.size(); ++t)
    for (int f = 0; f < 4; ++f) {
      std::array<uint32_t, 3> k{m.tets[t][kTetFace[f][0]], m.tets[t][kTetFace[f][1]], m.tets[t][kTetFace[f][2]]};
      std::sort(k.begin(), k.end());
      auto it = open.find(k);
      if (it == open.end()) {
        open.emplace(k, std::make_pair(t, f));
      } else {
        nb[t][f] = static_cast<int32_t>(it->second.first);
        nb[it->second.first][it->second.second] = static_cast<int32_t>(t);
        open.erase(it);
      }
    }
  return nb;
}

TEST(BuildNeighbors, GridFacesPairAcrossCubes) {
  TetMesh m = test::make_tet_grid(7, 5, 4).tets;
  build_neighbors(m);
  EXPECT_EQ(m.neighbors, paired_in_order(m));
  size_t open = 0;
  for (const auto& n : m.neighbors) open += std::count(n.begin(), n.end(), -1);
  EXPECT_EQ(open, m.boundary.size());  // exactly the box's faces have no neighbour
}

TEST(BuildNeighbors, ShuffledTetsAndCornersGiveTheSamePairs) {
  TetMesh m = test::make_tet_grid(6, 6, 6).tets;
  std::mt19937 rng(7);
  std::shuffle(m.tets.begin(), m.tets.end(), rng);
  for (auto& t : m.tets) std::rotate(t.begin(), t.begin() + rng() % 4, t.end());
  build_neighbors(m);
  EXPECT_EQ(m.neighbors, paired_in_order(m));
  for (uint32_t t = 0; t < m.tets.size(); ++t)  // symmetric
    for (int f = 0; f < 4; ++f)
      if (int32_t u = m.neighbors[t][f]; u >= 0)
        EXPECT_EQ(std::count(m.neighbors[u].begin(), m.neighbors[u].end(), static_cast<int32_t>(t)), 1);
}

TEST(BuildNeighbors, AFaceOfThreeTetsPairsTheFirstTwo) {
  TetMesh m;
  m.positions.assign(6, Vec3{0, 0, 0});
  m.tets = {{0, 1, 2, 3}, {0, 2, 1, 4}, {0, 1, 2, 5}};  // face (0, 1, 2) three times
  build_neighbors(m);
  EXPECT_EQ(m.neighbors, paired_in_order(m));
  EXPECT_EQ(m.neighbors[0][3], 1);
  EXPECT_EQ(m.neighbors[1][3], 0);
  EXPECT_EQ(m.neighbors[2][3], -1);
}

TEST(BuildNeighbors, RepeatedCornersAndEmptyMeshes) {
  TetMesh m;
  m.positions.assign(5, Vec3{0, 0, 0});
  m.tets = {{0, 0, 1, 2}, {0, 1, 2, 3}, {4, 4, 4, 4}, {0, 2, 1, 3}};
  build_neighbors(m);
  EXPECT_EQ(m.neighbors, paired_in_order(m));
  TetMesh empty;
  build_neighbors(empty);
  EXPECT_TRUE(empty.neighbors.empty());
}

}  // namespace
}  // namespace volseg
