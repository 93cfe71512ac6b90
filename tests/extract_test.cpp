#include "volseg/extract.h"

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

#include "extract/carve_cone.h"
#include "extract/collision.h"
#include "tet_edit/plane_cut.h"
#include "detail/rebuild_parts.h"
#include "extract/surround_graph.h"
#include "tet_edit/vertex_stars.h"
#include "plan_check.h"
#include "tet_grid.h"
#include "volseg/parts.h"
#include "volseg/verify.h"

namespace volseg {
namespace {

using test::TetGrid;
using test::expect_plan_holds;
using test::sampled_sweep_collision;

double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }
Vec3 unit(Vec3 a) {
  const double l = norm(a);
  return {a[0] / l, a[1] / l, a[2] / l};
}

// A partitioned tet mesh with its input surface, ready for the stage.
struct Case {
  TetMesh tets;
  TriMesh input;
  std::vector<uint32_t> region, region_label;
  PartSet parts;
};

void finish(Case& c) {
  Context ctx;
  auto ps = extract_parts(c.tets, c.region, c.region_label, ctx);
  ASSERT_TRUE(ps.ok()) << ps.error().to_string();
  c.parts = std::move(*ps);
}

// The whole box of a grid, regions by a rule on cube centres.
Case box_case(int nx, int ny, int nz, Vec3 h, Vec3 origin,
              const std::function<uint32_t(const Vec3&)>& rule, std::vector<uint32_t> labels,
              bool by_cube = true) {
  TetGrid g = test::make_tet_grid(nx, ny, nz, h, origin);
  Case c;
  c.region = by_cube ? test::regions_by_cube(g, rule) : test::regions_by(g, rule);
  c.region_label = std::move(labels);
  test::use_fine_input(g, [&](size_t t) { return c.region_label[c.region[t]]; });
  c.tets = std::move(g.tets);
  c.input = std::move(g.input);
  finish(c);
  return c;
}

// Whole cubes of a grid kept by a rule on their centres (-1: empty space);
// the surface of what is kept becomes the input, one triangle per face.
Case carved_case(int nx, int ny, int nz, Vec3 h, Vec3 origin,
                 const std::function<int(const Vec3&)>& rule, std::vector<uint32_t> labels) {
  TetGrid g = test::make_tet_grid(nx, ny, nz, h, origin);
  Case c;
  c.region_label = std::move(labels);
  std::vector<uint32_t> new_index(g.tets.positions.size(), 0xFFFFFFFFu);
  for (size_t t = 0; t < g.tets.num_tets(); ++t) {
    Vec3 ctr;
    for (int k = 0; k < 3; ++k) ctr[k] = origin[k] + (g.tet_cube[t][k] + 0.5) * h[k];
    const int r = rule(ctr);
    if (r < 0) continue;
    std::array<uint32_t, 4> tet{};
    for (int k = 0; k < 4; ++k) {
      uint32_t& v = new_index[g.tets.tets[t][k]];
      if (v == 0xFFFFFFFFu) {
        v = static_cast<uint32_t>(c.tets.positions.size());
        c.tets.positions.push_back(g.tets.positions[g.tets.tets[t][k]]);
      }
      tet[k] = v;
    }
    c.tets.tets.push_back(tet);
    c.region.push_back(static_cast<uint32_t>(r));
  }
  build_neighbors(c.tets);
  c.input.positions = c.tets.positions;
  for (uint32_t t = 0; t < c.tets.num_tets(); ++t)
    for (int f = 0; f < 4; ++f) {
      if (c.tets.neighbors[t][f] != -1) continue;
      const auto& tt = c.tets.tets[t];
      const uint32_t label = c.region_label[c.region[t]];
      c.tets.boundary.push_back(
          {t, static_cast<uint8_t>(f), static_cast<uint32_t>(c.input.triangles.size()), label});
      c.input.triangles.push_back({tt[kTetFace[f][0]], tt[kTetFace[f][1]], tt[kTetFace[f][2]]});
      c.input.face_labels.push_back(label);
    }
  finish(c);
  return c;
}

// A bar along z (|x| <= 1, |y| <= 2) between two end blocks (|x| <= 4,
// |y| <= 5, 5 <= |z| <= 7), region 0; a ring around the middle of the bar
// (|x| <= 3, |y| <= 4, |z| <= 2, outside the bar), region 1. The ring is
// locked: the bar holds it across, the blocks along the axis. The bar's
// cross-section is not square in cubes, so a cut through its diagonal is
// not along the grid's tet faces. cubes_per_unit refines the grid.
Case ring_on_bar(int cubes_per_unit = 1, Vec3 stretch = {1.0, 0.9, 1.1}) {
  const int k = cubes_per_unit;
  const Vec3 h{stretch[0] / k, stretch[1] / k, stretch[2] / k};
  const Vec3 origin{-4 * stretch[0], -5 * stretch[1], -7 * stretch[2]};
  return carved_case(8 * k, 10 * k, 14 * k, h, origin, [&](const Vec3& p) {
    const double x = std::fabs(p[0] / stretch[0]), y = std::fabs(p[1] / stretch[1]),
                 z = std::fabs(p[2] / stretch[2]);
    if (z >= 5) return 0;                  // end blocks
    if (x <= 1 && y <= 2) return 0;        // bar
    if (x <= 3 && y <= 4 && z <= 2) return 1;  // ring
    return -1;
  }, {0, 1});
}

void expect_valid(const Case& c) {
  PartSetCheck chk = check_partset(c.parts, c.tets, c.input);
  EXPECT_TRUE(chk.ok()) << chk.message;
  EXPECT_EQ(chk.conformance, 1.0);
  EXPECT_LT(chk.relative_volume_error, 1e-9);
  for (size_t t = 0; t < c.tets.num_tets(); ++t)
    ASSERT_GT(tet_volume(c.tets, t), 0) << "tet " << t << " is inverted or flat";
}

ExtractionPlan run(Case& c, const ExtractOptions& opt = {}) {
  Context ctx;
  auto plan = refine_extraction(c.tets, c.region, c.region_label, c.parts, opt, ctx);
  EXPECT_TRUE(plan.ok()) << plan.error().to_string();
  if (!plan.ok()) return {};
  std::printf("[ plan ] %s; %zu directions, %zu collision tests, %.3f s\n", plan->message.c_str(),
              plan->directions_tested, plan->collision_tests, plan->seconds);
  return std::move(*plan);
}

// ---------------------------------------------------------------- surround graph

double ball_rule_r = 2.6;
uint32_t ball_in_box(const Vec3& p, uint32_t inside, uint32_t outside) {
  const double dx = p[0] - 4, dy = p[1] - 4, dz = p[2] - 4;
  return dx * dx + dy * dy + dz * dz < ball_rule_r * ball_rule_r ? inside : outside;
}

TEST(ExtractTest, SurroundConventionBallInBox) {
  for (bool ball_first : {false, true}) {
    SCOPED_TRACE(ball_first ? "ball is region 0" : "box is region 0");
    const uint32_t ball = ball_first ? 0 : 1, box = 1 - ball;
    Case c = box_case(8, 8, 8, {1, 1, 1}, {0, 0, 0},
                      [&](const Vec3& p) { return ball_in_box(p, ball, box); }, {0, 1});
    ASSERT_EQ(c.parts.parts.size(), 2u);
    ASSERT_EQ(c.parts.interfaces.size(), 1u);
    const extract::InterfaceConvexity ic =
        extract::interface_convexity(c.parts, c.parts.interfaces[0]);
    std::printf("[ surround ] ball in box, seen from part %u (%s): s_c %.3f, normalized %.3f\n",
                ic.a, ic.a == ball ? "ball" : "box", ic.s_c, ic.normalized);
    // From the ball the interface is convex (normals point away from c), from the box concave.
    if (ic.a == ball) EXPECT_GT(ic.normalized, 0.3);
    else EXPECT_LT(ic.normalized, -0.3);
    // The centroid of the interface is the ball's centre.
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(ic.centroid[k], 4, 0.05);
    extract::SurroundGraph g = extract::build_surround_graph(c.parts, 0.05);
    ASSERT_EQ(g.edges.size(), 1u);
    EXPECT_EQ(g.edges[0].outer, box);
    EXPECT_EQ(g.edges[0].inner, ball);
    extract::SurroundOrder o = extract::surround_order(2, g.edges, {1, 1}, {1, 1});
    EXPECT_EQ(o.order, (std::vector<uint32_t>{box, ball}));
    EXPECT_TRUE(o.cycle_breaks.empty());
  }
}

TEST(ExtractTest, SurroundRingAroundBar) {
  Case c = ring_on_bar();
  ASSERT_EQ(c.parts.parts.size(), 2u);
  extract::SurroundGraph g = extract::build_surround_graph(c.parts, 0.05);
  ASSERT_EQ(g.interfaces.size(), 1u);
  std::printf("[ surround ] ring on bar, seen from the bar: normalized %.3f\n",
              g.interfaces[0].normalized);
  ASSERT_EQ(g.edges.size(), 1u);
  EXPECT_EQ(g.edges[0].outer, 1u) << "the ring surrounds the bar";
  EXPECT_EQ(g.edges[0].inner, 0u);
}

TEST(ExtractTest, FlatInterfacesGiveNoSurroundEdge) {
  struct Rule {
    const char* name;
    std::function<uint32_t(const Vec3&)> f;
    bool by_cube;
  };
  std::vector<Rule> rules{
      {"axis plane", [](const Vec3& p) { return p[2] < 3 ? 0u : 1u; }, true},
      {"oblique staircase", [](const Vec3& p) { return p[0] + 0.4 * p[1] - 0.3 * p[2] < 2 ? 0u : 1u; }, true},
      {"oblique Kuhn plane", [](const Vec3& p) { return p[0] - p[2] < 0 ? 0u : 1u; }, false},
  };
  for (const Rule& r : rules) {
    SCOPED_TRACE(r.name);
    Case c = box_case(6, 5, 7, {1, 1, 1}, {0, 0, 0}, r.f, {0, 1}, r.by_cube);
    ASSERT_EQ(c.parts.interfaces.size(), 1u);
    extract::SurroundGraph g = extract::build_surround_graph(c.parts, 0.05);
    std::printf("[ surround ] %s: normalized %.4f\n", r.name, g.interfaces[0].normalized);
    EXPECT_LT(std::fabs(g.interfaces[0].normalized), 0.05);
    EXPECT_TRUE(g.edges.empty());
  }
}

TEST(ExtractTest, SurroundOrderStartsACycleAtTheLargestPart) {
  // 3 -> 0 -> 1 -> 2 -> 0: part 3 is outermost, then the cycle {0, 1, 2}.
  std::vector<extract::SurroundEdge> e{{3, 0, 1}, {0, 1, 1}, {1, 2, 1}, {2, 0, 1}};
  extract::SurroundOrder o = extract::surround_order(4, e, {1, 5, 2, 0.5}, {1, 1, 1, 1});
  EXPECT_EQ(o.order, (std::vector<uint32_t>{3, 1, 2, 0}));
  EXPECT_EQ(o.cycle_breaks, (std::vector<uint32_t>{1}));
  EXPECT_EQ(o.in_cycles, (std::vector<uint32_t>{0, 1, 2}));
  // Without part 1: 3 and 2 both surround 0; the larger of the two first.
  extract::SurroundOrder o2 = extract::surround_order(4, e, {1, 5, 2, 0.5}, {1, 0, 1, 1});
  EXPECT_EQ(o2.order, (std::vector<uint32_t>{2, 3, 0}));
  EXPECT_TRUE(o2.cycle_breaks.empty());
  EXPECT_TRUE(o2.in_cycles.empty());
}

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

// ---------------------------------------------------------------- plane cut

TEST(ExtractTest, PlaneCutIsExactAndConforming) {
  // Region 1 is a box [2,8]x[1,6]x[1,7] inside region 0; the plane crosses
  // only its vertical edges, so the volume below it is area × height at the centre.
  Case c = box_case(10, 7, 8, {1, 1, 1}, {0, 0, 0}, [](const Vec3& p) {
    return p[0] > 2 && p[0] < 8 && p[1] > 1 && p[1] < 6 && p[2] > 1 && p[2] < 7 ? 1u : 0u;
  }, {0, 1});
  const double before0 = c.parts.parts[0].volume_mm3, before1 = c.parts.parts[1].volume_mm3;
  const size_t tets_before = c.tets.num_tets();
  tet_edit::Plane plane{{5.1, 3.37, 4.23}, unit({0.13, -0.21, 1})};
  Context ctx;
  auto cut = tet_edit::cut_region(c.tets, c.region, 1, plane, 1e-12, ctx);
  ASSERT_TRUE(cut.ok()) << cut.error().to_string();
  EXPECT_GT(cut->split_edges, 0u);
  EXPECT_GT(c.tets.num_tets(), tets_before);
  EXPECT_EQ(c.region.size(), c.tets.num_tets());
  EXPECT_EQ(cut->side.size(), c.tets.positions.size());

  // Neighbours as build_neighbors finds them from scratch.
  TetMesh fresh = c.tets;
  build_neighbors(fresh);
  EXPECT_EQ(fresh.neighbors, c.tets.neighbors);
  double below = 0, above = 0;
  for (size_t t = 0; t < c.tets.num_tets(); ++t) {
    ASSERT_GT(tet_volume(c.tets, t), 0) << "tet " << t;
    if (c.region[t] != 1) continue;
    double lo = 1e9, hi = -1e9;
    for (uint32_t v : c.tets.tets[t]) {
      const Vec3& x = c.tets.positions[v];
      const double s = dot({x[0] - plane.anchor[0], x[1] - plane.anchor[1], x[2] - plane.anchor[2]},
                           plane.normal);
      lo = std::min(lo, s), hi = std::max(hi, s);
    }
    EXPECT_FALSE(lo < -1e-9 && hi > 1e-9) << "tet " << t << " still crosses the plane";
    (hi > 1e-9 ? above : below) += tet_volume(c.tets, t);
  }
  // z of the plane over the box's centre (5, 3.5).
  const Vec3& n = plane.normal;
  const double zc = plane.anchor[2] - (n[0] * (5 - plane.anchor[0]) + n[1] * (3.5 - plane.anchor[1])) / n[2];
  const double expect_below = 6 * 5 * (zc - 1);
  EXPECT_NEAR(below, expect_below, 1e-9 * before1);
  EXPECT_NEAR(below + above, before1, 1e-9 * before1);

  // Relabel one side and re-extract: three valid parts, volumes unchanged in sum.
  for (size_t t = 0; t < c.tets.num_tets(); ++t)
    if (c.region[t] == 1 && tet_edit::tet_side(c.tets, cut->side, t) > 0) c.region[t] = 2;
  c.region_label.push_back(1);
  finish(c);
  ASSERT_EQ(c.parts.parts.size(), 3u);
  expect_valid(c);
  EXPECT_NEAR(c.parts.parts[0].volume_mm3, before0, 1e-9 * before0) << "the neighbour keeps its shape";
  EXPECT_NEAR(c.parts.parts[1].volume_mm3, expect_below, 1e-9 * before1);
  // The cut faces lie on the plane.
  for (const Interface& in : c.parts.interfaces) {
    if (!(in.a == 1 && in.b == 2)) continue;
    EXPECT_NEAR(in.area_mm2, 6 * 5 / n[2], 1e-9 * 30);
    for (const Tri& t : in.triangles)
      for (uint32_t v : t) {
        const Vec3& x = c.parts.positions[v];
        EXPECT_NEAR(dot({x[0] - plane.anchor[0], x[1] - plane.anchor[1], x[2] - plane.anchor[2]},
                        plane.normal),
                    0, 1e-12);
      }
  }
}

TEST(ExtractTest, PlaneCutAlongExistingFacesChangesNothing) {
  Case c = box_case(4, 4, 4, {1, 1, 1}, {0, 0, 0}, [](const Vec3&) { return 0u; }, {0});
  const size_t nt = c.tets.num_tets();
  Context ctx;
  auto cut = tet_edit::cut_region(c.tets, c.region, 0, {{2, 2, 2}, {0, 0, 1}}, 1e-12, ctx);
  ASSERT_TRUE(cut.ok());
  EXPECT_EQ(cut->split_edges, 0u);
  EXPECT_EQ(c.tets.num_tets(), nt);
  tet_edit::Pieces pcs = tet_edit::pieces_by_side(c.tets, c.region, 0, cut->side);
  ASSERT_EQ(pcs.pieces.size(), 2u);
  EXPECT_NEAR(pcs.pieces[0].volume_mm3, 32, 1e-9);
  EXPECT_NEAR(pcs.pieces[1].volume_mm3, 32, 1e-9);
  EXPECT_GT(pcs.shared[0].at(1), 0u);
  EXPECT_EQ(pcs.shared[0].at(1), pcs.shared[1].at(0));
}

// The split ranks its trial planes by the pieces worked out without a cut:
// they must be the pieces the cut makes (count, sides, volumes, reach, which
// touch which), for planes in general position, through grid vertices and
// along tet faces, and where the plane leaves several pieces on one side.
TEST(ExtractTest, PiecesAcrossAPlaneAreThePiecesOfTheCut) {
  const Case ring = ring_on_bar();
  const Case box = box_case(6, 5, 4, {1, 1, 1}, {0, 0, 0}, [](const Vec3&) { return 0u; }, {0});
  // Two tets on the face (a, b, c), a and b on the plane z = 0 and c above
  // it, their other corners below: the material below is two pieces that
  // touch at the edge ab only.
  Case pair;
  pair.tets.positions = {{0, 0, 0}, {1, 0, 0}, {0.5, 0, 1}, {0.5, 1, -1}, {0.5, -1, -1}};
  for (uint32_t d : {3u, 4u}) {
    std::array<uint32_t, 4> t{0, 1, 2, d};
    pair.tets.tets.push_back(t);
    if (tet_volume(pair.tets, pair.tets.tets.size() - 1) < 0) std::swap(pair.tets.tets.back()[0], pair.tets.tets.back()[1]);
  }
  build_neighbors(pair.tets);
  pair.region = {0, 0};
  struct Trial {
    const Case* c;
    uint32_t region;
    tet_edit::Plane plane;
  };
  const std::vector<Trial> trials{
      {&ring, 0, {{2.1, 0.1, 0.3}, unit({1, 0.03, 0.02})}},   // the blocks' ends: two pieces a side
      {&ring, 1, {{0.0, 0.0, 0.2}, unit({1, 0.02, 0.0})}},    // the ring in two
      {&ring, 0, {{0.0, 0.0, 5.5}, unit({0.0, 0.0, 1})}},     // through grid vertices
      {&box, 0, {{3, 2, 2}, unit({1, 1, 1})}},                // through vertices, across tets
      {&box, 0, {{3, 2, 2}, {0, 0, 1}}},                      // along tet faces
      {&box, 0, {{2.31, 2.47, 1.9}, unit({0.37, -0.61, 0.7})}},
      {&pair, 0, {{0, 0, 0}, {0, 0, 1}}}};
  for (size_t i = 0; i < trials.size(); ++i) {
    const Trial& tr = trials[i];
    const tet_edit::PiecesAcross est =
        tet_edit::pieces_across(tr.c->tets, tr.c->region, tr.region, tr.plane, 1e-9);
    ASSERT_FALSE(est.flat) << "trial " << i;
    {  // with the volumes given, as the split's trials call it: the same pieces
      std::vector<double> volumes(tr.c->tets.num_tets());
      for (size_t t = 0; t < volumes.size(); ++t) volumes[t] = tet_volume(tr.c->tets, t);
      const tet_edit::PiecesAcross given =
          tet_edit::pieces_across(tr.c->tets, tr.c->region, tr.region, tr.plane, 1e-9, &volumes);
      ASSERT_EQ(given.pieces.pieces.size(), est.pieces.pieces.size()) << "trial " << i;
      for (size_t k = 0; k < est.pieces.pieces.size(); ++k) {
        EXPECT_EQ(given.pieces.pieces[k].volume_mm3, est.pieces.pieces[k].volume_mm3) << i << "/" << k;
        EXPECT_EQ(given.pieces.pieces[k].tets, est.pieces.pieces[k].tets) << i << "/" << k;
      }
    }
    TetMesh m = tr.c->tets;
    std::vector<uint32_t> region = tr.c->region;
    Context ctx;
    auto cut = tet_edit::cut_region(m, region, tr.region, tr.plane, 1e-9, ctx);
    ASSERT_TRUE(cut.ok()) << cut.error().to_string();
    const tet_edit::Pieces real = tet_edit::pieces_by_side(m, region, tr.region, cut->side);
    ASSERT_EQ(est.pieces.pieces.size(), real.pieces.size()) << "trial " << i;
    ASSERT_GE(real.pieces.size(), 2u) << "trial " << i;
    if (i == 0) {
      EXPECT_EQ(real.pieces.size(), 3u) << "the ends of both blocks, and the rest";
    }
    if (i + 1 == trials.size()) {
      EXPECT_EQ(real.pieces.size(), 3u) << "one above, two below";
    }
    // Same order (largest first); volumes may tie, so compare in order of volume.
    for (size_t k = 0; k < real.pieces.size(); ++k) {
      EXPECT_NEAR(est.pieces.pieces[k].volume_mm3, real.pieces[k].volume_mm3, 1e-9) << i << "/" << k;
      EXPECT_NEAR(est.pieces.pieces[k].reach_mm, real.pieces[k].reach_mm, 1e-9) << i << "/" << k;
    }
    // Which piece touches which, as (side, volume) pairs.
    auto touching = [](const tet_edit::Pieces& p) {
      std::multiset<std::pair<long long, long long>> out;
      for (size_t a = 0; a < p.pieces.size(); ++a)
        for (const auto& [b, faces] : p.shared[a])
          if (faces > 0)
            out.insert({std::llround(p.pieces[a].volume_mm3 * 1e6) * p.pieces[a].side,
                        std::llround(p.pieces[b].volume_mm3 * 1e6) * p.pieces[b].side});
      return out;
    };
    EXPECT_EQ(touching(est.pieces), touching(real)) << "trial " << i;
    // Every tet with material on a side is in a piece of that side.
    for (uint32_t t = 0; t < tr.c->tets.num_tets(); ++t) {
      if (tr.c->region[t] != tr.region) continue;
      double lo = 0, hi = 0;
      for (uint32_t v : tr.c->tets.tets[t]) lo = std::min(lo, est.side[v]), hi = std::max(hi, est.side[v]);
      EXPECT_EQ(est.plus[t] != tet_edit::kNoPiece, hi > 0) << "tet " << t;
      EXPECT_EQ(est.minus[t] != tet_edit::kNoPiece, lo < 0) << "tet " << t;
    }
  }
  // The clipped measure of a simplex: a cube's corner tet at the plane
  // x + y + z = 1/2 keeps 1/8 of its volume below; a triangle cut at half
  // height keeps a quarter above.
  const double s4[4] = {-0.5, 0.5, 0.5, 0.5};
  EXPECT_NEAR(tet_edit::fraction_above(s4, 4), 1 - 0.125, 1e-15);
  const double s3[3] = {1, -1, -1};
  EXPECT_NEAR(tet_edit::fraction_above(s3, 3), 0.25, 1e-15);
  const double s22[4] = {1, 1, -1, -1};  // symmetric: half
  EXPECT_NEAR(tet_edit::fraction_above(s22, 4), 0.5, 1e-15);
  // A section's area is the rate at which the clipped volume changes with
  // the plane's offset: checked by a central difference on tets cut 1-3 and 2-2.
  const std::array<Vec3, 4> corners{Vec3{0.1, 0.2, -0.3}, Vec3{1.3, 0.1, 0.2}, Vec3{0.2, 1.1, 0.4},
                                    Vec3{0.4, 0.3, 1.2}};
  for (const Vec3& nrm : {unit({0, 0, 1}), unit({0.3, -0.5, 0.8}), unit({1, 1, 0.1})}) {
    double lo = 1e9, hi = -1e9;
    for (const Vec3& x : corners) lo = std::min(lo, dot(x, nrm)), hi = std::max(hi, dot(x, nrm));
    for (double f : {0.2, 0.45, 0.7}) {
      const double off = lo + f * (hi - lo), h = 1e-6;
      double sd[4], up[4], dn[4];
      for (int k = 0; k < 4; ++k) {
        sd[k] = dot(corners[k], nrm) - off;
        up[k] = sd[k] + h, dn[k] = sd[k] - h;
      }
      TetMesh one;
      one.positions.assign(corners.begin(), corners.end());
      one.tets = {{0, 1, 2, 3}};
      const double vol = std::fabs(tet_volume(one, 0));
      const double rate = vol * (tet_edit::fraction_above(up, 4) - tet_edit::fraction_above(dn, 4)) / (2 * h);
      EXPECT_NEAR(tet_edit::section_area(corners, sd), rate, 1e-6) << f;
    }
  }
}

// A caller making many cuts keeps one boundary index: the cuts must come
// out exactly as with the scan of the records, and the index must still
// describe the records afterwards.
TEST(ExtractTest, PlaneCutsWithABoundaryIndexMatchTheScan) {
  // Region 1 reaches the outer surface (x >= 6), so the cuts split outer faces.
  Case a = box_case(8, 5, 5, {1, 1, 1}, {0, 0, 0}, [](const Vec3& p) { return p[0] > 5 ? 1u : 0u; },
                    {0, 1});
  Case b = a;
  const size_t records_before = a.tets.boundary.size();
  tet_edit::BoundaryIndex index(b.tets);
  const std::vector<tet_edit::Plane> planes{{{6.3, 2.2, 2.4}, unit({1, 0.31, -0.17})},
                                          {{6.9, 2.6, 2.5}, unit({0.2, 1, 0.45})},
                                          {{7.1, 2.5, 3.1}, unit({-0.3, 0.1, 1})}};
  Context ctx;
  for (const tet_edit::Plane& plane : planes) {
    auto x = tet_edit::cut_region(a.tets, a.region, 1, plane, 1e-12, ctx);
    ASSERT_TRUE(x.ok()) << x.error().to_string();
    std::vector<uint32_t> mine;
    for (uint32_t t = 0; t < b.tets.num_tets(); ++t)
      if (b.region[t] == 1) mine.push_back(t);
    auto y = tet_edit::cut_region(b.tets, b.region, 1, plane, 1e-12, ctx, &mine, &index);
    ASSERT_TRUE(y.ok()) << y.error().to_string();
    EXPECT_GT(y->split_edges, 0u);
    EXPECT_EQ(x->split_edges, y->split_edges);
  }
  EXPECT_EQ(a.tets.tets, b.tets.tets);
  EXPECT_EQ(a.tets.neighbors, b.tets.neighbors);
  EXPECT_EQ(a.tets.positions, b.tets.positions);
  {  // the cuts link the neighbours locally: as a rebuild from the tets would
    TetMesh rebuilt = b.tets;
    build_neighbors(rebuilt);
    EXPECT_EQ(rebuilt.neighbors, b.tets.neighbors);
  }
  ASSERT_EQ(a.tets.boundary.size(), b.tets.boundary.size());
  EXPECT_GT(b.tets.boundary.size(), records_before);  // outer faces were split
  for (size_t i = 0; i < a.tets.boundary.size(); ++i) {
    EXPECT_EQ(a.tets.boundary[i].tet, b.tets.boundary[i].tet) << "record " << i;
    EXPECT_EQ(a.tets.boundary[i].local, b.tets.boundary[i].local) << "record " << i;
    EXPECT_EQ(a.tets.boundary[i].input_face, b.tets.boundary[i].input_face) << "record " << i;
  }
  const tet_edit::BoundaryIndex fresh(b.tets);
  for (uint32_t t = 0; t < b.tets.num_tets(); ++t) {
    std::vector<uint32_t> kept, built;
    index.for_each(t, [&](uint32_t r) { kept.push_back(r); });
    fresh.for_each(t, [&](uint32_t r) { built.push_back(r); });
    std::sort(kept.begin(), kept.end());
    EXPECT_EQ(kept, built) << "tet " << t;
  }
  // The part extraction stage 4 uses after its own cuts gives the same parts.
  auto checked = extract_parts(b.tets, b.region, b.region_label, ctx);
  auto trusted = detail::rebuild_parts(b.tets, b.region, b.region_label, ctx);
  ASSERT_TRUE(checked.ok() && trusted.ok());
  ASSERT_EQ(checked->parts.size(), trusted->parts.size());
  for (size_t i = 0; i < checked->parts.size(); ++i) {
    EXPECT_EQ(checked->parts[i].mesh.triangles, trusted->parts[i].mesh.triangles);
    EXPECT_EQ(checked->parts[i].global_vertex, trusted->parts[i].global_vertex);
    EXPECT_EQ(checked->parts[i].face_neighbor, trusted->parts[i].face_neighbor);
  }
}

// A carving attempt that is not kept undoes its cuts from the journal: the
// mesh must come back exactly (every entry and size), whether the cuts split
// outer faces, split tets of other regions or cut tets made by an earlier
// cut of the same attempt; and a second attempt on the restored mesh must
// cut exactly as the first did.
TEST(ExtractTest, AJournalUndoesCutsExactly) {
  Case a = box_case(8, 5, 5, {1, 1, 1}, {0, 0, 0}, [](const Vec3& p) { return p[0] > 5 ? 1u : 0u; },
                    {0, 1});
  a.tets.tet_labels.assign(a.tets.num_tets(), 7);
  const TetMesh before = a.tets;
  const std::vector<tet_edit::Plane> planes{{{6.3, 2.2, 2.4}, unit({1, 0.31, -0.17})},
                                          {{6.9, 2.6, 2.5}, unit({0.2, 1, 0.45})},
                                          {{7.1, 2.5, 3.1}, unit({-0.3, 0.1, 1})}};
  Context ctx;
  tet_edit::CutScratch scratch;
  TetMesh first_attempt;
  for (int attempt = 0; attempt < 2; ++attempt) {
    std::vector<uint32_t> region = a.region;
    tet_edit::BoundaryIndex index(a.tets);
    scratch.journal.begin(a.tets);
    for (const tet_edit::Plane& plane : planes) {
      std::vector<uint32_t> mine;
      for (uint32_t t = 0; t < a.tets.num_tets(); ++t)
        if (region[t] == 1) mine.push_back(t);
      auto cut = tet_edit::cut_region(a.tets, region, 1, plane, 1e-12, ctx, &mine, &index, &scratch);
      ASSERT_TRUE(cut.ok()) << cut.error().to_string();
      EXPECT_GT(cut->split_edges, 0u);
    }
    ASSERT_GT(a.tets.num_tets(), before.num_tets());
    ASSERT_GT(a.tets.boundary.size(), before.boundary.size());
    TetMesh rebuilt = a.tets;
    build_neighbors(rebuilt);
    EXPECT_EQ(rebuilt.neighbors, a.tets.neighbors);
    if (attempt == 0) {
      first_attempt = a.tets;
    } else {
      EXPECT_EQ(a.tets.tets, first_attempt.tets);
      EXPECT_EQ(a.tets.neighbors, first_attempt.neighbors);
    }
    scratch.journal.restore(a.tets);
    EXPECT_FALSE(scratch.journal.active);
    EXPECT_EQ(a.tets.positions, before.positions);
    EXPECT_EQ(a.tets.tets, before.tets);
    EXPECT_EQ(a.tets.neighbors, before.neighbors);
    EXPECT_EQ(a.tets.tet_labels, before.tet_labels);
    ASSERT_EQ(a.tets.boundary.size(), before.boundary.size());
    for (size_t i = 0; i < before.boundary.size(); ++i) {
      EXPECT_EQ(a.tets.boundary[i].tet, before.boundary[i].tet) << "record " << i;
      EXPECT_EQ(a.tets.boundary[i].local, before.boundary[i].local) << "record " << i;
    }
  }
  // Not active: cuts log nothing.
  auto cut = tet_edit::cut_region(a.tets, a.region, 1, planes[0], 1e-12, ctx, nullptr, nullptr, &scratch);
  ASSERT_TRUE(cut.ok());
  EXPECT_TRUE(scratch.journal.tets_before.empty() && scratch.journal.neighbors_before.empty());
}

// ---------------------------------------------------------------- refine_extraction

// ---------------------------------------------------------------- carving

// A 6^3 box; region 1 is the top layer with a column hanging from it
// ((2,2,3) and (2,2,4)) and a foot on the column at `foot`; region 0, the
// rest, must leave downwards. The cube of region 0 above the foot, between
// it and the top layer, locks it; every wall of the column is vertical
// (sliding contact). Carving under the locking tets of region 1 gives that
// cube to region 1 and tilts the walls.
Case column_with_foot(std::array<int, 3> foot) {
  return box_case(6, 6, 6, {1, 1, 1}, {0, 0, 0}, [foot](const Vec3& p) {
    const int i = static_cast<int>(std::floor(p[0])), j = static_cast<int>(std::floor(p[1])),
              k = static_cast<int>(std::floor(p[2]));
    if (k == 5 || (i == 2 && j == 2 && k >= 3) || (i == foot[0] && j == foot[1] && k == foot[2]))
      return 1u;
    return 0u;
  }, {0, 1});
}

// The tets of region 1 across a face of region 0 that does not clear d by 2ε.
std::vector<extract::CarveSource> locking_sources(const Case& c, const Vec3& d) {
  std::set<uint32_t> tets;
  for (uint32_t t = 0; t < c.tets.num_tets(); ++t) {
    if (c.region[t] != 0) continue;
    for (int f = 0; f < 4; ++f) {
      const int32_t nb = c.tets.neighbors[t][f];
      if (nb < 0 || c.region[static_cast<size_t>(nb)] != 1) continue;
      const auto& tt = c.tets.tets[t];
      const Vec3 &a = c.tets.positions[tt[kTetFace[f][0]]], &b = c.tets.positions[tt[kTetFace[f][1]]],
                 &e = c.tets.positions[tt[kTetFace[f][2]]];
      const Vec3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v{e[0] - a[0], e[1] - a[1], e[2] - a[2]};
      const Vec3 n = unit({u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]});
      if (-dot(d, n) < 2e-3) tets.insert(static_cast<uint32_t>(nb));
    }
  }
  std::vector<extract::CarveSource> out;
  for (uint32_t t : tets) {
    extract::CarveSource s;
    for (int k = 0; k < 4; ++k) s.corners[k] = c.tets.positions[c.tets.tets[t][k]];
    s.region = 1;
    s.tet = t;
    out.push_back(s);
  }
  return out;
}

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
    const K::Ray_3 ray(pt(x), pt({x[0] + d[0], x[1] + d[1], x[2] + d[2]}));
    for (const auto& [tri, g] : faces) {
      if (g[0] == v || g[1] == v || g[2] == v) continue;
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
  size_t with_hits = 0, without = 0;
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
        EXPECT_EQ(h.forward_hits, forward) << name << ", part " << p << " along " << d[0] << " "
                                           << d[1] << " " << d[2];
        EXPECT_EQ(h.backward_hits, backward) << name << ", part " << p << " along " << d[0] << " "
                                             << d[1] << " " << d[2];
        (forward + backward > 0 ? with_hits : without) += 1;
      }
    }
  }
  // Both kinds of answer were checked.
  EXPECT_GT(with_hits, 20u);
  EXPECT_GT(without, 5u);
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

