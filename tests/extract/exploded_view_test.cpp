// The exploded view (extract/exploded_view.cpp).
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

TEST(ExtractTest, ExplodedViewMovesEachPartAlongItsDirection) {
  Case c = box_case(5, 6, 9, {1, 1, 1}, {0, 0, 0},
                    [](const Vec3& p) { return p[2] < 3 ? 0u : (p[2] < 6 ? 1u : 2u); }, {0, 1, 0});
  ExtractionPlan plan = run(c);
  ASSERT_TRUE(plan.verified);
  std::vector<TriMesh> ex = exploded_view(c.parts, plan, 0.5);
  ASSERT_EQ(ex.size(), 3u);
  const double diag = bounding_box(c.parts.positions).diagonal();
  for (const Part& p : c.parts.parts) {
    const PartExtraction& pe = plan.parts[p.index];
    const double dist = 0.5 * diag * (1 - pe.order / 3.0);
    ASSERT_EQ(ex[p.index].positions.size(), p.mesh.positions.size());
    EXPECT_EQ(ex[p.index].triangles, p.mesh.triangles);
    for (size_t v = 0; v < p.mesh.positions.size(); ++v)
      for (int k = 0; k < 3; ++k)
        EXPECT_NEAR(ex[p.index].positions[v][k], p.mesh.positions[v][k] + dist * pe.direction[k], 1e-9);
  }
}


}  // namespace
}  // namespace volseg
