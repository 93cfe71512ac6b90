// The collapse step (tet_edit/collapse.cpp): short edges left by exact cuts
// go, the tets stay positive, the parts valid and the outer surface the input's.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <set>

#include "detail/rebuild_parts.h"
#include "stage4_cases.h"
#include "tet_edit/collapse.h"
#include "tet_edit/plane_cut.h"
#include "tet_edit/slanted_cuts.h"
#include "volseg/verify.h"

namespace volseg {
namespace {

using namespace test;  // NOLINT: the shared cases

constexpr int kEdge[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};

size_t edges_below(const TetMesh& m, double len) {
  std::set<std::pair<uint32_t, uint32_t>> out;
  for (const auto& t : m.tets)
    for (const auto& e : kEdge) {
      const uint32_t a = std::min(t[e[0]], t[e[1]]), b = std::max(t[e[0]], t[e[1]]);
      if (norm({m.positions[a][0] - m.positions[b][0], m.positions[a][1] - m.positions[b][1],
                m.positions[a][2] - m.positions[b][2]}) < len)
        out.insert({a, b});
    }
  return out.size();
}

// Two regions of a 6×4×4 box (x < 3 and the rest), region 0 cut exactly by
// planes 1e-4 off grid vertices: slivers along the cut, inside, on the
// interface and on the outer surface.
Case sliced_box() {
  Case c = box_case(6, 4, 4, {1, 1, 1}, {0, 0, 0}, [](const Vec3& p) { return p[0] < 3 ? 0u : 1u; },
                    {0, 1});
  Context ctx;
  for (const tet_edit::Plane& plane :
       {tet_edit::Plane{{1.0001, 0, 0}, {1, 0, 0}}, tet_edit::Plane{{0, 2.0001, 0}, unit({0.02, 1, 0.01})},
        tet_edit::Plane{{0, 0, 2.9999}, unit({0.01, 0.03, 1})}}) {
    auto cut = tet_edit::cut_region(c.tets, c.region, 0, plane, 1e-12, ctx);
    EXPECT_TRUE(cut.ok()) << cut.error().to_string();
  }
  finish(c);
  return c;
}

TEST(TetEditCollapse, ShortEdgesGoAndEverythingElseStays) {
  Case c = sliced_box();
  const size_t short_before = edges_below(c.tets, 2e-3);
  ASSERT_GT(short_before, 20u);
  const double volume0 = c.parts.parts[0].volume_mm3 + c.parts.parts[1].volume_mm3;
  // The outer surface as a set of planes: each outer face's plane, by input face.
  std::vector<Vec3> input_normal(c.input.triangles.size());
  for (size_t i = 0; i < c.input.triangles.size(); ++i) {
    const Tri& t = c.input.triangles[i];
    const Vec3 &a = c.input.positions[t[0]], &b = c.input.positions[t[1]], &d = c.input.positions[t[2]];
    const Vec3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v{d[0] - a[0], d[1] - a[1], d[2] - a[2]};
    input_normal[i] = unit({u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]});
  }

  Context ctx;
  tet_edit::CollapseOptions co;
  co.min_edge_mm = 2e-3;
  auto r = tet_edit::collapse_short_edges(c.tets, c.region, co, ctx);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_GT(r->collapsed, 0u);
  EXPECT_GT(r->removed_tets, 0u);
  EXPECT_EQ(c.region.size(), c.tets.num_tets());
  // What is left is only what no allowed collapse could remove.
  EXPECT_LE(edges_below(c.tets, 2e-3), r->refused);
  EXPECT_LT(edges_below(c.tets, 2e-3), short_before / 4);
  for (size_t t = 0; t < c.tets.num_tets(); ++t) ASSERT_GT(tet_volume(c.tets, t), 0) << "tet " << t;
  TetMesh fresh = c.tets;
  build_neighbors(fresh);
  EXPECT_EQ(fresh.neighbors, c.tets.neighbors);