TEST(ExtractTest, HalvesAreNotSplitAndLeaveAwayFromEachOther) {
  struct Rule {
    const char* name;
    std::function<uint32_t(const Vec3&)> f;
    bool by_cube;
    Vec3 gradient;  // from region 0 towards region 1
  };
  std::vector<Rule> rules{
      {"axis plane", [](const Vec3& p) { return p[2] < 3 ? 0u : 1u; }, true, {0, 0, 1}},
      {"oblique staircase", [](const Vec3& p) { return p[0] + 0.4 * p[1] - 0.3 * p[2] < 2 ? 0u : 1u; }, true, {1, 0.4, -0.3}},
      {"oblique Kuhn plane", [](const Vec3& p) { return p[0] - p[2] < 0 ? 0u : 1u; }, false, {1, 0, -1}},
  };
  for (const Rule& r : rules) {
    SCOPED_TRACE(r.name);
    Case c = box_case(6, 5, 7, {1, 1, 1}, {0, 0, 0}, r.f, {0, 1}, r.by_cube);
    ExtractionPlan plan = run(c);
    EXPECT_TRUE(plan.verified) << plan.message;
    EXPECT_TRUE(plan.splits.empty());
    EXPECT_EQ(c.parts.parts.size(), 2u);
    expect_plan_holds(c.parts, plan, 0.25);
    expect_valid(c);
    // The first part off moves away from the other.
    const uint32_t first = plan.extraction_order[0];
    const double s = dot(plan.parts[first].direction, unit(r.gradient));
    EXPECT_GT(first == 0 ? -s : s, 0.2) << "direction " << plan.parts[first].direction[0] << ","
                                        << plan.parts[first].direction[1] << ","
                                        << plan.parts[first].direction[2];
  }
}

