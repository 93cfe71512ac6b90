// Trimming a locked part to the hull of its painting (extract/trim.cpp,
// docs/method-extraction.md "Trimming a part to the hull of its patch"): a
// DIP switch's slider in miniature, whose region bulges under the body past
// its painted floor, is freed by the trim and by nothing else.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "extract/internal.h"
#include "plan_check.h"
#include "stage4_cases.h"
#include "volseg/extract.h"
#include "volseg/verify.h"

namespace volseg {
namespace {

using test::Case;
using test::carved_case;
using test::expect_plan_holds;
using test::run;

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

uint32_t part_of_region(const PartSet& set, uint32_t region) {
  for (const Part& p : set.parts)
    if (p.region == region) return p.index;
  ADD_FAILURE() << "no part of region " << region;
  return 0;
}

// Per label: the outer faces' count and area.
std::map<uint32_t, std::pair<size_t, double>> outer_surface(const PartSet& set) {
  std::map<uint32_t, std::pair<size_t, double>> out;
  for (const Part& p : set.parts)
    for (size_t f = 0; f < p.mesh.triangles.size(); ++f) {
      if (p.face_neighbor[f] != -1) continue;
      const auto& t = p.mesh.triangles[f];
      const Vec3& a = p.mesh.positions[t[0]];
      ++out[p.label].first;
      out[p.label].second += 0.5 * norm(cross(sub(p.mesh.positions[t[1]], a), sub(p.mesh.positions[t[2]], a)));
    }
  return out;
}

double total_volume(const PartSet& set) {
  double v = 0;
  for (const Part& p : set.parts) v += p.volume_mm3;
  return v;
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
  EXPECT_NEAR(total_volume(c.parts), volume_before, 1e-9);
  EXPECT_EQ(outer_surface(c.parts).size(), surface_before.size());
  for (const auto& [label, before] : surface_before) {
    EXPECT_EQ(outer_surface(c.parts)[label].first, before.first) << "label " << label;
    EXPECT_NEAR(outer_surface(c.parts)[label].second, before.second, 1e-9) << "label " << label;
  }
  for (const Part& p : c.parts.parts) {
    const PartCheck pc = check_part(p);
    EXPECT_TRUE(pc.ok()) << "part " << p.index << ": " << pc.message;
  }
  // No sampled sweep: the slider slides on the window's walls, which the
  // triangle-pair test counts as touching (as for the peg of sliding_test.cpp).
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

}  // namespace
}  // namespace volseg
