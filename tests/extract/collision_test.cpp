// The collision test (extract/collision.cpp): vertex rays, edge sweep, the faces cache.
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
#include "extract/exact_tests.h"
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

// ---------------------------------------------------------------- collision test

// A part of `set` from faces over its global vertices (counter-clockwise
// from outside), appended with the next index.
void add_part(PartSet& set, const std::vector<Tri>& global) {
  Part p;
  p.index = p.region = p.label = static_cast<uint32_t>(set.parts.size());
  std::map<uint32_t, uint32_t> local;
  for (const Tri& f : global) {
    Tri t;
    for (int k = 0; k < 3; ++k) {
      auto [it, fresh] = local.emplace(f[k], static_cast<uint32_t>(local.size()));
      if (fresh) {
        p.global_vertex.push_back(f[k]);
        p.mesh.positions.push_back(set.positions[f[k]]);
      }
      t[k] = it->second;
    }
    p.mesh.triangles.push_back(t);
  }
  const size_t nf = p.mesh.triangles.size();
  p.mesh.face_labels.assign(nf, p.label);
  p.face_neighbor.assign(nf, -1);
  p.face_input.assign(nf, kNoInputFace);
  p.face_tet.assign(nf, 0);
  p.volume_mm3 = signed_volume(p.mesh);
  set.parts.push_back(std::move(p));
}

// Two boxes of 8 corners each (corner k at bit 0: x, bit 1: y, bit 2: z of
// an axis box, moved by any rotation) as parts 0 and 1.
using Corners = std::array<Vec3, 8>;
PartSet two_boxes(const Corners& first, const Corners& second) {
  PartSet set;
  for (const Corners& corners : {first, second}) {
    const auto base = static_cast<uint32_t>(set.positions.size());
    set.positions.insert(set.positions.end(), corners.begin(), corners.end());
    std::vector<Tri> faces;
    const uint32_t quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
    for (const auto& q : quads) {
      faces.push_back({base + q[0], base + q[1], base + q[2]});
      faces.push_back({base + q[0], base + q[2], base + q[3]});
    }
    add_part(set, faces);
  }
  return set;
}

// The corners of the axis box [lo, hi], rotated by `rot` (rows) about `centre`.
Corners box_corners(Vec3 lo, Vec3 hi, const std::array<Vec3, 3>& rot = {Vec3{1, 0, 0}, Vec3{0, 1, 0}, Vec3{0, 0, 1}},
                    Vec3 centre = {0, 0, 0}) {
  Corners c;
  for (int k = 0; k < 8; ++k) {
    const Vec3 x{((k & 1) ? hi[0] : lo[0]) - centre[0], ((k & 2) ? hi[1] : lo[1]) - centre[1],
                 ((k & 4) ? hi[2] : lo[2]) - centre[2]};
    c[k] = {dot(rot[0], x) + centre[0], dot(rot[1], x) + centre[1], dot(rot[2], x) + centre[2]};
  }
  return c;
}

// Two boxes as parts: P along x, R along y above it. Moving P up, their
// edges cross while every vertex stays outside the other's sweep.
PartSet crossed_bars() { return two_boxes(box_corners({0, 4, 0}, {10, 5, 1}), box_corners({4, 0, 3}, {5, 10, 4})); }

TEST(ExtractTest, CollisionTestCatchesEdgeAgainstEdge) {
  PartSet set = crossed_bars();
  ASSERT_GT(set.parts[0].volume_mm3, 0);
  ExtractabilityCheck up = check_extractable(set, 0, {0, 0, 1}, {1});
  EXPECT_FALSE(up.ok());
  EXPECT_EQ(up.forward_hits, 0u) << "no vertex of P passes under R";
  EXPECT_EQ(up.backward_hits, 0u) << "no vertex of R passes over P";
  EXPECT_GT(up.edge_hits, 0u);
  EXPECT_FALSE(up.message.empty());
  // The other way round, and a tilt that still crosses.
  EXPECT_FALSE(check_extractable(set, 1, {0, 0, -1}, {0}).ok());
  EXPECT_FALSE(check_extractable(set, 0, {0.1, 0.1, 1}, {1}).ok());
  // Away from each other, or sideways past each other, they do not meet.
  for (Vec3 d : {Vec3{0, 0, -1}, Vec3{1, 0, 0}, Vec3{0, 1, 0}, Vec3{1, 1, 0.2}}) {
    ExtractabilityCheck c = check_extractable(set, 0, d, {1});
    EXPECT_TRUE(c.ok()) << c.message;
  }
  // Bad arguments are reported, not crashed on.
  EXPECT_FALSE(check_extractable(set, 7, {0, 0, 1}, {1}).ok());
  EXPECT_FALSE(check_extractable(set, 0, {0, 0, 0}, {1}).ok());
  EXPECT_FALSE(check_extractable(set, 0, {0, 0, 1}, {0}).ok());
  EXPECT_FALSE(check_extractable(set, 0, {0, 0, 1}, {5}).ok());
  EXPECT_TRUE(check_extractable(set, 0, {0, 0, 1}, {}).ok()) << "nothing left to hit";
}