TEST(ExtractTest, KuhnPlaneHalfLeavesAlongThePlaneNormal) {
  Case c = box_case(6, 5, 7, {1, 1, 1}, {0, 0, 0},
                    [](const Vec3& p) { return p[0] - p[2] < 0 ? 0u : 1u; }, {0, 1}, false);
  ExtractionPlan plan = run(c);
  ASSERT_TRUE(plan.verified);
  const uint32_t first = plan.extraction_order[0];
  const Vec3 n = unit({1, 0, -1});  // out of region 0
  EXPECT_NEAR(dot(plan.parts[first].direction, first == 0 ? n : Vec3{-n[0], -n[1], -n[2]}), -1, 1e-9);
  EXPECT_NEAR(plan.parts[first].clearance, 1, 1e-9);
}

TEST(ExtractTest, ThreeSlabsComeOffFromTheOutside) {
  Case c = box_case(5, 6, 9, {1, 1, 1}, {0, 0, 0},
                    [](const Vec3& p) { return p[2] < 3 ? 0u : (p[2] < 6 ? 1u : 2u); }, {0, 1, 0});
  ExtractionPlan plan = run(c);
  EXPECT_TRUE(plan.verified) << plan.message;
  EXPECT_TRUE(plan.splits.empty());
  expect_plan_holds(c.parts, plan, 0.25);
  EXPECT_NE(plan.extraction_order[0], 1u) << "the middle slab is held from above and below";
}

