// Stage 4's test cases: partitioned tet grids with their input surface,
// shared by tests/extract/ and tests/tet_edit/.
#pragma once

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <vector>

#include "extract/carve_cone.h"
#include "tet_grid.h"
#include "volseg/extract.h"
#include "volseg/parts.h"
#include "volseg/verify.h"

namespace volseg::test {

inline double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }
inline Vec3 unit(Vec3 a) {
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

inline void finish(Case& c) {
  Context ctx;
  auto ps = extract_parts(c.tets, c.region, c.region_label, ctx);
  ASSERT_TRUE(ps.ok()) << ps.error().to_string();
  c.parts = std::move(*ps);
}

// The whole box of a grid, regions by a rule on cube centres.
inline Case box_case(int nx, int ny, int nz, Vec3 h, Vec3 origin,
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
inline Case carved_case(int nx, int ny, int nz, Vec3 h, Vec3 origin,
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
inline Case ring_on_bar(int cubes_per_unit = 1, Vec3 stretch = {1.0, 0.9, 1.1}) {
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

// Distinct part vertices that float32 rounds to one point (counted per part):
// corners that fall together in an STL or 3MF file.
inline size_t float32_merges(const PartSet& parts) {
  size_t merges = 0;
  for (const Part& p : parts.parts) {
    std::map<std::array<float, 3>, int> seen;
    for (const Vec3& x : p.mesh.positions)
      merges += seen[{static_cast<float>(x[0]), static_cast<float>(x[1]), static_cast<float>(x[2])}]++ > 0;
  }
  return merges;
}

inline void expect_valid(const Case& c) {
  PartSetCheck chk = check_partset(c.parts, c.tets, c.input);
  EXPECT_TRUE(chk.ok()) << chk.message;
  EXPECT_EQ(chk.conformance, 1.0);
  EXPECT_LT(chk.relative_volume_error, 1e-9);
  for (size_t t = 0; t < c.tets.num_tets(); ++t)
    ASSERT_GT(tet_volume(c.tets, t), 0) << "tet " << t << " is inverted or flat";
}

inline ExtractionPlan run(Case& c, const ExtractOptions& opt = {}) {
  Context ctx;
  auto plan = refine_extraction(c.tets, c.region, c.region_label, c.parts, opt, ctx);
  EXPECT_TRUE(plan.ok()) << plan.error().to_string();
  if (!plan.ok()) return {};
  std::printf("[ plan ] %s; %zu directions, %zu collision tests, %.3f s\n", plan->message.c_str(),
              plan->directions_tested, plan->collision_tests, plan->seconds);
  return std::move(*plan);
}

// ---------------------------------------------------------------- surround graph

inline double ball_rule_r = 2.6;
inline uint32_t ball_in_box(const Vec3& p, uint32_t inside, uint32_t outside) {
  const double dx = p[0] - 4, dy = p[1] - 4, dz = p[2] - 4;
  return dx * dx + dy * dy + dz * dz < ball_rule_r * ball_rule_r ? inside : outside;
}


// ---------------------------------------------------------------- carving

// A 6^3 box; region 1 is the top layer with a column hanging from it
// ((2,2,3) and (2,2,4)) and a foot on the column at `foot`; region 0, the
// rest, must leave downwards. The cube of region 0 above the foot, between
// it and the top layer, locks it; every wall of the column is vertical
// (sliding contact). Carving under the locking tets of region 1 gives that
// cube to region 1 and tilts the walls.
inline Case column_with_foot(std::array<int, 3> foot) {
  return box_case(6, 6, 6, {1, 1, 1}, {0, 0, 0}, [foot](const Vec3& p) {
    const int i = static_cast<int>(std::floor(p[0])), j = static_cast<int>(std::floor(p[1])),
              k = static_cast<int>(std::floor(p[2]));
    if (k == 5 || (i == 2 && j == 2 && k >= 3) || (i == foot[0] && j == foot[1] && k == foot[2]))
      return 1u;
    return 0u;
  }, {0, 1});
}

// The tets of region 1 across a face of region 0 that does not clear d by 2ε.
inline std::vector<extract::CarveSource> locking_sources(const Case& c, const Vec3& d) {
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


}  // namespace volseg::test