// A block P = [0, 1]³ moving up past a block R above it beside its right
// face (R on x ≥ 1, from z = 2): P's right face and R's left face lie in one
// plane, so the rays along it from each side's corners meet the other's
// bottom or top on its border only, at a corner (R as deep as P) or inside an
// edge (R narrower). That is sliding contact: the plane keeps them apart.
TEST(ExtractContactTest, BlockSlidingPastAnEdgeOnlyTouchesIt) {
  for (const auto& [y0, y1] : {std::pair{0.0, 1.0}, std::pair{0.25, 0.75}}) {
    SCOPED_TRACE(y0 == 0 ? "meeting at corners" : "meeting inside edges");
    const PartSet set = two_boxes(box_corners({0, 0, 0}, {1, 1, 1}), box_corners({1, y0, 2}, {2, y1, 3}));
    ExtractabilityCheck up = check_extractable(set, 0, {0, 0, 1}, {1});
    EXPECT_TRUE(up.ok()) << up.message;
    EXPECT_GT(up.contact_rays, 0u);
    EXPECT_EQ(up.forward_hits + up.backward_hits + up.edge_hits, 0u);
    const ExtractabilityCheck down = check_extractable(set, 1, {0, 0, -1}, {0});
    EXPECT_TRUE(down.ok()) << "R leaves down the same way: " << down.message;
    // Towards R by a little, it is a collision; away from it, none.
    EXPECT_FALSE(check_extractable(set, 0, {0.01, 0, 1}, {1}).ok());
    EXPECT_TRUE(check_extractable(set, 0, {-0.01, 0, 1}, {1}).ok());
    // Independent of the test: R moved off by 1 µm, P meets nothing; moved
    // in by 1 µm, P hits it, and so does the test.
    for (double shift : {1e-3, -1e-3}) {
      const PartSet moved =
          two_boxes(box_corners({0, 0, 0}, {1, 1, 1}), box_corners({1 + shift, y0, 2}, {2 + shift, y1, 3}));
      const bool sampled = sampled_sweep_collision(moved, 0, {0, 0, 1}, {1}, 0.1, 4) > 0;
      EXPECT_EQ(sampled, shift < 0);
      EXPECT_EQ(check_extractable(moved, 0, {0, 0, 1}, {1}).ok(), shift > 0);
    }
  }
}

// A block R whose lower right corner edge enters P = [0, 1]³ at its upper
// left edge, moving along (1, 0, -1) relative to P: every ray that meets
// the other side meets it on a face's border (R's corner rays at P's edge),
// and no edge pair crosses except end to end. The ray runs into P's wedge
// there: a hit, which the contact test must not take for sliding.
TEST(ExtractContactTest, CornerEnteringAtAnEdgeIsAHit) {
  for (const auto& [y0, y1] : {std::pair{0.0, 1.0}, std::pair{0.25, 0.75}}) {
    SCOPED_TRACE(y0 == 0 ? "meeting at corners" : "meeting inside edges");
    const PartSet set = two_boxes(box_corners({0, 0, 0}, {1, 1, 1}), box_corners({-2, y0, 2}, {-1, y1, 3}));
    const Vec3 d{-1, 0, 1};
    ExtractabilityCheck c = check_extractable(set, 0, d, {1});
    EXPECT_FALSE(c.ok());
    EXPECT_GT(c.forward_hits + c.backward_hits, 0u) << c.message;
    EXPECT_GT(sampled_sweep_collision(set, 0, d, {1}, 0.05, 6), 0.0) << "an independent sweep agrees";
    EXPECT_FALSE(check_extractable(set, 1, {1, 0, -1}, {0}).ok());
  }
}