TEST(ExtractTest, LockedRingIsSplitAndThenVerifies) {
  Case c = ring_on_bar();
  ASSERT_EQ(c.parts.parts.size(), 2u);
  const double total = c.parts.parts[0].volume_mm3 + c.parts.parts[1].volume_mm3;
  const double ring_volume = c.parts.parts[1].volume_mm3;
  // Locked before: neither along the axis nor across it.
  for (Vec3 d : {Vec3{0, 0, 1}, Vec3{0, 0, -1}, Vec3{1, 0, 0}, Vec3{0.7, 0.7, 0}, Vec3{0, 0.3, 1}}) {
    EXPECT_FALSE(check_extractable(c.parts, 1, d, {0}).ok());
    EXPECT_FALSE(check_extractable(c.parts, 0, d, {1}).ok());
  }
  ExtractionPlan plan = run(c);
  EXPECT_TRUE(plan.verified) << plan.message;
  ASSERT_GE(plan.splits.size(), 1u);
  for (const SplitRecord& s : plan.splits) {
    std::printf("[ split ] part %u: trial %d, normal (%.3f %.3f %.3f), o_i (%.3f %.3f %.3f), "
                "%zu pieces, %zu edges cut, %zu tets added\n",
                s.part, s.plane_trial, s.normal[0], s.normal[1], s.normal[2],
                s.blocked_direction[0], s.blocked_direction[1], s.blocked_direction[2],
                s.pieces.size(), s.split_edges, s.new_tets);
    EXPECT_EQ(s.label, 1u) << "only the ring needs cutting";
    EXPECT_GE(s.pieces.size(), 2u);
    EXPECT_NEAR(dot(s.normal, s.blocked_direction), 0, 1e-9) << "the plane contains o_i";
    for (uint32_t piece : s.pieces) EXPECT_EQ(c.parts.parts[piece].label, 1u);
  }
  expect_valid(c);
  double sum = 0, ring_sum = 0;
  for (const Part& p : c.parts.parts) {
    sum += p.volume_mm3;
    if (p.label == 1) ring_sum += p.volume_mm3;
  }
  EXPECT_NEAR(sum, total, 1e-9 * total);
  EXPECT_NEAR(ring_sum, ring_volume, 1e-9 * total);
  EXPECT_EQ(c.parts.parts[0].label, 0u);
  expect_plan_holds(c.parts, plan, 0.2);
  // The bar with its blocks goes last: it is what the ring pieces leave.
  EXPECT_EQ(plan.assembly_order[0], 0u);
}

