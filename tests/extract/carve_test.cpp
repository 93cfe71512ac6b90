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


// Two columns hanging from the top layer, each with a foot: two locks, whose
// sources stand for a carving's forward and reversed passes. A budget per
// pass bounds each pass but not the carving (the level-set sphere cap's
// carving made 80k + 88k tets against a budget of 88k); with the tets of
// the earlier pass counted (new_tets_before), the second pass stops as soon
// as the sum passes the budget.
TEST(ExtractTest, CarvingPassesShareOneBudget) {
  const Case c = box_case(8, 6, 6, {1, 1, 1}, {0, 0, 0}, [](const Vec3& p) {
    const int i = static_cast<int>(std::floor(p[0])), j = static_cast<int>(std::floor(p[1])),
              k = static_cast<int>(std::floor(p[2]));
    const bool columns = (i == 1 || i == 5) && j == 2 && k >= 3, feet = (i == 2 || i == 6) && j == 2 && k == 3;
    return k == 5 || columns || feet ? 1u : 0u;
  }, {0, 1});
  const Vec3 down{0, 0, -1};
  std::array<std::vector<extract::CarveSource>, 2> passes;  // the left column's locks, the right one's
  for (const extract::CarveSource& src : locking_sources(c, down)) {
    const double x = 0.25 * (src.corners[0][0] + src.corners[1][0] + src.corners[2][0] + src.corners[3][0]);
    passes[x < 4 ? 0 : 1].push_back(src);
  }
  ASSERT_GE(passes[0].size(), 2u);
  ASSERT_GE(passes[1].size(), 2u);
  Context ctx;
  extract::CarveOptions co;
  co.sin_tilt = 3e-3;
  co.snap_tolerance = 1e-9;
  // Each pass's cuts without a budget (the second on the first's mesh).
  Case open = c;
  std::array<size_t, 2> made{};
  for (int k = 0; k < 2; ++k) {
    auto r = extract::carve_under(open.tets, open.region, 0, 2, passes[k], down, co, ctx);
    ASSERT_TRUE(r.ok()) << r.error().to_string();
    EXPECT_FALSE(r->over_budget);
    made[k] = r->new_tets;
  }
  ASSERT_GT(made[0], 0u);
  ASSERT_GT(made[1], 0u);
  // The budget is the first pass's tets: a budget per pass lets both run
  // through and the carving make more than the budget.
  co.max_new_tets = std::max(made[0], made[1]);
  Case per_pass = c;
  size_t per_pass_made = 0;
  for (int k = 0; k < 2; ++k) {
    auto r = extract::carve_under(per_pass.tets, per_pass.region, 0, 2, passes[k], down, co, ctx);
    ASSERT_TRUE(r.ok()) << r.error().to_string();
    EXPECT_FALSE(r->over_budget) << "pass " << k;
    per_pass_made += r->new_tets;
  }
  EXPECT_EQ(per_pass_made, made[0] + made[1]);
  EXPECT_GT(per_pass_made, co.max_new_tets);
  // One budget for both: the second pass starts from the first's tets and
  // stops after the source that takes the sum past the budget.
  Case shared = c;
  auto first = extract::carve_under(shared.tets, shared.region, 0, 2, passes[0], down, co, ctx);
  ASSERT_TRUE(first.ok()) << first.error().to_string();
  EXPECT_FALSE(first->over_budget);
  extract::CarveOptions second_options = co;
  second_options.new_tets_before = first->new_tets;
  auto second = extract::carve_under(shared.tets, shared.region, 0, 2, passes[1], down, second_options, ctx);
  ASSERT_TRUE(second.ok()) << second.error().to_string();
  std::printf("[ carve ] budget %zu; passes alone %zu + %zu; shared: %zu + %zu, %zu of %zu sources tried\n",
              co.max_new_tets, made[0], made[1], first->new_tets, second->new_tets,
              second->sources_used + second->sources_empty + second->sources_skipped, passes[1].size());
  EXPECT_TRUE(second->over_budget);
  EXPECT_LT(second->new_tets, made[1]);
  EXPECT_LT(shared.tets.num_tets(), per_pass.tets.num_tets());
  for (uint32_t r : shared.region) EXPECT_LT(r, 2u) << "the scratch region is free again";
  TetMesh fresh = shared.tets;
  build_neighbors(fresh);
  EXPECT_EQ(fresh.neighbors, shared.tets.neighbors) << "the cuts keep the mesh conforming";
  // A pass that starts over the budget tries no source at all.
  second_options.new_tets_before = co.max_new_tets + 1;
  Case spent = c;
  auto none = extract::carve_under(spent.tets, spent.region, 0, 2, passes[1], down, second_options, ctx);
  ASSERT_TRUE(none.ok());
  EXPECT_TRUE(none->over_budget);
  EXPECT_EQ(none->new_tets, 0u);
  EXPECT_EQ(spent.tets.num_tets(), c.tets.num_tets());
}


}  // namespace
}  // namespace volseg