// The contact test on hand-made cones: a slider's corner (the octant x, y ≥
// 0 below its top at z = -1) moving up the corner line of its window, whose
// rim corner at the origin is reflex (the body is z ≤ 0 but for the
// window's quadrant). No plane of the body's faces separates the two, the
// slider's two walls do: contact. A body face reaching into the quadrant
// makes it a hit.
TEST(ExtractContactTest, SliderCornerPassesTheReflexRimCorner) {
  auto out = [](Vec3 a, Vec3 b, Vec3 c, Vec3 n) {  // counter-clockwise seen from n
    const Vec3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const Vec3 w{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    return dot(w, n) > 0 ? extract::Corners{a, b, c} : extract::Corners{a, c, b};
  };
  auto add = [](Vec3 a, Vec3 b) { return Vec3{a[0] + b[0], a[1] + b[1], a[2] + b[2]}; };
  const Vec3 q{0, 0, 0}, ex{1, 0, 0}, ey{0, 1, 0}, mx{-1, 0, 0}, my{0, -1, 0}, down{0, 0, -1};
  extract::Cone body{out(q, ey, mx, {0, 0, 1}), out(q, mx, my, {0, 0, 1}), out(q, my, ex, {0, 0, 1}),
                     out(q, ey, down, {1, 0, 0}), out(q, ex, down, {0, 1, 0})};
  const Vec3 s{0, 0, -1};
  const extract::Cone slider{out(s, add(s, ex), add(s, ey), {0, 0, 1}),
                             out(s, add(s, ey), add(s, down), {-1, 0, 0}),
                             out(s, add(s, ex), add(s, down), {0, -1, 0})};
  const Vec3 far{0, 0, 5};
  EXPECT_TRUE(extract::touches_only(s, far, {body}, {q}, {slider}));
  // Tilted off the walls' planes, the ray crosses the rim's wedge.
  EXPECT_FALSE(extract::touches_only(s, {0.01, 0.01, 5}, {body}, {q}, {slider}));
  // A sliver of the body's top over the window's quadrant is in the way.
  extract::Cone lipped = body;
  lipped.push_back(out(q, ex, {1, 0.1, 0}, {0, 0, 1}));
  EXPECT_FALSE(extract::touches_only(s, far, {lipped}, {q}, {slider}));
  // The body cut in two by a slanted plane through the corner (as a split
  // leaves it): each piece keeps out of the slider's prism, so still contact.
  const Vec3 cut{-1, 1, -1};
  extract::Cone left{out(q, ey, mx, {0, 0, 1}), out(q, ey, down, {1, 0, 0}), out(q, cut, ey, {1, 1, 0})},
      right{out(q, mx, my, {0, 0, 1}), out(q, my, ex, {0, 0, 1}), out(q, ex, down, {0, 1, 0})};
  EXPECT_TRUE(extract::touches_only(s, far, {left, right}, {q}, {slider}));
  // Cut so that one piece has both walls and the other touches the corner
  // line only at the rim (no face on a wall): the first piece's walls tell
  // for both, since two parts' interiors do not overlap. Alone, the second
  // tells nothing: a hit.
  const Vec3 slant{-1, -1, -1};
  extract::Cone walls{out(q, ey, mx, {0, 0, 1}), out(q, my, ex, {0, 0, 1}), out(q, ey, down, {1, 0, 0}),
                      out(q, ex, down, {0, 1, 0}), out(q, mx, slant, {1, -1, 0}), out(q, slant, my, {-1, 1, 0})},
      wedge{out(q, mx, my, {0, 0, 1}), out(q, slant, mx, {-1, 1, 0}), out(q, my, slant, {1, -1, 0})};
  EXPECT_TRUE(extract::touches_only(s, far, {walls, wedge}, {q}, {slider}));
  EXPECT_FALSE(extract::touches_only(s, far, {wedge}, {q}, {slider}));
  // Without the slider's walls there is no prism to tell: a hit.
  EXPECT_FALSE(extract::touches_only(s, far, {body}, {q}, {{slider[0]}}));
}

TEST(ExtractTest, EnclosedBallCannotLeaveInAnyDirection) {
  Case c = box_case(8, 8, 8, {1, 1, 1}, {0, 0, 0},
                    [&](const Vec3& p) { return ball_in_box(p, 1, 0); }, {0, 1});
  for (int i = 0; i < 40; ++i) {
    const double z = 1 - (2.0 * i + 1) / 40, r = std::sqrt(1 - z * z), phi = 2.4 * i;
    const Vec3 d{r * std::cos(phi), r * std::sin(phi), z};
    ExtractabilityCheck ball = check_extractable(c.parts, 1, d, {0});
    EXPECT_FALSE(ball.ok());
    EXPECT_GT(ball.forward_hits + ball.backward_hits, 0u);
    EXPECT_FALSE(check_extractable(c.parts, 0, d, {1}).ok());
  }
}

// The edge sweep of a part with many edges runs in strips side by side. The
// crossed bars with P's part grown by 2000 small tets above R (in R's
// shadow, so their edges are swept, but clear of it: moving up, they only
// move away) must give the bars' edge pairs and crossings, no more, no fewer.
TEST(ExtractTest, EdgeSweepInStripsFindsWhatOneSweepFinds) {
  const PartSet bars = crossed_bars();
  const ExtractabilityCheck alone = check_extractable(bars, 0, {0, 0, 1}, {1});
  ASSERT_GT(alone.edge_hits, 0u);
  PartSet set = bars;
  Part& p = set.parts[0];
  const double h = 0.04;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 50; ++j)
      for (int k = 0; k < 10; ++k) {
        const Vec3 o{4.05 + 0.22 * i, 0.1 + 0.196 * j, 5 + 0.2 * k};
        const auto base = static_cast<uint32_t>(p.mesh.positions.size());
        for (const Vec3& c : {o, Vec3{o[0] + h, o[1], o[2]}, Vec3{o[0], o[1] + h, o[2]},
                              Vec3{o[0], o[1], o[2] + h}}) {
          p.global_vertex.push_back(static_cast<uint32_t>(set.positions.size()));
          set.positions.push_back(c);
          p.mesh.positions.push_back(c);
        }
        // Counter-clockwise from outside (the tet's fourth corner is above its first).
        for (const Tri& t : {Tri{0, 2, 1}, Tri{0, 1, 3}, Tri{0, 3, 2}, Tri{1, 2, 3}})
          p.mesh.triangles.push_back({base + t[0], base + t[1], base + t[2]});
      }
  const size_t nf = p.mesh.triangles.size();
  p.mesh.face_labels.assign(nf, 0);
  p.face_neighbor.assign(nf, -1);
  p.face_input.assign(nf, kNoInputFace);
  p.face_tet.assign(nf, 0);
  p.volume_mm3 = signed_volume(p.mesh);
  ASSERT_GT(p.volume_mm3, bars.parts[0].volume_mm3) << "the small tets are oriented outward";
  const ExtractabilityCheck grown = check_extractable(set, 0, {0, 0, 1}, {1});
  EXPECT_EQ(grown.forward_hits, 0u);
  EXPECT_EQ(grown.backward_hits, 0u);
  EXPECT_EQ(grown.edge_pairs, alone.edge_pairs);
  EXPECT_EQ(grown.edge_hits, alone.edge_hits);
  EXPECT_EQ(grown.message, alone.message);
  // Downwards the small tets run into R.
  EXPECT_GT(check_extractable(set, 0, {0, 0, -1}, {1}).forward_hits, 0u);
}