  // Every outer face still lies in its input triangle's plane, and the parts
  // are valid, conforming and of the same total volume.
  for (const BoundaryFace& bf : c.tets.boundary) {
    const auto& tt = c.tets.tets[bf.tet];
    const Vec3& n = input_normal[bf.input_face];
    const Vec3& o = c.input.positions[c.input.triangles[bf.input_face][0]];
    for (int k = 0; k < 3; ++k) {
      const Vec3& x = c.tets.positions[tt[kTetFace[bf.local][k]]];
      EXPECT_NEAR(dot(n, {x[0] - o[0], x[1] - o[1], x[2] - o[2]}), 0, 1e-12);
    }
  }
  auto parts = detail::rebuild_parts(c.tets, c.region, c.region_label, ctx);
  ASSERT_TRUE(parts.ok()) << parts.error().to_string();
  c.parts = std::move(*parts);
  expect_valid(c);
  EXPECT_NEAR(c.parts.parts[0].volume_mm3 + c.parts.parts[1].volume_mm3, volume0, 1e-9 * volume0);
}

// A caller that refuses every interface face it is asked about is not asked
// about the collapses inside the flat interface x = 3 (the tilted cuts'
// slivers on it): they change no normal there, and go; every interface face
// stays in the plane, and the interface's area stays.
TEST(TetEditCollapse, TheCallerCanKeepTheInterfacePlanes) {
  Case c = sliced_box();
  // The interface faces as (sorted corners, unit normal out of region 0), and their area.
  auto interface_faces = [](const Case& k, double* area) {
    std::set<std::array<uint32_t, 3>> keys;
    *area = 0;
    for (const Part& p : k.parts.parts)
      for (size_t f = 0; f < p.mesh.triangles.size(); ++f) {
        if (p.face_neighbor[f] < 0 || p.region != 0) continue;
        std::array<uint32_t, 3> g{};
        for (int i = 0; i < 3; ++i) g[i] = p.global_vertex[p.mesh.triangles[f][i]];
        const auto& t = p.mesh.triangles[f];
        const Vec3 &a = p.mesh.positions[t[0]], &b = p.mesh.positions[t[1]], &d = p.mesh.positions[t[2]];
        const Vec3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v{d[0] - a[0], d[1] - a[1], d[2] - a[2]};
        const Vec3 n{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
        *area += 0.5 * norm(n);
        EXPECT_NEAR(unit(n)[0], 1, 1e-12) << "an interface face out of the plane x = 3";
        for (int i = 0; i < 3; ++i) EXPECT_EQ(p.mesh.positions[t[i]][0], 3.0);
        std::sort(g.begin(), g.end());
        keys.insert(g);
      }
    return keys;
  };
  double area_before = 0, area_after = 0;
  const auto before = interface_faces(c, &area_before);
  const size_t short_before = edges_below(c.tets, 2e-3);
  Context ctx;
  size_t asked = 0;
  auto r = tet_edit::collapse_short_edges(c.tets, c.region, {}, ctx,
                                          [&](uint32_t, uint32_t, const Vec3&) { return ++asked, false; });
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_GT(r->collapsed, 0u);
  EXPECT_EQ(asked, 0u) << "every interface vertex here moves within x = 3: nothing to ask";
  auto parts = detail::rebuild_parts(c.tets, c.region, c.region_label, ctx);
  ASSERT_TRUE(parts.ok());
  c.parts = std::move(*parts);
  expect_valid(c);
  const auto after = interface_faces(c, &area_after);
  EXPECT_NE(after, before) << "the slivers inside the interface go";
  EXPECT_LT(after.size(), before.size());
  EXPECT_NEAR(area_after, area_before, 1e-9 * area_before);
  EXPECT_LT(edges_below(c.tets, 2e-3), short_before);
}

// The least distance of a tet's corner from its opposite face's plane, over its longest edge.
double flatness(const TetMesh& m, size_t t) {
  const auto& q = m.tets[t];
  double h = 1e300, longest = 0;
  for (const auto& e : kEdge) {
    const Vec3 &x = m.positions[q[e[0]]], &y = m.positions[q[e[1]]];
    longest = std::max(longest, test::norm({x[0] - y[0], x[1] - y[1], x[2] - y[2]}));
  }
  for (int k = 0; k < 4; ++k) {
    const Vec3 &o = m.positions[q[kTetFace[k][0]]], &p = m.positions[q[kTetFace[k][1]]],
               &r = m.positions[q[kTetFace[k][2]]], &x = m.positions[q[k]];
    const Vec3 u{p[0] - o[0], p[1] - o[1], p[2] - o[2]}, v{r[0] - o[0], r[1] - o[1], r[2] - o[2]};
    const Vec3 n{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    h = std::min(h, std::fabs(test::dot({x[0] - o[0], x[1] - o[1], x[2] - o[2]}, n)) / test::norm(n));
  }
  return h / longest;
}

// Planes within nanometres of grid vertices, at slants: collapses there can
// put a corner nearly onto its opposite face. Exactly positive is not enough:
// no collapse makes a tet flatter than a millionth of its longest edge (one
// that the cuts made flatter may lose at most half its height in a collapse,
// never below 1e-9 of its longest edge); here the flattest tet after the
// collapses is no flatter than that millionth or than the flattest before.
TEST(TetEditCollapse, NoCollapseMakesAFlatTet) {
  Case c = box_with_slanted_cuts(1e-6);
  ASSERT_FALSE(::testing::Test::HasFailure());
  Context ctx;
  tet_edit::CollapseOptions co;
  co.min_edge_mm = 2e-3;
  auto flattest = [&] {
    double f = 1;
    for (size_t t = 0; t < c.tets.num_tets(); ++t) f = std::min(f, flatness(c.tets, t));
    return f;
  };
  const double flat_before = flattest();
  ASSERT_GT(edges_below(c.tets, co.min_edge_mm), 50u);
  auto r = tet_edit::collapse_short_edges(c.tets, c.region, co, ctx);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_GT(r->collapsed, 10u);
  std::printf("[ measure ] %zu collapses; flattest tet (height / longest edge) %.3g before, %.3g after\n",
              r->collapsed, flat_before, flattest());
  EXPECT_GE(flattest(), std::min(1e-6, flat_before));
}

TEST(TetEditCollapse, BadOptionsAreTypedErrors) {
  Case c = sliced_box();
  Context ctx;
  tet_edit::CollapseOptions co;
  co.min_edge_rel = 0.7;
  auto r = tet_edit::collapse_short_edges(c.tets, c.region, co, ctx);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kInvalidOption);
  std::vector<uint32_t> wrong(3, 0);
  EXPECT_FALSE(tet_edit::collapse_short_edges(c.tets, wrong, {}, ctx).ok());
}

}  // namespace
}  // namespace volseg