// Two halves of a box, and a hook: the upper part reaches down through the
// lower one (a column) and under one of its cubes (a foot), so neither can
// leave in one piece. The hook is interior (no outer face): moving its tets
// across the interface frees the parts without a split.
TEST(ExtractTest, PeelingRemovesAnInteriorHook) {
  auto rule = [](const Vec3& p) {
    const int i = static_cast<int>(std::floor(p[0])), j = static_cast<int>(std::floor(p[1])),
              k = static_cast<int>(std::floor(p[2]));
    if (k >= 3) return 1u;
    if (j == 2 && ((i == 3 && k >= 1) || (i == 2 && k == 1))) return 1u;  // column and foot
    return 0u;
  };
  Case c = box_case(6, 6, 6, {1, 1, 1}, {0, 0, 0}, rule, {0, 1});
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
  Case d = box_case(6, 6, 6, {1, 1, 1}, {0, 0, 0}, rule, {0, 1});
  ExtractionPlan split_plan = run(d, no_peel);
  EXPECT_FALSE(split_plan.splits.empty()) << "without peeling only a split helps";
}

// A voxel ball in a box: every piece of the box keeps cavity walls parallel
// to any direction it could leave in, so the strict local filter (ε > 0)
// cannot pass; the plan must say so, not claim success.
TEST(ExtractTest, BallInVoxelBoxIsReportedHonestly) {
  Case c = box_case(8, 8, 8, {1, 1, 1}, {0, 0, 0},
                    [&](const Vec3& p) { return ball_in_box(p, 1, 0); }, {0, 1});
  ExtractOptions opt;
  opt.max_splits = 4;
  ExtractionPlan plan = run(c, opt);
  expect_valid(c);
  expect_plan_holds(c.parts, plan, 0);
  std::printf("[ ball in box ] verified %d, %zu splits, %zu parts, unextractable %zu\n",
              plan.verified ? 1 : 0, plan.splits.size(), c.parts.parts.size(),
              plan.unextractable.size());
  EXPECT_GE(plan.splits.size(), 1u) << "the closed box must be opened";
  for (const SplitRecord& s : plan.splits) EXPECT_EQ(s.label, 0u) << "the ball itself is never cut first";
}