// The cache hands back a part's faces while the part is unchanged, a new one
// as soon as a face or a vertex position differs, and the tests it serves
// find exactly what uncached ones find.
TEST(ExtractTest, PartFacesCacheFollowsEveryChange) {
  Case c = column_with_foot({2, 3, 3});
  extract::PartFacesCache cache;
  const auto t0 = cache.get(c.parts, 0), t1 = cache.get(c.parts, 1);
  EXPECT_EQ(cache.get(c.parts, 0), t0);
  EXPECT_EQ(cache.get(c.parts, 1), t1);

  const Vec3 down{0, 0, -1};
  auto hits = [&](extract::PartFacesCache* with) {
    auto scene = std::make_shared<const extract::PartScene>(c.parts, std::vector<uint32_t>{1}, with);
    extract::SweepTester tester(c.parts, 0, {1}, scene, with);
    return tester.test(down, false);
  };
  const extract::SweepHits plain = hits(nullptr), cached = hits(&cache);
  EXPECT_TRUE(plain.collides());  // the foot locks part 0
  EXPECT_EQ(plain.forward_hits, cached.forward_hits);
  EXPECT_EQ(plain.backward_hits, cached.backward_hits);
  EXPECT_EQ(plain.edge_hits, cached.edge_hits);
  EXPECT_EQ(plain.forward_rays, cached.forward_rays);
  EXPECT_EQ(cache.get(c.parts, 1), t1);  // used, not rebuilt

  // Move one vertex that only part 0 has (a bottom corner of the box).
  uint32_t g = 0;
  for (uint32_t v : c.parts.parts[0].global_vertex)
    if (c.parts.positions[v] == Vec3{0, 0, 0}) g = v;
  ASSERT_EQ(c.parts.positions[g], (Vec3{0, 0, 0}));
  std::vector<Vec3> moved = c.parts.positions;
  moved[g] = {0.01, 0.02, 0.03};
  ASSERT_TRUE(update_positions(c.parts, moved).ok());
  EXPECT_NE(cache.get(c.parts, 0), t0);
  EXPECT_EQ(cache.get(c.parts, 1), t1);

  // New faces (a fresh extraction after a cut) make a new entry too.
  Context ctx;
  auto cut = tet_edit::cut_region(c.tets, c.region, 1, {{2.5, 2.5, 4.4}, unit({0.3, 0.2, 1})}, 1e-12, ctx);
  ASSERT_TRUE(cut.ok());
  auto fresh = extract_parts(c.tets, c.region, c.region_label, ctx);
  ASSERT_TRUE(fresh.ok());
  c.parts = std::move(*fresh);
  EXPECT_NE(cache.get(c.parts, 1), t1);
  const extract::SweepHits after_plain = hits(nullptr), after_cached = hits(&cache);
  EXPECT_EQ(after_plain.forward_hits, after_cached.forward_hits);
  EXPECT_EQ(after_plain.backward_hits, after_cached.backward_hits);
  EXPECT_EQ(after_plain.edge_hits, after_cached.edge_hits);
}

// A passing test is kept with the faces it ran on and answers the same test
// again (the final verification's re-check of a part nothing changed since
// it left), but only while every one of those parts is exactly unchanged,
// and only for the same parts and direction; a collision is never kept.
TEST(ExtractTest, PassingTestsAreReusedOnlyWhileNothingChanged) {
  Case c = box_case(6, 4, 4, {1, 1, 1}, {0, 0, 0}, [](const Vec3& p) { return p[0] > 3 ? 1u : 0u; },
                    {0, 1});
  ASSERT_EQ(c.parts.parts.size(), 2u);
  const uint32_t right = c.parts.parts[0].region == 1 ? 0 : 1, left = 1 - right;
  extract::PartFacesCache cache;
  auto test = [&](const Vec3& d, extract::PartFacesCache* with) {
    auto scene = std::make_shared<const extract::PartScene>(c.parts, std::vector<uint32_t>{left}, with);
    extract::SweepTester tester(c.parts, right, {left}, scene, with);
    return tester.test(d, true);
  };
  const Vec3 out{1, 0, 0}, in{-1, 0, 0};
  const extract::SweepHits first = test(out, &cache);
  ASSERT_FALSE(first.collides()) << first.first;
  EXPECT_GT(first.forward_rays + first.backward_rays, 0u);
  EXPECT_EQ(cache.reused_verdicts(), 0u);
  const extract::SweepHits again = test(out, &cache);
  EXPECT_EQ(cache.reused_verdicts(), 1u);
  EXPECT_EQ(again.forward_rays, first.forward_rays);
  EXPECT_EQ(again.backward_rays, first.backward_rays);
  EXPECT_EQ(again.edge_pairs, first.edge_pairs);
  // Another direction, or a collision: run, not reused.
  EXPECT_FALSE(test(unit({1, 0.01, 0}), &cache).collides());
  EXPECT_TRUE(test(in, &cache).collides());
  EXPECT_TRUE(test(in, &cache).collides());
  EXPECT_EQ(cache.reused_verdicts(), 1u);
  // Move a vertex of the other part only: the kept verdict no longer
  // applies, and the test that runs gives what an uncached one gives.
  uint32_t g = 0;
  bool found = false;
  for (uint32_t v : c.parts.parts[left].global_vertex)
    if (c.parts.positions[v] == Vec3{0, 0, 4}) g = v, found = true;
  ASSERT_TRUE(found);
  std::vector<Vec3> moved = c.parts.positions;
  moved[g] = {5.5, 0, 4};  // a far corner of the left part pulled over the right one
  ASSERT_TRUE(update_positions(c.parts, moved).ok());
  const extract::SweepHits changed = test(out, &cache), plain = test(out, nullptr);
  EXPECT_EQ(cache.reused_verdicts(), 1u);
  EXPECT_EQ(changed.collides(), plain.collides());
  EXPECT_EQ(changed.forward_hits, plain.forward_hits);
  EXPECT_EQ(changed.backward_hits, plain.backward_hits);
  EXPECT_EQ(changed.edge_hits, plain.edge_hits);
}

