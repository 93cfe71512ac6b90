// Trimming a locked part to the hull of its painting (extract/trim.cpp,
// docs/method-extraction.md "Trimming a part to the hull of its patch"): a
// DIP switch's slider in miniature, whose region bulges under the body past
// its painted floor, is freed by the trim and by nothing else; and the
// needles its exact cuts leave on the walls it slides on are collapsed away.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "extract/internal.h"
#include "plan_check.h"
#include "stage4_cases.h"
#include "trim_cases.h"
#include "volseg/extract.h"
#include "volseg/verify.h"

namespace volseg {
namespace {

using test::Case;
using test::carved_case;
using test::expect_plan_holds;
using test::run;
using test::part_of_region;
using test::outer_surface;
using test::total_volume;

// An 8 mm cube (region 0) with a window x, y in (3, 5) open from z = 6 to the
// top. The slider (region 1) is the 2 x 2 mm column under the window from
// z = 4 to its floor at z = 6, the floor its only outer face, and a 6 x 6 mm
// slab from z = 2 to 4 under the column: the slab is the partition's bulge,
// held by the body above it.
Case slider_with_bulge() {
  return carved_case(8, 8, 8, {1, 1, 1}, {0, 0, 0}, [](const Vec3& p) {
    const bool column = p[0] > 3 && p[0] < 5 && p[1] > 3 && p[1] < 5;
    if (column && p[2] > 6) return -1;
    if (column && p[2] > 4) return 1;
    if (p[0] > 1 && p[0] < 7 && p[1] > 1 && p[1] < 7 && p[2] > 2 && p[2] < 4) return 1;
    return 0;
  }, {0, 1});
}

ExtractOptions no_splits(bool trim) {
  ExtractOptions opt;
  opt.max_splits = 0;
  opt.min_piece_thickness_mm = 0.8;  // a plate of 1.6 mm: the cut at z = 4.4 crosses the grid's tets
  opt.trim = trim;
  opt.trim_max_tets = 0.5;  // the grid is small: the bulge is a sixth of its tets
  return opt;
}

TEST(ExtractTrimTest, FlatPaintingGetsThePrismOfItsOutline) {
  Case c = slider_with_bulge();
  const Part& slider = c.parts.parts[part_of_region(c.parts, 1)];
  const extract::TrimHull hull = extract::trim_hull(slider, 1.6, 1e-7, 64);
  ASSERT_TRUE(hull.reason.empty()) << hull.reason;
  EXPECT_TRUE(hull.flat);
  ASSERT_EQ(hull.facets.size(), 6u) << "a box: the floor's square and 1.6 mm under it";
  auto inside = [&](const Vec3& x) {
    for (const extract::Plane& f : hull.facets)
      if (dot(f.normal, sub(x, f.anchor)) > 1e-9) return false;
    return true;
  };
  EXPECT_TRUE(inside({4, 4, 6}));
  EXPECT_TRUE(inside({3, 3, 4.4}));
  EXPECT_TRUE(inside({5, 5, 5}));
  EXPECT_FALSE(inside({4, 4, 4.3}));
  EXPECT_FALSE(inside({4, 4, 6.1}));
  EXPECT_FALSE(inside({5.1, 4, 5}));
}

TEST(ExtractTrimTest, SliderBulgingUnderTheBodyVerifiesOnlyWithTheTrim) {
  {
    Case c = slider_with_bulge();
    ExtractOptions greedy = no_splits(false);
    greedy.split_retries = 0;
    const ExtractionPlan plan = run(c, greedy);
    EXPECT_FALSE(plan.verified) << "without the trim nothing frees the slider: " << plan.message;
    EXPECT_EQ(plan.trims_tried, 0u);
  }
  {
    // The trim off, but the search after the failed greedy plan retries with it on.
    Case c = slider_with_bulge();
    ExtractOptions retry = no_splits(false);
    retry.retry_with_trim = true;
    const ExtractionPlan plan = run(c, retry);
    EXPECT_TRUE(plan.verified) << plan.message;
    EXPECT_TRUE(plan.retried_with_trim);
    EXPECT_EQ(plan.split_retries, 1u);
    EXPECT_EQ(plan.trimmed_parts, 1u);
  }
  Case c = slider_with_bulge();
  const auto surface_before = outer_surface(c.parts);
  const double volume_before = total_volume(c.parts);
  const ExtractionPlan plan = run(c, no_splits(true));
  ASSERT_TRUE(plan.verified) << plan.message;
  EXPECT_EQ(plan.splits.size(), 0u);
  EXPECT_EQ(plan.trimmed_parts, 1u);
  EXPECT_GT(plan.trimmed_tets, 0u);
  // The slider is the prism under its floor, straight up out of its window.
  const uint32_t slider = part_of_region(c.parts, 1);
  EXPECT_NEAR(c.parts.parts[slider].volume_mm3, 2 * 2 * 1.6, 1e-9);
  EXPECT_EQ(plan.extraction_order[0], slider);
  EXPECT_EQ(plan.parts[slider].direction, (Vec3{0, 0, 1}));
  // Volumes conserved, the outer surface unchanged label by label, every
  // part a closed manifold solid.
  test::expect_trim_kept_surface(c.parts, surface_before, volume_before);
  // No sampled sweep: the slider slides on the window's walls, which the
  // triangle-pair test counts as touching (as for the peg of sliding_test.cpp).
  expect_plan_holds(c.parts, plan, 0);
}

// The slider with its interior vertices up to 0.8 µm off the grid's planes
// x = const: the trim's walls x = 3 and x = 5 (through the floor's outer
// corners) cross the tets just beside them, and the exact cuts leave cut
// points that close to the vertices, on faces the slider slides on (d lies
// in them: clearance 0, below min_clearance, so the plan's rule refuses any
// change of them). The collapse moves such a point within its wall, which
// changes no normal there and is not asked about: the DIP switch's trims left
// 1,084 part faces below 1° and 194 part edges below 1 µm while it was.
// (Only x moves: moving y too puts the later walls' cut points within the
// cut's plane tolerance of the earlier walls, not exactly on them, and the
// slider no longer slides exactly; left, see docs/method.md.)
Case slider_off_the_grid() {
  Case c = slider_with_bulge();
  std::vector<char> outer(c.tets.positions.size(), 0);
  for (const BoundaryFace& bf : c.tets.boundary)
    for (int k = 0; k < 3; ++k) outer[c.tets.tets[bf.tet][kTetFace[bf.local][k]]] = 1;
  for (size_t v = 0; v < outer.size(); ++v)
    if (!outer[v])
      c.tets.positions[v][0] += 4e-4 * static_cast<double>(int(v * 7 % 5) - 2);
  test::finish(c);
  return c;
}

// Part edges below 1 µm and part faces with an angle below 1°, over every part.
std::pair<size_t, size_t> needles(const PartSet& set) {
  size_t short_edges = 0, small_angles = 0;
  for (const Part& p : set.parts)
    for (const auto& t : p.mesh.triangles) {
      double smallest = 180;
      for (int k = 0; k < 3; ++k) {
        const Vec3& x = p.mesh.positions[t[k]];
        const Vec3 u = sub(p.mesh.positions[t[(k + 1) % 3]], x), w = sub(p.mesh.positions[t[(k + 2) % 3]], x);
        short_edges += norm(u) < 1e-3;
        smallest = std::min(smallest, std::atan2(norm(cross(u, w)), dot(u, w)) * 180 / 3.14159265358979323846);
      }
      small_angles += smallest < 1;
    }
  return {short_edges, small_angles};
}

TEST(ExtractTrimTest, NeedlesOfTheCutsOnTheSlidingWallsAreCollapsed) {
  Case c = slider_off_the_grid();
  for (size_t t = 0; t < c.tets.num_tets(); ++t) ASSERT_GT(tet_volume(c.tets, t), 0);
  ExtractOptions trim = no_splits(true);
  trim.trim_max_tets = trim.trim_budget = 4;  // the cuts beside the vertices make many small tets
  trim.carve = trim.peel = trim.straighten = false;  // the trim alone
  ExtractOptions opt = trim;
  opt.collapse_min_edge_mm = 0;  // the trim's cuts as they are first
  opt.collapse_min_edge_rel = opt.collapse_min_angle_deg = 0;
  {
    Case cut = c;
    const ExtractionPlan plan = run(cut, opt);
    ASSERT_TRUE(plan.verified) << plan.message;
    ASSERT_EQ(plan.trimmed_parts, 1u);
    const auto [short_edges, small_angles] = needles(cut.parts);
    std::printf("[ cuts ] %zu part edges below 1 um, %zu faces below 1 deg\n", short_edges, small_angles);
    ASSERT_GT(short_edges, 0u) << "the cuts beside the vertices leave edges below 1 µm";
    ASSERT_GT(small_angles, 0u);
  }
  const ExtractionPlan plan = run(c, trim);
  ASSERT_TRUE(plan.verified) << plan.message;
  EXPECT_EQ(plan.splits.size(), 0u);
  EXPECT_EQ(plan.trimmed_parts, 1u);
  EXPECT_EQ(plan.short_edges_left, 0u);
  const auto [short_edges, small_angles] = needles(c.parts);
  std::printf("[ collapsed ] %zu part edges below 1 um, %zu faces below 1 deg\n", short_edges, small_angles);
  EXPECT_EQ(short_edges, 0u);
  EXPECT_LE(small_angles, 4u) << "(when the collapse asked the plan about them: 66, and 116 edges below 1 µm)";
  for (size_t t = 0; t < c.tets.num_tets(); ++t) ASSERT_GT(tet_volume(c.tets, t), 0) << "tet " << t;
  for (const Part& p : c.parts.parts) {
    const PartCheck pc = check_part(p);
    EXPECT_TRUE(pc.ok()) << "part " << p.index << ": " << pc.message;
  }
  test::expect_valid(c);
  expect_plan_holds(c.parts, plan, 0);
}

// The body's hull is the whole cube: trimmed to it, the body would take the
// slider's whole interior, which the trim refuses (trim_max_volume).
TEST(ExtractTrimTest, TrimThatWouldSwallowANeighbourIsRefused) {
  Case c = slider_with_bulge();
  const uint32_t body = part_of_region(c.parts, 0);
  const extract::TrimHull hull = extract::trim_hull(c.parts.parts[body], 1.6, 1e-7, 64);
  ASSERT_EQ(hull.facets.size(), 6u);
  std::vector<char> in_r(c.parts.parts.size(), 1);
  in_r[body] = 0;
  Context ctx;
  extract::CarveScratch marks;
  auto out = extract::trim_part(c.tets, c.region, c.region_label, c.parts, body, in_r, hull,
                                no_splits(true), ctx, marks);
  ASSERT_TRUE(out.ok()) << out.error().to_string();
  EXPECT_FALSE(out->rebuilt);
  EXPECT_NE(out->reason.find("would take"), std::string::npos) << out->reason;
}

// The per-trim bound counts the tets the cuts make, not the tets a trim
// relabels: a level-set interface's cut pieces make a bulge of the same
// volume hold more tets, which the DIP switch's sliders passed the bound by.
TEST(ExtractTrimTest, BoundCountsTheTetsTheCutsMakeNotTheTetsMoved) {
  auto trim_slider = [](double max_tets, size_t* mesh_tets) {
    Case c = slider_with_bulge();
    const uint32_t slider = part_of_region(c.parts, 1);
    const extract::TrimHull hull = extract::trim_hull(c.parts.parts[slider], 1.6, 1e-7, 64);
    std::vector<char> in_r(c.parts.parts.size(), 1);
    in_r[slider] = 0;
    ExtractOptions opt = no_splits(true);
    opt.trim_max_tets = max_tets;
    *mesh_tets = c.tets.tets.size();
    Context ctx;
    extract::CarveScratch marks;
    auto out = extract::trim_part(c.tets, c.region, c.region_label, c.parts, slider, in_r, hull, opt, ctx, marks);
    EXPECT_TRUE(out.ok()) << out.error().to_string();
    return out.ok() ? std::move(*out) : extract::TrimOutcome{};
  };
  size_t n = 0;
  const extract::TrimOutcome free = trim_slider(10, &n);
  ASSERT_TRUE(free.rebuilt) << free.reason;
  ASSERT_GT(free.new_tets, 0u);
  ASSERT_GT(free.moved_tets, 0u);
  // Room for the made tets and half the moved ones: kept.
  const double between = (static_cast<double>(free.new_tets) + 0.5 * static_cast<double>(free.moved_tets)) /
                         static_cast<double>(n);
  const extract::TrimOutcome kept = trim_slider(between, &n);
  EXPECT_TRUE(kept.rebuilt) << kept.reason;
  EXPECT_EQ(kept.moved_tets, free.moved_tets);
  EXPECT_EQ(kept.new_tets, free.new_tets);
  // Less room than the cuts make: refused, saying why.
  const extract::TrimOutcome refused = trim_slider(0.5 * static_cast<double>(free.new_tets) / static_cast<double>(n), &n);
  EXPECT_FALSE(refused.rebuilt);
  EXPECT_NE(refused.reason.find("its cuts would make more than"), std::string::npos) << refused.reason;
}

}  // namespace
}  // namespace volseg