TEST(ExtractTest, NoSplitsAllowedReportsTheLockedPart) {
  Case c = ring_on_bar();
  ExtractOptions opt;
  opt.max_splits = 0;
  ExtractionPlan plan = run(c, opt);
  EXPECT_FALSE(plan.verified);
  EXPECT_TRUE(plan.splits.empty());
  ASSERT_FALSE(plan.unextractable.empty());
  EXPECT_EQ(plan.unextractable[0], 1u) << "the ring, outermost, is the one given up";
  EXPECT_NE(plan.parts[1].problem.find("max_splits"), std::string::npos) << plan.parts[1].problem;
  EXPECT_NE(plan.message.find("unextractable"), std::string::npos);
  expect_plan_holds(c.parts, plan, 0);
}

// A part smaller than two printable pieces is not cut at all: no trial plane
// is tried, and the plan says why the part stays locked.
TEST(ExtractTest, TooSmallToSplitIsReportedWithoutTrials) {
  Case c = ring_on_bar();
  ExtractOptions opt;  // two pieces of either part would need more than the whole
  opt.min_piece_volume_mm3 = c.parts.parts[0].volume_mm3 + c.parts.parts[1].volume_mm3;
  ExtractionPlan plan = run(c, opt);
  EXPECT_FALSE(plan.verified);
  EXPECT_TRUE(plan.splits.empty());
  ASSERT_FALSE(plan.unextractable.empty());
  for (uint32_t p : plan.unextractable)
    EXPECT_NE(plan.parts[p].problem.find("below two printable pieces"), std::string::npos)
        << plan.parts[p].problem;
  EXPECT_EQ(c.parts.parts.size(), 2u);
  expect_valid(c);
  expect_plan_holds(c.parts, plan, 0);
}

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