// The vertex rays of the collision test, cast one by one against every
// face with CGAL's exact ray-triangle test: the vertices of `from` whose ray
// along d meets a face of `into` that does not contain the vertex.
size_t brute_force_ray_hits(const PartSet& set, const std::vector<uint32_t>& from,
                            const std::vector<uint32_t>& into, const Vec3& d) {
  using K = CGAL::Exact_predicates_inexact_constructions_kernel;
  auto pt = [&](const Vec3& x) { return K::Point_3(x[0], x[1], x[2]); };
  std::vector<std::pair<K::Triangle_3, Tri>> faces;
  for (uint32_t r : into) {
    const Part& p = set.parts[r];
    for (const Tri& t : p.mesh.triangles) {
      const Tri g{p.global_vertex[t[0]], p.global_vertex[t[1]], p.global_vertex[t[2]]};
      const K::Triangle_3 tri(pt(set.positions[g[0]]), pt(set.positions[g[1]]), pt(set.positions[g[2]]));
      if (!tri.is_degenerate()) faces.emplace_back(tri, g);
    }
  }
  std::set<uint32_t> vertices;
  for (uint32_t q : from) vertices.insert(set.parts[q].global_vertex.begin(), set.parts[q].global_vertex.end());
  size_t hits = 0;
  for (uint32_t v : vertices) {
    const Vec3& x = set.positions[v];
    const K::Point_3 far = pt({x[0] + d[0], x[1] + d[1], x[2] + d[2]});
    const K::Ray_3 ray(pt(x), far);
    // Sliding contact: a ray in a face's plane does not meet it, and a ray
    // that starts along a face of the other side (into its corner at v) is
    // on that side's surface: it enters only through a face facing it.
    auto in_plane = [&](const K::Triangle_3& tri) {
      return CGAL::orientation(tri[0], tri[1], tri[2], pt(x)) == CGAL::COPLANAR &&
             CGAL::orientation(tri[0], tri[1], tri[2], far) == CGAL::COPLANAR;
    };
    bool along_surface = false;
    for (const auto& [tri, g] : faces)
      for (int k = 0; k < 3; ++k)
        if (g[k] == v && in_plane(tri) &&
            CGAL::coplanar_orientation(tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3], far) != CGAL::NEGATIVE &&
            CGAL::coplanar_orientation(tri[k], tri[(k + 2) % 3], tri[(k + 1) % 3], far) != CGAL::NEGATIVE)
          along_surface = true;
    for (const auto& [tri, g] : faces) {
      if (g[0] == v || g[1] == v || g[2] == v) continue;
      if (in_plane(tri)) continue;
      if (along_surface) {
        const K::Vector_3 n = CGAL::cross_product(tri[1] - tri[0], tri[2] - tri[0]);
        const double nd = (n.x() * d[0] + n.y() * d[1] + n.z() * d[2]) /
                          std::sqrt(n.squared_length() * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]));
        if (nd > 1e-8) continue;  // faces away: the ray would leave through it
      }
      if (CGAL::do_intersect(ray, tri)) {
        ++hits;
        break;
      }
    }
  }
  return hits;
}

// Two square pyramids, one point up and one point down, touching at their
// shared apex, the upper one turned by 45°. Moving the lower one up pushes
// its apex into the upper one at the ray's very start, where the ray skips
// the faces at its vertex; the only faces it meets after that face along d.
PartSet hourglass() {
  PartSet set;
  const double r = std::sqrt(2.0);
  set.positions = {{0, 0, 0},  {-1, -1, -1}, {1, -1, -1}, {1, 1, -1}, {-1, 1, -1},
                   {r, 0, 1}, {0, r, 1},    {-r, 0, 1},  {0, -r, 1}};
  std::vector<Tri> lower{{1, 4, 3}, {1, 3, 2}}, upper{{5, 6, 7}, {5, 7, 8}};
  for (uint32_t i = 0; i < 4; ++i) {
    lower.push_back({1 + i, 1 + (i + 1) % 4, 0});
    upper.push_back({5 + (i + 1) % 4, 5 + i, 0});
  }
  add_part(set, lower);
  add_part(set, upper);
  return set;
}

