// The collapse step's last pass (tet_edit/collapse_ends.cpp): a short edge
// that neither of its ends may collapse onto the other goes with one end
// collapsed onto another neighbour, under every rule, so the tets stay
// positive, the outer surface the input's (each outer face in its input
// triangle's plane) and the parts valid.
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

}  // namespace
}  // namespace volseg
