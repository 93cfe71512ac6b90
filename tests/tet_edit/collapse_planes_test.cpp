// The collapse's outer rule inside a flat patch (tet_edit/collapse_planes.cpp):
// where an interface crosses the outer surface a few µm from a vertex of a
// flat patch that the input triangulated finely (every grid face its own
// input triangle), the cut points on two different input edges are joined by
// a short edge that the edge rule alone cannot collapse (each end may move
// only along its own input edge, and onto the vertex the region rule says no).
// Inside one plane of one label either end may move, so the needles go, and
// the outer surface stays the input's: every outer face in its input plane,
// each plane's area the same, every input triangle still covered.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>

#include "detail/rebuild_parts.h"
#include "stage4_cases.h"
#include "tet_edit/collapse.h"
#include "tet_edit/plane_cut.h"

namespace volseg {
namespace {

using namespace test;  // NOLINT: the shared cases

Vec3 minus(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 cross3(const Vec3& u, const Vec3& v) {
  return {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
}

double least_angle_deg(const Vec3& a, const Vec3& b, const Vec3& c) {
  const std::array<Vec3, 3> p{a, b, c};
  double least = 180;
  for (int k = 0; k < 3; ++k) {
    const Vec3 u = minus(p[(k + 1) % 3], p[k]), w = minus(p[(k + 2) % 3], p[k]);
    least = std::min(least, std::atan2(norm(cross3(u, w)), dot(u, w)) * 180 / M_PI);
  }
  return least;
}

// Outer faces of the parts below 1°, and edges below 1 µm of any part face.
struct Figures {
  size_t outer_below_1deg = 0, below_1deg = 0, edges_below_1um = 0;
};
Figures figures(const PartSet& ps) {
  Figures f;
  for (const Part& p : ps.parts)
    for (size_t i = 0; i < p.mesh.triangles.size(); ++i) {
      const Tri& t = p.mesh.triangles[i];
      const Vec3 &a = p.mesh.positions[t[0]], &b = p.mesh.positions[t[1]], &c = p.mesh.positions[t[2]];
      if (least_angle_deg(a, b, c) < 1) ++f.below_1deg, f.outer_below_1deg += p.face_neighbor[i] < 0;
      for (const auto& [u, v] : {std::pair{a, b}, std::pair{b, c}, std::pair{c, a}})
        if (norm(minus(u, v)) < 1e-3) ++f.edges_below_1um;
    }
  return f;
}

// The outer faces' area on each side of the box (by the plane of its input
// triangle: side = axis * 2 + max end).
std::map<int, double> area_by_side(const Case& c) {
  std::map<int, double> out;
  for (const BoundaryFace& bf : c.tets.boundary) {
    const auto& t = c.tets.tets[bf.tet];
    const Vec3 &a = c.tets.positions[t[kTetFace[bf.local][0]]], &b = c.tets.positions[t[kTetFace[bf.local][1]]],
               &d = c.tets.positions[t[kTetFace[bf.local][2]]];
    const Vec3 n = cross3(minus(b, a), minus(d, a));
    int axis = 0;
    for (int k = 1; k < 3; ++k)
      if (std::fabs(n[k]) > std::fabs(n[axis])) axis = k;
    out[2 * axis + (n[axis] > 0)] += norm(n) / 2;
  }
  return out;
}

// A 4×4×4 box of one label, two regions (x < 2 and the rest), every outer
// grid face its own input triangle. Region 0 is cut by a slanted plane 3 µm
// off the top vertex (1, 2, 4), and its tets on the plane's far side become a
// third region of the same label: an interface that meets the top a few µm
// from that vertex, across four of its input edges.
Case crossed_near_a_top_vertex() {
  Case c = box_case(4, 4, 4, {1, 1, 1}, {0, 0, 0}, [](const Vec3& p) { return p[0] < 2 ? 0u : 1u; },
                    {0, 1});
  Context ctx;
  const Vec3 n = unit({0.8, 0.5, 0.3});
  const double off = 3e-3;
  const tet_edit::Plane plane{{1 + off * n[0], 2 + off * n[1], 4 + off * n[2]}, n};
  auto cut = tet_edit::cut_region(c.tets, c.region, 0, plane, 1e-12, ctx);
  EXPECT_TRUE(cut.ok()) << cut.error().to_string();
  if (!cut.ok()) return c;
  for (size_t t = 0; t < c.tets.num_tets(); ++t)
    if (c.region[t] == 0 && tet_edit::tet_side(c.tets, cut->side, t) > 0) c.region[t] = 2;
  c.region_label = {0, 1, 0};
  for (BoundaryFace& bf : c.tets.boundary) bf.label = c.region_label[c.region[bf.tet]];
  for (const BoundaryFace& bf : c.tets.boundary) c.input.face_labels[bf.input_face] = bf.label;
  finish(c);
  return c;
}

TEST(TetEditCollapsePlanes, NeedlesWhereAnInterfaceCrossesAFinelyTriangulatedPlaneGo) {
  Case c = crossed_near_a_top_vertex();
  ASSERT_EQ(c.parts.parts.size(), 3u);
  const Figures before = figures(c.parts);
  const std::map<int, double> area0 = area_by_side(c);
  double volume0 = 0;
  for (const Part& p : c.parts.parts) volume0 += p.volume_mm3;
  std::printf("[ measure ] after the cut: %zu part faces below 1 deg (%zu outer), %zu edges below 1 um\n",
              before.below_1deg, before.outer_below_1deg, before.edges_below_1um);
  ASSERT_GT(before.outer_below_1deg, 0u);  // the case has what the rule is for

  Context ctx;
  tet_edit::CollapseOptions co;  // as stage 4 runs it
  co.min_edge_rel = 0.025;
  auto r = tet_edit::collapse_short_edges(c.tets, c.region, co, ctx);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  auto parts = detail::rebuild_parts(c.tets, c.region, c.region_label, ctx);
  ASSERT_TRUE(parts.ok()) << parts.error().to_string();
  c.parts = std::move(*parts);
  const Figures after = figures(c.parts);
  std::printf("[ measure ] after the collapse: %zu below 1 deg (%zu outer), %zu edges below 1 um; %zu collapses\n",
              after.below_1deg, after.outer_below_1deg, after.edges_below_1um, r->collapsed);
  // The edge rule alone leaves 8 below 1° (all 4 outer ones among them); one
  // outer cap is left at the vertex, an input corner that never moves.
  EXPECT_LE(after.below_1deg, 1u);
  EXPECT_LE(after.outer_below_1deg, 1u);
  EXPECT_EQ(after.edges_below_1um, 0u);

  for (size_t t = 0; t < c.tets.num_tets(); ++t) ASSERT_GT(tet_volume(c.tets, t), 0) << "tet " << t;
  for (const BoundaryFace& bf : c.tets.boundary) {  // in its input triangle's plane, exactly
    const Tri& it = c.input.triangles[bf.input_face];
    const Vec3& o = c.input.positions[it[0]];
    const Vec3 n = cross3(minus(c.input.positions[it[1]], o), minus(c.input.positions[it[2]], o));
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(dot(n, minus(c.tets.positions[c.tets.tets[bf.tet][kTetFace[bf.local][k]]], o)), 0);
  }
  const std::map<int, double> area1 = area_by_side(c);
  ASSERT_EQ(area1.size(), area0.size());
  for (const auto& [side, a] : area0) EXPECT_NEAR(area1.at(side), a, 1e-12 * a) << "side " << side;
  expect_valid(c);  // closed, manifold, one label each, every input triangle covered, conforming
  double volume1 = 0;
  for (const Part& p : c.parts.parts) volume1 += p.volume_mm3;
  EXPECT_NEAR(volume1, volume0, 1e-12 * volume0);
  EXPECT_NEAR(volume1, 64, 1e-12 * 64);
}

}  // namespace
}  // namespace volseg