// The rays go through shadow grids, a filter in front of the exact test:
// every vertex whose ray meets a face must still be found, both ways, on
// flat and curved interfaces, for rays along the axes (which run inside the
// grid's faces), oblique ones, a model far from the origin, and faces
// crowded into a cell.
TEST(ExtractTest, VertexRaysFindWhatABruteForceCastFinds) {
  std::vector<std::pair<std::string, Case>> cases;
  cases.emplace_back("column with a foot", column_with_foot({2, 3, 3}));
  cases.emplace_back("two halves", box_case(6, 4, 4, {1, 1, 1}, {0, 0, 0},
                                            [](const Vec3& p) { return p[0] > 3 ? 1u : 0u; }, {0, 1}));
  // Seen along z, each wall and the interface stack 48 faces over a line:
  // crowded cells, and faces seen edge-on by the shadow test.
  cases.emplace_back("two tall halves", box_case(4, 4, 24, {1, 1, 0.25}, {0, 0, 0},
                                                 [](const Vec3& p) { return p[0] > 2 ? 1u : 0u; }, {0, 1}));
  cases.emplace_back("ball in a box", box_case(8, 8, 8, {1, 1, 1}, {0, 0, 0},
                                               [](const Vec3& p) { return ball_in_box(p, 1, 0); }, {0, 1}));
  cases.emplace_back("ball in a box, far away",
                     box_case(8, 8, 8, {1, 1, 1}, {3e5, -2e5, 1e5}, [](const Vec3& p) {
                       return ball_in_box({p[0] - 3e5, p[1] + 2e5, p[2] - 1e5}, 1, 0);
                     }, {0, 1}));
  Case touching;
  touching.parts = hourglass();
  ASSERT_GT(touching.parts.parts[0].volume_mm3, 0);
  ASSERT_GT(touching.parts.parts[1].volume_mm3, 0);
  cases.emplace_back("hourglass", std::move(touching));
  std::vector<Vec3> dirs;
  for (int a = 0; a < 3; ++a)
    for (double s : {1.0, -1.0}) {
      Vec3 e{0, 0, 0};
      e[a] = s;
      dirs.push_back(e);
    }
  for (int i = 0; i < 24; ++i) {
    const double z = 1 - (2.0 * i + 1) / 24, r = std::sqrt(1 - z * z), phi = 2.39996 * i;
    dirs.push_back({r * std::cos(phi), r * std::sin(phi), z});
  }
  size_t with_hits = 0, without = 0, contacts = 0;
  for (const auto& [name, c] : cases) {
    ASSERT_EQ(c.parts.parts.size(), 2u) << name;
    for (uint32_t p = 0; p < 2; ++p) {
      const uint32_t r = 1 - p;
      auto scene = std::make_shared<const extract::PartScene>(c.parts, std::vector<uint32_t>{r});
      extract::SweepTester tester(c.parts, p, {r}, scene);
      for (const Vec3& d : dirs) {
        const extract::SweepHits h = tester.test(d, false);
        ASSERT_TRUE(h.error.empty()) << h.error;
        const size_t forward = brute_force_ray_hits(c.parts, {p}, {r}, d);
        const size_t backward = brute_force_ray_hits(c.parts, {r}, {p}, {-d[0], -d[1], -d[2]});
        // The brute force counts every meeting; the test leaves out the
        // rays that only touch a face's border in sliding contact.
        EXPECT_EQ(h.forward_hits + h.forward_contacts, forward)
            << name << ", part " << p << " along " << d[0] << " " << d[1] << " " << d[2];
        EXPECT_EQ(h.backward_hits + h.backward_contacts, backward)
            << name << ", part " << p << " along " << d[0] << " " << d[1] << " " << d[2];
        contacts += h.forward_contacts + h.backward_contacts;
        (forward + backward > 0 ? with_hits : without) += 1;
      }
    }
  }
  // Both kinds of answer were checked.
  EXPECT_GT(with_hits, 20u);
  EXPECT_GT(without, 5u);
  EXPECT_GT(contacts, 0u) << "some rays slide along a face into another's border";
}

// Every edge of part p swept along d (far beyond the model) against every
// edge of part r that shares no vertex with it, by CGAL's exact
// triangle-segment test: the crossings, with no filter of any kind.
size_t brute_force_edge_crossings(const PartSet& set, uint32_t p, uint32_t r, const Vec3& d) {
  using K = CGAL::Exact_predicates_inexact_constructions_kernel;
  auto pt = [&](const Vec3& x) { return K::Point_3(x[0], x[1], x[2]); };
  auto edges_of = [&](uint32_t q) {
    std::set<std::array<uint32_t, 2>> out;
    const Part& part = set.parts[q];
    for (const Tri& t : part.mesh.triangles)
      for (int k = 0; k < 3; ++k) {
        const uint32_t a = part.global_vertex[t[k]], b = part.global_vertex[t[(k + 1) % 3]];
        out.insert({std::min(a, b), std::max(a, b)});
      }
    return out;
  };
  const double far = 1e3;
  size_t crossings = 0;
  for (const auto& e : edges_of(p)) {
    const Vec3 &a = set.positions[e[0]], &b = set.positions[e[1]];
    const K::Point_3 A = pt(a), B = pt(b), A2 = pt({a[0] + far * d[0], a[1] + far * d[1], a[2] + far * d[2]}),
                     B2 = pt({b[0] + far * d[0], b[1] + far * d[1], b[2] + far * d[2]});
    if (CGAL::collinear(A, B, B2)) continue;
    const K::Triangle_3 strip[2] = {K::Triangle_3(A, B, B2), K::Triangle_3(A, B2, A2)};
    for (const auto& g : edges_of(r)) {
      if (g[0] == e[0] || g[0] == e[1] || g[1] == e[0] || g[1] == e[1]) continue;
      const K::Segment_3 seg(pt(set.positions[g[0]]), pt(set.positions[g[1]]));
      if (CGAL::do_intersect(strip[0], seg) || CGAL::do_intersect(strip[1], seg)) ++crossings;
    }
  }
  return crossings;
}