TEST(ExtractTest, BadInputAndCancellation) {
  Case c = ring_on_bar();
  Context ctx;
  {
    std::vector<uint32_t> short_region(3, 0);
    Case d = c;
    auto r = refine_extraction(d.tets, short_region, d.region_label, d.parts, {}, ctx);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidOption);
  }
  {
    Case d = c;
    d.parts.positions.pop_back();
    auto r = refine_extraction(d.tets, d.region, d.region_label, d.parts, {}, ctx);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidOption);
  }
  {
    Case d = c;
    ExtractOptions bad;
    bad.min_clearance = -1;
    auto r = refine_extraction(d.tets, d.region, d.region_label, d.parts, bad, ctx);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidOption);
  }
  for (double v : {0.0, -0.5, std::nan("")}) {
    Case d = c;
    ExtractOptions bad;
    bad.carve_max_new_tets = v;
    auto r = refine_extraction(d.tets, d.region, d.region_label, d.parts, bad, ctx);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().message.find("carve_max_new_tets"), std::string::npos) << r.error().message;
  }
  {
    Case d = c;
    Context cancelled;
    cancelled.cancel();
    auto r = refine_extraction(d.tets, d.region, d.region_label, d.parts, {}, cancelled);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, ErrorCode::kCancelled);
  }
}

}  // namespace
}  // namespace volseg

