// Carving (extract/carve.cpp, carve_cone.cpp).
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

TEST(ExtractTest, CarvingFreesAPartLockedByAFoot) {
  Case c = column_with_foot({3, 2, 3});
  const Vec3 down{0, 0, -1};
  ASSERT_EQ(c.parts.parts.size(), 2u);
  ASSERT_EQ(c.parts.parts[0].region, 0u);
  EXPECT_FALSE(check_extractable(c.parts, 0, down, {1}).ok()) << "the cube above the foot is caught";
  const double v0 = c.parts.parts[0].volume_mm3, v1 = c.parts.parts[1].volume_mm3;
  const std::vector<extract::CarveSource> sources = locking_sources(c, down);
  ASSERT_FALSE(sources.empty());
  Context ctx;
  extract::CarveOptions co;
  co.sin_tilt = 3e-3;
  co.snap_tolerance = 1e-9;
  // The floods without cuts (what ranks a carving's directions): each
  // source's reaches into the locked cube and the tets around it that the
  // cone's tilt grazes, never far into the part (1,060 tets); the sources
  // are flooded independently (one set of marks serves them all); no
  // source, no reach.
  const size_t reach = extract::carve_reach(c.tets, c.region, 0, sources, down, co);
  size_t sum = 0;
  for (const extract::CarveSource& src : sources) {
    const size_t one = extract::carve_reach(c.tets, c.region, 0, {src}, down, co);
    EXPECT_GT(one, 0u);
    EXPECT_LE(one, 60u) << "a flood ran beyond the cube above the foot";
    sum += one;
  }
  EXPECT_EQ(reach, sum);
  EXPECT_GE(reach, 6u);
  EXPECT_EQ(extract::carve_reach(c.tets, c.region, 0, {}, down, co), 0u);
  auto carved = extract::carve_under(c.tets, c.region, 0, 2, sources, down, co, ctx);
  ASSERT_TRUE(carved.ok()) << carved.error().to_string();
  EXPECT_GE(carved->moved_tets, 6u);
  std::printf("[ carve ] reach %zu; %zu sources used, %zu empty, %zu skipped; %zu tets, %.4f mm3 moved; %zu cuts, %zu new tets\n",
              reach, carved->sources_used, carved->sources_empty, carved->sources_skipped,
              carved->moved_tets, carved->moved_volume_mm3, carved->cuts, carved->new_tets);
  EXPECT_EQ(carved->sources_skipped, 0u) << carved->last_skip;
  // The cube above the foot, and slivers of the walls' tilt.
  EXPECT_GT(carved->moved_volume_mm3, 1.0 - 1e-9);
  EXPECT_LT(carved->moved_volume_mm3, 1.1);
  for (uint32_t r : c.region) EXPECT_LT(r, 2u) << "the scratch region is free again";
  TetMesh fresh = c.tets;
  build_neighbors(fresh);
  EXPECT_EQ(fresh.neighbors, c.tets.neighbors) << "the cuts keep the mesh conforming";
  finish(c);
  ASSERT_EQ(c.parts.parts.size(), 2u);
  expect_valid(c);  // outer faces kept their labels, volumes add up, no tet flat
  EXPECT_NEAR(c.parts.parts[0].volume_mm3, v0 - carved->moved_volume_mm3, 1e-9 * v0);
  EXPECT_NEAR(c.parts.parts[0].volume_mm3 + c.parts.parts[1].volume_mm3, v0 + v1, 1e-9 * v0);
  const ExtractabilityCheck after = check_extractable(c.parts, 0, down, {1});
  EXPECT_TRUE(after.ok()) << after.message;
  EXPECT_GT(after.min_clearance, 2e-3) << "the new faces lean away from d";
  EXPECT_EQ(sampled_sweep_collision(c.parts, 0, down, {1}, 0.2, 12), 0.0) << "an independent sweep agrees";
}

TEST(ExtractTest, CarvingNeverTakesAnOuterFace) {
  Case edge = box_case(6, 6, 6, {1, 1, 1}, {0, 0, 0}, [](const Vec3& p) {
    const int i = static_cast<int>(std::floor(p[0])), j = static_cast<int>(std::floor(p[1])),
              k = static_cast<int>(std::floor(p[2]));
    // A column at the box's side (j = 0) with a foot along it: the cube above
    // the foot has an outer face (y = 0) of label 0.
    if (k == 5 || (i == 2 && j == 0 && k >= 3) || (i == 3 && j == 0 && k == 3)) return 1u;
    return 0u;
  }, {0, 1});
  const Vec3 down{0, 0, -1};
  expect_valid(edge);
  const double v0 = edge.parts.parts[0].volume_mm3, v1 = edge.parts.parts[1].volume_mm3;
  ASSERT_FALSE(check_extractable(edge.parts, 0, down, {1}).ok());
  Context ctx;
  extract::CarveOptions co;
  auto carved = extract::carve_under(edge.tets, edge.region, 0, 2, locking_sources(edge, down), down, co, ctx);
  ASSERT_TRUE(carved.ok()) << carved.error().to_string();
  EXPECT_GE(carved->sources_skipped, 1u);
  EXPECT_NE(carved->last_skip.find("outer surface"), std::string::npos) << carved->last_skip;
  // Every outer face is still in the region of its label, and the volumes add up.
  for (const BoundaryFace& bf : edge.tets.boundary)
    ASSERT_EQ(edge.region[bf.tet], bf.label) << "outer face of input face " << bf.input_face;
  double r0 = 0, r1 = 0;
  for (size_t t = 0; t < edge.tets.num_tets(); ++t) {
    ASSERT_GT(tet_volume(edge.tets, t), 0);
    ASSERT_LT(edge.region[t], 2u);
    (edge.region[t] == 0 ? r0 : r1) += tet_volume(edge.tets, t);
  }
  EXPECT_NEAR(r0, v0 - carved->moved_volume_mm3, 1e-9 * v0);
  EXPECT_NEAR(r0 + r1, v0 + v1, 1e-9 * v0);
  // Its tets with the outer face stay (asserted above), so region 0 still
  // cannot leave: the carving does not claim what it could not do.
  finish(edge);
  EXPECT_FALSE(check_extractable(edge.parts, 0, down, {1}).ok());
}


}  // namespace
}  // namespace volseg