// The edge sweep keeps only the edges where a first contact can push in
// (convex, and facing the motion: PartFaces::edge_normals). Against a
// brute force over every edge and face, on bars crossed at random (turned
// about every axis, offset so that some pass clear, some meet at a vertex,
// and many meet edge against edge only), the verdict must be the same, and
// so must the sampled sweep's, which moves the part and looks for
// intersecting faces.
TEST(ExtractTest, EdgeSweepFindsWhatABruteForceSweepFinds) {
  std::mt19937 rng(20261213);
  std::uniform_real_distribution<double> unit_interval(0, 1);
  auto in = [&](double lo, double hi) { return lo + (hi - lo) * unit_interval(rng); };
  auto rotation = [&](double tilt) {
    const double z = in(0, 2 * M_PI), x = in(-tilt, tilt), y = in(-tilt, tilt);
    const std::array<Vec3, 3> rz{Vec3{std::cos(z), -std::sin(z), 0}, Vec3{std::sin(z), std::cos(z), 0}, Vec3{0, 0, 1}};
    const std::array<Vec3, 3> rx{Vec3{1, 0, 0}, Vec3{0, std::cos(x), -std::sin(x)}, Vec3{0, std::sin(x), std::cos(x)}};
    const std::array<Vec3, 3> ry{Vec3{std::cos(y), 0, std::sin(y)}, Vec3{0, 1, 0}, Vec3{-std::sin(y), 0, std::cos(y)}};
    auto mul = [](const std::array<Vec3, 3>& a, const std::array<Vec3, 3>& b) {
      std::array<Vec3, 3> c{};
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
      return c;
    };
    return mul(rz, mul(rx, ry));
  };
  size_t clear = 0, by_vertex = 0, edge_only = 0;
  for (int i = 0; i < 240; ++i) {
    // Bars 10 long, tilted by at most 0.05: P below z = 1, R above z = 2.
    const Vec3 rc{in(-6, 6), in(-6, 6), 3};
    const PartSet set = two_boxes(box_corners({-5, -0.5, -0.5}, {5, 0.5, 0.5}, rotation(0.05)),
                                  box_corners({rc[0] - 0.5, rc[1] - 5, 2.5}, {rc[0] + 0.5, rc[1] + 5, 3.5},
                                              rotation(0.05), rc));
    const Vec3 d = unit({in(-0.3, 0.3), in(-0.3, 0.3), 1});
    auto scene = std::make_shared<const extract::PartScene>(set, std::vector<uint32_t>{1});
    extract::SweepTester tester(set, 0, {1}, scene);
    const extract::SweepHits h = tester.test(d, false);
    ASSERT_TRUE(h.error.empty()) << h.error;
    const size_t rays = brute_force_ray_hits(set, {0}, {1}, d) +
                        brute_force_ray_hits(set, {1}, {0}, {-d[0], -d[1], -d[2]});
    const size_t crossings = brute_force_edge_crossings(set, 0, 1, d);
    const bool brute = rays + crossings > 0;
    EXPECT_EQ(h.collides(), brute) << "case " << i << ": " << rays << " rays and " << crossings
                                   << " edge crossings by brute force; the test's: " << h.first;
    const bool sampled = test::sampled_sweep_collision(set, 0, d, {1}, 0.02, 20) > 0;
    EXPECT_EQ(sampled, brute) << "case " << i;
    if (!brute) {
      ++clear;
    } else if (rays > 0) {
      ++by_vertex;
    } else {
      ++edge_only;
      EXPECT_GT(h.edge_hits, 0u) << "case " << i;
    }
  }
  std::printf("turned bars: %zu pass clear, %zu meet at a vertex, %zu meet edge against edge only\n", clear,
              by_vertex, edge_only);
  // Every kind of answer was checked, edge against edge alone many times.
  EXPECT_GT(clear, 20u);
  EXPECT_GT(by_vertex, 20u);
  EXPECT_GT(edge_only, 20u);
}

