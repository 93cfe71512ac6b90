// The collapse step's end (tet_edit/collapse_finish.cpp): the neighbours it
// updates at the changed tets only are those a full build_neighbors gives on
// the collapsed mesh, and each outer face's record names the one tet face
// without a neighbour that has its corners; a mesh that came without
// neighbours gets the same tets, neighbours and records.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <map>

#include "stage4_cases.h"
#include "tet_edit/collapse.h"
#include "tet_edit/slanted_cuts.h"

namespace volseg {
namespace {

using namespace test;  // NOLINT: the shared cases

using Face = std::array<uint32_t, 3>;

Face sorted_face(const TetMesh& m, uint32_t t, int f) {
  Face k{m.tets[t][kTetFace[f][0]], m.tets[t][kTetFace[f][1]], m.tets[t][kTetFace[f][2]]};
  std::sort(k.begin(), k.end());
  return k;
}

// Every open tet face (no neighbour) by its corners, with how many tets have it open.
std::map<Face, int> open_faces(const TetMesh& m) {
  std::map<Face, int> out;
  for (uint32_t t = 0; t < m.tets.size(); ++t)
    for (int f = 0; f < 4; ++f)
      if (m.neighbors[t][f] < 0) ++out[sorted_face(m, t, f)];
  return out;
}

// The collapse with every pass on (relative threshold, small angles, flips,
// ends elsewhere): collapses, splits, flips and undone edits all change tets.
tet_edit::CollapseResult collapse(Case& c) {
  tet_edit::CollapseOptions co;
  co.min_edge_rel = 0.025;
  Context ctx;
  auto r = tet_edit::collapse_short_edges(c.tets, c.region, co, ctx);
  EXPECT_TRUE(r.ok()) << r.error().to_string();
  return r.ok() ? *r : tet_edit::CollapseResult{};
}

TEST(TetEditCollapseFinish, UpdatedNeighboursAreThoseOfAFullBuild) {
  size_t collapsed = 0, angle_edits = 0, flips = 0;
  for (double offset : {1e-3, 3e-4, 1e-4, 1e-5}) {
    Case c = box_with_slanted_cuts(offset);
    ASSERT_EQ(c.tets.neighbors.size(), c.tets.tets.size());
    const tet_edit::CollapseResult r = collapse(c);
    collapsed += r.collapsed, angle_edits += r.angle_edits, flips += r.flips;
    TetMesh fresh = c.tets;
    build_neighbors(fresh);
    ASSERT_EQ(fresh.neighbors.size(), c.tets.tets.size());
    for (size_t t = 0; t < c.tets.tets.size(); ++t)
      ASSERT_EQ(c.tets.neighbors[t], fresh.neighbors[t]) << "offset " << offset << ", tet " << t;
    // Each record on an open face of its corners, the only tet face so.
    const std::map<Face, int> open = open_faces(fresh);
    ASSERT_EQ(c.tets.boundary.size(), open.size());
    for (const BoundaryFace& bf : c.tets.boundary) {
      ASSERT_LT(bf.tet, c.tets.tets.size());
      EXPECT_LT(c.tets.neighbors[bf.tet][bf.local], 0);
      const auto it = open.find(sorted_face(c.tets, bf.tet, bf.local));
      ASSERT_NE(it, open.end());
      EXPECT_EQ(it->second, 1);
    }
  }
  // The cases exercise what changes tets: collapses, the small-angle edits, flips.
  EXPECT_GT(collapsed, 50u);
  EXPECT_GT(angle_edits, 0u);
  EXPECT_GT(flips, 0u);
}

TEST(TetEditCollapseFinish, AMeshWithoutNeighboursEndsTheSame) {
  for (double offset : {3e-4, 1e-5}) {
    Case with = box_with_slanted_cuts(offset), without = with;
    without.tets.neighbors.clear();
    const tet_edit::CollapseResult a = collapse(with), b = collapse(without);
    EXPECT_GT(a.collapsed, 0u);
    EXPECT_EQ(a.collapsed, b.collapsed);
    EXPECT_EQ(with.tets.tets, without.tets.tets);
    EXPECT_EQ(with.tets.neighbors, without.tets.neighbors);
    EXPECT_EQ(with.region, without.region);
    ASSERT_EQ(with.tets.boundary.size(), without.tets.boundary.size());
    for (size_t i = 0; i < with.tets.boundary.size(); ++i) {
      EXPECT_EQ(with.tets.boundary[i].tet, without.tets.boundary[i].tet);
      EXPECT_EQ(with.tets.boundary[i].local, without.tets.boundary[i].local);
      EXPECT_EQ(with.tets.boundary[i].input_face, without.tets.boundary[i].input_face);
    }
  }
}

}  // namespace
}  // namespace volseg
