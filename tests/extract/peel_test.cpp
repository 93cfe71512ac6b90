// Peeling (extract/peel.cpp).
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
#include "extract/internal.h"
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

// The regions of the hook case below, by cube centre.
uint32_t hook_rule(const Vec3& p) {
  const int i = static_cast<int>(std::floor(p[0])), j = static_cast<int>(std::floor(p[1])),
            k = static_cast<int>(std::floor(p[2]));
  if (k >= 3) return 1u;
  if (j == 2 && ((i == 3 && k >= 1) || (i == 2 && k == 1))) return 1u;  // column and foot
  return 0u;
}

// Two halves of a box, and a hook: the upper part reaches down through the
// lower one (a column) and under one of its cubes (a foot), so neither can
// leave in one piece. The hook is interior (no outer face): moving its tets
// across the interface frees the parts without a split.
TEST(ExtractTest, PeelingRemovesAnInteriorHook) {
  Case c = box_case(6, 6, 6, {1, 1, 1}, {0, 0, 0}, hook_rule, {0, 1});
  ASSERT_EQ(c.parts.parts.size(), 2u);
  for (Vec3 d : {Vec3{0, 0, 1}, Vec3{0.3, 0.2, 1}})
    EXPECT_FALSE(check_extractable(c.parts, 1, d, {0}).ok()) << "the foot is under a cube of part 0";
  EXPECT_FALSE(check_extractable(c.parts, 0, {0, 0, -1}, {1}).ok());
  ExtractionPlan plan = run(c);
  EXPECT_TRUE(plan.verified) << plan.message;
  EXPECT_TRUE(plan.splits.empty());
  EXPECT_EQ(plan.peeled_parts, 1u);
  EXPECT_GT(plan.peeled_tets, 0u);
  EXPECT_EQ(c.parts.parts.size(), 2u);
  expect_valid(c);
  expect_plan_holds(c.parts, plan, 0.25);
  // Only interior tets moved: the outer faces keep their labels (expect_valid's
  // conformance), and the volumes still add up to the box.
  EXPECT_NEAR(c.parts.parts[0].volume_mm3 + c.parts.parts[1].volume_mm3, 216, 1e-9);
  ExtractOptions no_peel;
  no_peel.peel = false;
  no_peel.max_splits = 2;
  // The trim (extract/trim.cpp), later in the chain, frees it too: the foot
  // lies beyond the hull of part 1's painting.
  no_peel.trim = true;
  Case e = box_case(6, 6, 6, {1, 1, 1}, {0, 0, 0}, hook_rule, {0, 1});
  ExtractionPlan trim_plan = run(e, no_peel);
  EXPECT_TRUE(trim_plan.verified) << trim_plan.message;
  EXPECT_TRUE(trim_plan.splits.empty());
  EXPECT_EQ(trim_plan.trimmed_parts, 1u);
  no_peel.trim = false;
  no_peel.split_retries = 0;  // the search's first retry would turn the trim on
  Case d = box_case(6, 6, 6, {1, 1, 1}, {0, 0, 0}, hook_rule, {0, 1});
  ExtractionPlan split_plan = run(d, no_peel);
  EXPECT_FALSE(split_plan.splits.empty()) << "without peeling and trimming only a split helps";
}

// Every field of two part sets, exactly.
void expect_same_parts(const PartSet& a, const PartSet& b) {
  EXPECT_EQ(a.positions, b.positions);
  ASSERT_EQ(a.parts.size(), b.parts.size());
  for (size_t i = 0; i < a.parts.size(); ++i) {
    const Part &p = a.parts[i], &q = b.parts[i];
    EXPECT_EQ(p.index, q.index);
    EXPECT_EQ(p.region, q.region);
    EXPECT_EQ(p.label, q.label);
    EXPECT_EQ(p.mesh.positions, q.mesh.positions);
    EXPECT_EQ(p.mesh.triangles, q.mesh.triangles);
    EXPECT_EQ(p.mesh.face_labels, q.mesh.face_labels);
    EXPECT_EQ(p.global_vertex, q.global_vertex);
    EXPECT_EQ(p.face_neighbor, q.face_neighbor);
    EXPECT_EQ(p.face_input, q.face_input);
    EXPECT_EQ(p.face_tet, q.face_tet);
    EXPECT_EQ(p.volume_mm3, q.volume_mm3);
    EXPECT_EQ(p.outer_area_mm2, q.outer_area_mm2);
    EXPECT_EQ(p.interface_area_mm2, q.interface_area_mm2);
  }
  ASSERT_EQ(a.interfaces.size(), b.interfaces.size());
  for (size_t i = 0; i < a.interfaces.size(); ++i) {
    EXPECT_EQ(a.interfaces[i].a, b.interfaces[i].a);
    EXPECT_EQ(a.interfaces[i].b, b.interfaces[i].b);
    EXPECT_EQ(a.interfaces[i].triangles, b.interfaces[i].triangles);
    EXPECT_EQ(a.interfaces[i].area_mm2, b.interfaces[i].area_mm2);
  }
}

// A peel that the loop does not keep is undone by putting back the region of
// every tet and the parts peel_part hands back (PeelResult::previous): those
// are the parts a rebuild of the restored partition gives, field by field
// (the loop used to rebuild them, a pass over the whole mesh).
TEST(ExtractTest, AnUndonePeelGetsBackThePartsARebuildGives) {
  Case c = box_case(6, 6, 6, {1, 1, 1}, {0, 0, 0}, hook_rule, {0, 1});
  ASSERT_EQ(c.parts.parts.size(), 2u);
  const PartSet before = c.parts;
  const std::vector<uint32_t> saved_region = c.region;
  const std::vector<char> in_r{1, 0};  // part 1 peels against part 0
  Context ctx;
  auto peeled = extract::peel_part(c.tets, c.region, c.region_label, c.parts, 1, in_r, {0, 0, 1}, {}, ctx);
  ASSERT_TRUE(peeled.ok()) << peeled.error().to_string();
  ASSERT_TRUE(peeled->rebuilt) << "the hook's tets move across the interface";
  EXPECT_GT(peeled->moved, 0u);
  EXPECT_NE(c.region, saved_region);
  expect_same_parts(peeled->previous, before);
  c.region = saved_region;
  auto rebuilt = detail::rebuild_parts(c.tets, c.region, c.region_label, ctx);
  ASSERT_TRUE(rebuilt.ok()) << rebuilt.error().to_string();
  expect_same_parts(peeled->previous, *rebuilt);
}

}  // namespace
}  // namespace volseg
