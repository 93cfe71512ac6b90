// CAD-like surfaces for the tests of TetGen's plan (tests/tetrahedralize/):
// faces tessellated as fans of needles, as CAD exports do, which the plan
// keeps (-Y); and the check of the surface-bound warning.
#pragma once

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "volseg/context.h"
#include "volseg/discretize.h"
#include "volseg/fixtures.h"
#include "volseg/mesh.h"

namespace volseg::tetra {

// A 20 mm box whose six sides are fans of needles: each side's 4 corners plus
// n points along one edge, all joined to the opposite corner, so most
// triangles have a corner of a few degrees (as CAD exports tessellate).
inline TriMesh needle_box(int n) {
  TriMesh m = fixtures::cube_six_colors(20, 1).mesh;  // 12 triangles, 2 per side
  // Each side's diagonal is shared by its two triangles: put n points on it.
  TriMesh out = m;
  std::vector<Tri> tris;
  std::vector<uint32_t> labels;
  for (size_t f = 0; f + 1 < m.triangles.size(); f += 2) {
    // cube_six_colors(…, 1) writes each side as two triangles sharing a diagonal.
    const Tri& a = m.triangles[f];
    const Tri& b = m.triangles[f + 1];
    uint32_t shared[2], ai = 0, bi = 0;
    int s = 0;
    for (uint32_t v : a)
      if ((v == b[0] || v == b[1] || v == b[2]) && s < 2) shared[s++] = v;
    if (s != 2) {  // not a pair: keep both as they are
      tris.push_back(a), tris.push_back(b);
      labels.push_back(m.face_labels[f]), labels.push_back(m.face_labels[f + 1]);
      continue;
    }
    for (uint32_t v : a)
      if (v != shared[0] && v != shared[1]) ai = v;
    for (uint32_t v : b)
      if (v != shared[0] && v != shared[1]) bi = v;
    // Points along the diagonal p = shared[0] .. q = shared[1], in a's order.
    int ia = 0;
    while (a[ia] != ai) ++ia;
    const uint32_t p = a[(ia + 1) % 3], q = a[(ia + 2) % 3];
    std::vector<uint32_t> chain{p};
    for (int i = 1; i <= n; ++i) {
      const double w = static_cast<double>(i) / (n + 1);
      const Vec3 &P = out.positions[p], &Q = out.positions[q];
      chain.push_back(static_cast<uint32_t>(out.positions.size()));
      out.positions.push_back(
          {P[0] + w * (Q[0] - P[0]), P[1] + w * (Q[1] - P[1]), P[2] + w * (Q[2] - P[2])});
    }
    chain.push_back(q);
    for (size_t i = 0; i + 1 < chain.size(); ++i) {
      tris.push_back({ai, chain[i], chain[i + 1]});  // a's orientation: ai, p, q
      tris.push_back({bi, chain[i + 1], chain[i]});  // b runs the other way along it
      labels.push_back(m.face_labels[f]);
      labels.push_back(m.face_labels[f + 1]);
    }
  }
  out.triangles = tris;
  out.face_labels = labels;
  return out;
}

// An IC package in outline: a plate of l x b x t mm with k pins of w x p mm
// along one side, extruded from its outline, the plate's top and bottom
// fanned from one corner to the pins' feet (needles, as CAD exports
// tessellate). Every tet TetGen makes lies near a big kept face, so keeping
// them it refines almost nothing whatever the bound (40 x 20 x 2 mm, 12
// pins of 1 x 8 mm: 181 tets at -a0.013, for 30,000 asked), as on the KiCad
// LQFP (6,930 for 300,000).
inline TriMesh pin_plate(double l = 40, double b = 20, double t = 2, int k = 12, double w = 1,
                         double p = 8) {
  const double gap = (l - k * w) / (k + 1);
  std::vector<std::array<double, 2>> outline{{0, 0}, {l, 0}, {l, b}};  // counter-clockwise
  for (int i = k - 1; i >= 0; --i) {
    const double x0 = gap + (gap + w) * i, x1 = x0 + w;
    outline.insert(outline.end(), {{x1, b}, {x1, b + p}, {x0, b + p}, {x0, b}});
  }
  outline.push_back({0, b});
  const uint32_t n = static_cast<uint32_t>(outline.size());
  TriMesh m;
  for (double z : {0.0, t})
    for (const auto& q : outline) m.positions.push_back({q[0], q[1], z});
  auto cap = [&](uint32_t i, uint32_t j, uint32_t h) {  // counter-clockwise seen from above
    m.triangles.push_back({i + n, j + n, h + n});
    m.triangles.push_back({i, h, j});
  };
  // The plate: (0,0), (l,0), then the fan over the side y = b, right to left
  // (outline 2, the pins' feet, n - 1), leaving each pin's tip for its own quad.
  cap(0, 1, 2);
  std::vector<uint32_t> feet{2};
  for (uint32_t i = 3; i + 1 < n; i += 4) feet.insert(feet.end(), {i, i + 3});
  feet.push_back(n - 1);
  for (size_t i = 0; i + 1 < feet.size(); ++i) cap(0, feet[i], feet[i + 1]);
  for (uint32_t i = 3; i + 1 < n; i += 4) {  // pin: feet i + 3 (left), i (right), tips i + 1, i + 2
    cap(i + 3, i, i + 1);
    cap(i + 3, i + 1, i + 2);
  }
  for (uint32_t i = 0; i < n; ++i) {  // the walls
    const uint32_t j = (i + 1) % n;
    m.triangles.push_back({i, j, j + n});
    m.triangles.push_back({i, j + n, i + n});
  }
  m.face_labels.assign(m.triangles.size(), 0);
  return m;
}

// A surface that alone forces more tets than asked: TetGen ran without a
// bound (the fewest it makes), that count is what was used, and a warning
// gives it as the smallest size.
inline void expect_surface_bound_used_and_said(const Discretization& d, const Context& ctx) {
  EXPECT_EQ(d.stats.tetgen_switches.find('a'), std::string::npos) << d.stats.tetgen_switches;
  EXPECT_EQ(d.stats.surface_bound_tets, d.stats.tetgen_tets);
  bool warned = false;
  for (const auto& w : ctx.warnings())
    warned = warned || (w.find("smallest size") != std::string::npos &&
                        w.find(std::to_string(d.stats.tetgen_tets)) != std::string::npos);
  EXPECT_TRUE(warned) << "no warning gives the smallest size";
}

}  // namespace volseg::tetra