namespace volseg {
namespace {

// Timings go to the test log (per 100k tets); the plan must still verify.
TEST(ExtractTest, TimingRingOnBarFine) {
  const int k = 4;  // 215,040 tets
  auto t0 = std::chrono::steady_clock::now();
  Case c = ring_on_bar(k);
  auto t1 = std::chrono::steady_clock::now();
  const size_t tets_before = c.tets.num_tets();
  ExtractionPlan plan = run(c);
  auto t2 = std::chrono::steady_clock::now();
  std::vector<uint32_t> none;
  double check_ms = 0;
  for (size_t i = 0; i < plan.extraction_order.size(); ++i) {
    auto a = std::chrono::steady_clock::now();
    std::vector<uint32_t> after(plan.extraction_order.begin() + static_cast<std::ptrdiff_t>(i) + 1,
                                plan.extraction_order.end());
    const uint32_t p = plan.extraction_order[i];
    EXPECT_TRUE(check_extractable(c.parts, p, plan.parts[p].direction, after).ok());
    check_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count();
  }
  auto ms = [](auto a, auto b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
  const double per100k = 1e5 / static_cast<double>(tets_before);
  std::printf("[ timing ] %zu tets (%zu after cuts), %zu parts, %zu splits: build %.0f ms, "
              "refine_extraction %.0f ms (%.0f ms per 100k tets), independent re-check %.0f ms "
              "(%.0f ms per 100k tets)\n",
              tets_before, c.tets.num_tets(), c.parts.parts.size(), plan.splits.size(), ms(t0, t1),
              ms(t1, t2), ms(t1, t2) * per100k, check_ms, check_ms * per100k);
  ::testing::Test::RecordProperty("refine_extraction_ms", static_cast<int>(ms(t1, t2)));
  EXPECT_TRUE(plan.verified) << plan.message;
  EXPECT_GE(plan.splits.size(), 1u);
  expect_valid(c);
}

}  // namespace
}  // namespace volseg

#include "volseg/discretize.h"
#include "volseg/fixtures.h"
#include "volseg/partition.h"
#include "volseg/regions.h"

namespace volseg {
namespace {

// A fixture through the pipeline's stages 1-2 and extract_parts.
Case pipeline_case(const AttributedMesh& input, uint64_t target_tets) {
  Case c;
  Context ctx;
  DiscretizeOptions dopt;
  dopt.target_tets = target_tets;
  auto d = discretize(input.mesh, dopt, ctx);
  EXPECT_TRUE(d.ok()) << d.error().to_string();
  if (!d.ok()) return c;
  c.tets = std::move(d->tets);
  auto regions = find_regions(input.mesh);
  EXPECT_TRUE(regions.ok()) << regions.error().to_string();
  if (!regions.ok()) return c;
  auto part = partition(c.tets, input, *regions, PartitionOptions{}, ctx);
  EXPECT_TRUE(part.ok()) << part.error().to_string();
  if (!part.ok()) return c;
  c.region = std::move(part->tet_region);
  for (const Region& r : regions->regions) c.region_label.push_back(r.label);
  c.input = input.mesh;
  finish(c);
  return c;
}

struct FixtureCase {
  const char* name;
  std::function<AttributedMesh()> make;
  bool must_verify_unsplit;  // false: only an honest report is required
};

class ExtractFixtures : public ::testing::TestWithParam<int> {};

// Measured on the partition as it comes from stage 2, before smoothing:
// cube_six_colors' tet-face interfaces interlock at tet scale on about 10 %
// of their area and peeling frees none of its parts, so it is only required to
// report honestly (docs/method-extraction.md). The dumbbell's ring region gets
// the bar's whole cross-section (flat disk interfaces), so it is not locked.
FixtureCase fixture_case(int i) {
  switch (i) {
    case 0: return {"sphere_with_cap", [] { return fixtures::sphere_with_cap(25, 3, 10); }, true};
    case 1: return {"cube_six_colors", [] { return fixtures::cube_six_colors(20, 4); }, false};
    case 2: return {"torus_two_bands", [] { return fixtures::torus_two_bands(20, 7, 48, 16, 0.7); }, true};
    default: return {"dumbbell_with_ring", [] { return fixtures::dumbbell_with_ring(12, 5, 25, 6, 32, 80); }, true};
  }
}

TEST_P(ExtractFixtures, PipelineFixture) {
  const FixtureCase fc = fixture_case(GetParam());
  SCOPED_TRACE(fc.name);
  Case c = pipeline_case(fc.make(), 20'000);
  ASSERT_FALSE(c.parts.parts.empty());
  const size_t parts_before = c.parts.parts.size();
  const size_t tets_before = c.tets.num_tets();
  extract::SurroundGraph g = extract::build_surround_graph(c.parts, 0.05);
  for (const auto& ic : g.interfaces)
    std::printf("[ surround ] %s: interface %u-%u normalized %.3f\n", fc.name, ic.a, ic.b, ic.normalized);
  ExtractOptions opt;
  if (!fc.must_verify_unsplit) opt.max_splits = 4;  // keeps the honest-report case short
  auto t0 = std::chrono::steady_clock::now();
  ExtractionPlan plan = run(c, opt);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::printf("[ fixture ] %s: %zu tets, %zu -> %zu parts, %zu splits, %zu parts peeled (%zu tets), "
              "verified %d, %.0f ms (%.0f ms per 100k tets)\n",
              fc.name, tets_before, parts_before, c.parts.parts.size(), plan.splits.size(),
              plan.peeled_parts, plan.peeled_tets, plan.verified ? 1 : 0, ms,
              ms * 1e5 / static_cast<double>(tets_before));
  if (fc.must_verify_unsplit) {
    EXPECT_TRUE(plan.verified) << plan.message;
    EXPECT_TRUE(plan.splits.empty());
    EXPECT_EQ(c.parts.parts.size(), parts_before);
  } else if (!plan.verified) {
    EXPECT_FALSE(plan.unextractable.empty());
  }
  expect_valid(c);
  for (const SplitRecord& s : plan.splits)
    for (uint32_t piece : s.pieces) EXPECT_EQ(c.parts.parts[piece].label, s.label);
  expect_plan_holds(c.parts, plan, bounding_box(c.parts.positions).diagonal() / 60);
}

INSTANTIATE_TEST_SUITE_P(Fixtures, ExtractFixtures, ::testing::Range(0, 4));

}  // namespace
}  // namespace volseg