// Two slabs over [0, 6]² meeting at a wavy height field (bumps and
// saddles, so each side has convex and reflex edges there): P from z = 0 up
// to it, R from it up to z = 3, the wave's vertices shared. n cells a side.
PartSet wavy_slabs(int n) {
  PartSet set;
  const double w = 6;
  auto grid_vertex = [&](int i, int j, double z) {
    set.positions.push_back({w * i / n, w * j / n, z});
    return static_cast<uint32_t>(set.positions.size() - 1);
  };
  std::vector<uint32_t> bottom, wave, top;  // (i, j) at i * (n + 1) + j
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) {
      const double x = w * i / n, y = w * j / n;
      bottom.push_back(grid_vertex(i, j, 0));
      wave.push_back(grid_vertex(i, j, 1.5 + 0.3 * std::sin(x) * std::cos(y)));
      top.push_back(grid_vertex(i, j, 3));
    }
  // The slab between `lower` and `upper`, faces counter-clockwise from outside.
  auto slab = [&](const std::vector<uint32_t>& lower, const std::vector<uint32_t>& upper) {
    std::vector<Tri> global;
    auto at = [&](const std::vector<uint32_t>& g, int i, int j) { return g[static_cast<size_t>(i * (n + 1) + j)]; };
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const bool flip = (i + j) % 2 != 0;  // both diagonals occur
        for (int s = 0; s < 2; ++s) {
          const auto& g = s == 0 ? upper : lower;
          const uint32_t a = at(g, i, j), b = at(g, i + 1, j), c = at(g, i + 1, j + 1), d = at(g, i, j + 1);
          std::array<Tri, 2> t = flip ? std::array<Tri, 2>{Tri{a, b, d}, Tri{b, c, d}}
                                      : std::array<Tri, 2>{Tri{a, b, c}, Tri{a, c, d}};
          for (Tri f : t) global.push_back(s == 0 ? f : Tri{f[0], f[2], f[1]});  // up top, down below
        }
      }
    for (int k = 0; k < n; ++k) {
      auto wall = [&](uint32_t l0, uint32_t l1, uint32_t u0, uint32_t u1) {  // l0 -> l1 runs counter-clockwise
        global.push_back({l0, l1, u1});
        global.push_back({l0, u1, u0});
      };
      wall(at(lower, k, 0), at(lower, k + 1, 0), at(upper, k, 0), at(upper, k + 1, 0));  // y = 0
      wall(at(lower, k + 1, n), at(lower, k, n), at(upper, k + 1, n), at(upper, k, n));  // y = w
      wall(at(lower, 0, k + 1), at(lower, 0, k), at(upper, 0, k + 1), at(upper, 0, k));  // x = 0
      wall(at(lower, n, k), at(lower, n, k + 1), at(upper, n, k), at(upper, n, k + 1));  // x = w
    }
    add_part(set, global);
  };
  slab(bottom, wave);
  slab(wave, top);
  return set;
}

// Where a part leaves its neighbour across a curved interface, the
// interface's edges only move apart: on each side both faces of such an
// edge face away from the motion, so none enters the sweep (on fine parts
// these were nearly all the edge pairs), whether convex or not, while the
// rays still run.
TEST(ExtractTest, LeavingAcrossAnInterfaceSweepsNoInterfaceEdge) {
  const PartSet set = wavy_slabs(24);
  ASSERT_GT(set.parts[0].volume_mm3, 0);
  ASSERT_NEAR(set.parts[0].volume_mm3 + set.parts[1].volume_mm3, 6 * 6 * 3, 1e-9);
  // Edges with a face off the wave where two planes meet (the rims and the
  // slabs' corners): only these may be swept.
  auto off_wave_edges = [&](uint32_t q) {
    std::map<std::array<uint32_t, 2>, std::vector<size_t>> faces;  // edge -> its faces
    const Part& part = set.parts[q];
    for (size_t f = 0; f < part.mesh.triangles.size(); ++f) {
      const Tri& t = part.mesh.triangles[f];
      for (int k = 0; k < 3; ++k) {
        const uint32_t a = part.global_vertex[t[k]], b = part.global_vertex[t[(k + 1) % 3]];
        faces[{std::min(a, b), std::max(a, b)}].push_back(f);
      }
    }
    auto normal = [&](size_t f) {
      const Tri& t = part.mesh.triangles[f];
      const Vec3 &a = part.mesh.positions[t[0]], &b = part.mesh.positions[t[1]], &c = part.mesh.positions[t[2]];
      const Vec3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
      return unit({u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]});
    };
    auto on_wave = [&](size_t f) {
      for (uint32_t v : part.mesh.triangles[f])
        if (std::fabs(part.mesh.positions[v][2] - 1.5) > 0.31) return false;
      return true;
    };
    size_t n = 0;
    for (const auto& [e, fs] : faces) {
      if (fs.size() != 2 || (on_wave(fs[0]) && on_wave(fs[1]))) continue;
      n += dot(normal(fs[0]), normal(fs[1])) < 1 - 1e-12 ? 1 : 0;
    }
    return std::make_pair(n, faces.size());
  };
  const auto [p_off, p_all] = off_wave_edges(0);
  const auto [r_off, r_all] = off_wave_edges(1);
  ASSERT_LT(p_off + 1000, p_all) << "the wave has most of the edges";
  ASSERT_LT(r_off + 1000, r_all);
  auto scene_p = std::make_shared<const extract::PartScene>(set, std::vector<uint32_t>{0});
  auto scene_r = std::make_shared<const extract::PartScene>(set, std::vector<uint32_t>{1});
  extract::SweepTester down(set, 0, {1}, scene_r), up(set, 1, {0}, scene_p);
  for (const Vec3& d : {Vec3{0, 0, -1}, unit({0.2, 0.1, -1}), unit({-0.15, 0.2, -1})}) {
    const extract::SweepHits h = down.test(d, false);
    EXPECT_FALSE(h.collides()) << h.first;
    EXPECT_LE(h.p_edges_swept, p_off);
    EXPECT_LE(h.r_edges_swept, r_off);
    EXPECT_GT(h.forward_rays + h.backward_rays, 1000u);
    const extract::SweepHits g = up.test({-d[0], -d[1], -d[2]}, false);
    EXPECT_FALSE(g.collides()) << g.first;
    EXPECT_LE(g.p_edges_swept, r_off);
    EXPECT_LE(g.r_edges_swept, p_off);
  }
  // Sideways, the wave locks them: the test still says so.
  EXPECT_TRUE(down.test({1, 0, 0}, false).collides());
}


}  // namespace
}  // namespace volseg
