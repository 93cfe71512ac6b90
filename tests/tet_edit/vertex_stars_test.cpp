// Vertex stars (tet_edit/vertex_stars.h).
#include <gtest/gtest.h>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <random>
#include <set>

#include "detail/rebuild_parts.h"
#include "extract/carve_cone.h"
#include "extract/collision.h"
#include "extract/surround_graph.h"
#include "plan_check.h"
#include "stage4_cases.h"
#include "tet_edit/plane_cut.h"
#include "tet_edit/vertex_stars.h"
#include "tet_grid.h"
#include "volseg/extract.h"
#include "volseg/parts.h"
#include "volseg/verify.h"

namespace volseg {
namespace {

using namespace test;  // NOLINT: the shared cases
using test::TetGrid;
using test::expect_plan_holds;
using test::sampled_sweep_collision;

// ---------------------------------------------------------------- collision faces

// Straightening's vertex stars, found by walking from one tet, are every
// tet that has the vertex, in index order, on a grid after two plane cuts
// (which bisect tets into irregular stars); the outer flags are the
// vertices of the boundary faces.
TEST(ExtractTest, VertexStarsAreEveryTetAtTheVertex) {
  Case c = column_with_foot({2, 3, 3});
  Context ctx;
  ASSERT_TRUE(tet_edit::cut_region(c.tets, c.region, 1, {{2.5, 2.5, 4.4}, unit({0.3, 0.2, 1})}, 1e-12, ctx).ok());
  ASSERT_TRUE(tet_edit::cut_region(c.tets, c.region, 0, {{1.7, 3.1, 2.2}, unit({1, -0.4, 0.3})}, 1e-12, ctx).ok());
  const size_t nv = c.tets.positions.size();
  std::vector<std::vector<uint32_t>> full(nv);
  for (uint32_t t = 0; t < c.tets.num_tets(); ++t)
    for (uint32_t v : c.tets.tets[t]) full[v].push_back(t);
  std::vector<char> outer(nv, 0);
  for (const BoundaryFace& bf : c.tets.boundary)
    for (int k = 0; k < 3; ++k) outer[c.tets.tets[bf.tet][kTetFace[bf.local][k]]] = 1;
  tet_edit::VertexStars stars;
  stars.reset(c.tets);
  size_t checked = 0, outer_count = 0;
  for (uint32_t v = 0; v < nv; ++v) {
    if (full[v].empty()) continue;
    // Seeded from the last tet at v, then asked again without a useful seed.
    EXPECT_EQ(stars.at(c.tets, v, full[v].back()), full[v]) << "vertex " << v;
    EXPECT_EQ(stars.at(c.tets, v, 0), full[v]) << "vertex " << v << ", kept";
    EXPECT_EQ(stars.outer(v), outer[v] != 0) << "vertex " << v;
    ++checked;
    outer_count += outer[v] ? 1 : 0;
  }
  EXPECT_GT(checked, 300u);
  EXPECT_GT(outer_count, 100u);
  EXPECT_LT(outer_count, checked);
}


}  // namespace
}  // namespace volseg
