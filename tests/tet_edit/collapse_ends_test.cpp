// The collapse step's last pass (tet_edit/collapse_ends.cpp): a short edge
// that neither of its ends may collapse onto the other goes with one end
// collapsed onto another neighbour, under every rule, so the tets stay
// positive, the outer surface the input's (each outer face in its input
// triangle's plane) and the parts valid; one whose blocking tets go flat
// because the survivor's neighbour on its input line is in the way goes once
// that neighbour is collapsed onto it (clear_way).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include "stage4_cases.h"
#include "tet_edit/collapse.h"
#include "tet_edit/slanted_collapse.h"

namespace volseg {
namespace {

using namespace test;  // NOLINT: the shared cases

constexpr int kEdge[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};

Vec3 cross(const Vec3& u, const Vec3& v) {
  return {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
}

size_t edges_below(const TetMesh& m, double len) {
  std::set<std::pair<uint32_t, uint32_t>> out;
  for (const auto& t : m.tets)
    for (const auto& e : kEdge) {
      const Vec3 &x = m.positions[t[e[0]]], &y = m.positions[t[e[1]]];
      if (test::norm({x[0] - y[0], x[1] - y[1], x[2] - y[2]}) < len) out.insert(std::minmax(t[e[0]], t[e[1]]));
    }
  return out.size();
}

// Each outer face's corners in its input triangle's plane, to 1e-12 mm.
void expect_outer_on_input(const Case& c) {
  for (const BoundaryFace& bf : c.tets.boundary) {
    const Tri& tri = c.input.triangles[bf.input_face];
    const Vec3 &a = c.input.positions[tri[0]], &b = c.input.positions[tri[1]], &d = c.input.positions[tri[2]];
    const Vec3 n = test::unit(cross({b[0] - a[0], b[1] - a[1], b[2] - a[2]}, {d[0] - a[0], d[1] - a[1], d[2] - a[2]}));
    for (int k = 0; k < 3; ++k) {
      const Vec3& x = c.tets.positions[c.tets.tets[bf.tet][kTetFace[bf.local][k]]];
      EXPECT_NEAR(test::dot(n, {x[0] - a[0], x[1] - a[1], x[2] - a[2]}), 0, 1e-12);
    }
  }
}

struct Left {
  size_t short_edges = 0, away = 0, invalid = 0;
};

Left run(bool ends_elsewhere) {
  Left out;
  tet_edit::CollapseOptions co;  // the defaults: 2 µm, 1°, flips
  co.ends_elsewhere = ends_elsewhere;
  out.invalid = collapse_slanted_cases(co, [&](const tet_edit::CollapseResult& r, const Case& c) {
    out.short_edges += edges_below(c.tets, co.min_edge_mm);
    out.away += r.collapsed_away;
    expect_outer_on_input(c);
  });
  return out;
}

TEST(TetEditCollapseEnds, ShortEdgesLeftGoWithAnEndCollapsedElsewhere) {
  const Left off = run(false), on = run(true);
  std::printf("[ measure ] edges below 2 um left: %zu without the pass, %zu with (%zu went with an end moved)\n",
              off.short_edges, on.short_edges, on.away);
  EXPECT_EQ(off.away, 0u);
  EXPECT_GT(on.away, 0u);
  EXPECT_LT(on.short_edges, off.short_edges);
  EXPECT_EQ(on.invalid, 0u);
}

// A pyramid over a triangulated polygon of the plane z = 0 (µm, in mm), its
// apex p above: each triangle coned to p is a tet, each boundary face's
// input triangle is its plane (one per side, the base one more), all of one
// label. b = (0, 0) is a corner of the polygon, a the point 0.3 µm from it on
// the side b-e, and c, d on the side b-d, 3 and 6 µm from it: an exact cut
// that passed 0.1 µm off an input corner (fandisk-300k's carving with the
// level set, session 27). The base triangles at a are (b, a, c), (a, d, c),
// (a, g, d) and (a, e, g), g = (6, 1) inside.
struct CornerCut {
  TetMesh tets;
  std::vector<uint32_t> region;
  std::vector<Vec3> planes;  // each input triangle's unit normal
  enum : uint32_t { b, a, e, q, d, c, g, p };
};

// The unit normal of outer face bf.
Vec3 face_normal(const TetMesh& m, const BoundaryFace& bf) {
  const auto& v = m.tets[bf.tet];
  const Vec3 &x = m.positions[v[kTetFace[bf.local][0]]], &y = m.positions[v[kTetFace[bf.local][1]]],
             &z = m.positions[v[kTetFace[bf.local][2]]];
  return test::unit(cross({y[0] - x[0], y[1] - x[1], y[2] - x[2]}, {z[0] - x[0], z[1] - x[1], z[2] - x[2]}));
}

CornerCut corner_cut() {
  CornerCut k;
  const double um = 1e-3;
  k.tets.positions = {{0, 0, 0}, {0.3 * um, 0, 0}, {10 * um, 0, 0}, {10 * um, 10 * um, 0},
                      {0, 6 * um, 0}, {0, 3 * um, 0}, {6 * um, 1 * um, 0}, {4 * um, 4 * um, 8 * um}};
  using C = CornerCut;
  const std::array<uint32_t, 3> base[] = {{C::b, C::a, C::c}, {C::a, C::d, C::c}, {C::a, C::g, C::d},
                                          {C::a, C::e, C::g}, {C::e, C::q, C::g}, {C::g, C::q, C::d}};
  for (const auto& t : base) k.tets.tets.push_back({t[0], t[1], t[2], C::p});  // base counter-clockwise, p above
  k.tets.tet_labels.assign(k.tets.tets.size(), 0);
  k.region.assign(k.tets.tets.size(), 0);
  build_neighbors(k.tets);
  for (uint32_t t = 0; t < k.tets.tets.size(); ++t)
    for (uint8_t f = 0; f < 4; ++f) {
      if (k.tets.neighbors[t][f] >= 0) continue;
      BoundaryFace bf{t, f, 0, 0};
      const Vec3 n = face_normal(k.tets, bf);
      while (bf.input_face < k.planes.size() && test::dot(k.planes[bf.input_face], n) < 1 - 1e-12) ++bf.input_face;
      if (bf.input_face == k.planes.size()) k.planes.push_back(n);
      k.tets.boundary.push_back(bf);
    }
  return k;
}

// a onto b would flatten (a, d, c, p): b, c, d are on one line. b, a corner
// of three planes, cannot move; a, on the side b-e, moves only along it, and
// onto e would turn (a, g, d, p) over (e is past where the line d-g meets
// that side); no flip is possible (every edge of that tet is on the outer
// surface). c onto b first (along its side, 3 µm: not a short edge) clears
// the way: the edge goes, the pyramid keeps its shape.
TEST(TetEditCollapseEnds, AShortEdgeAtACornerGoesOnceTheCornersNeighbourOnItsLineIsThere) {
  CornerCut k = corner_cut();
  for (size_t t = 0; t < k.tets.tets.size(); ++t) ASSERT_GT(tet_volume(k.tets, t), 0) << "tet " << t;
  const double volume = total_volume(k.tets);
  ASSERT_EQ(k.tets.boundary.size(), 12u);  // 6 base faces, 6 sides
  tet_edit::CollapseOptions co;  // 2 µm, flips, ends elsewhere
  co.min_angle_deg = 0;          // the sides at a are needles: not this pass's business
  Context ctx;
  auto r = tet_edit::collapse_short_edges(k.tets, k.region, co, ctx);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_EQ(edges_below(k.tets, co.min_edge_mm), 0u);
  EXPECT_EQ(r->refused, 0u);
  EXPECT_EQ(r->collapsed_away, 1u);
  EXPECT_EQ(k.tets.tets.size(), 4u);  // (b, d, g), (b, g, e), (e, q, g), (g, q, d) coned
  for (size_t t = 0; t < k.tets.tets.size(); ++t) EXPECT_GT(tet_volume(k.tets, t), 0) << "tet " << t;
  EXPECT_NEAR(total_volume(k.tets), volume, 1e-12 * volume);
  EXPECT_EQ(k.tets.boundary.size(), 8u);  // 4 base faces, the 4 sides left
  for (const BoundaryFace& bf : k.tets.boundary)
    EXPECT_GT(test::dot(face_normal(k.tets, bf), k.planes[bf.input_face]), 1 - 1e-12) << "outer face of tet " << bf.tet;
}

}  // namespace
}  // namespace volseg
