// A structured tet mesh of a box for the parts and verify tests: Freudenthal
// (Kuhn) subdivision, 6 tets per cube, all sharing the cube's main diagonal,
// so neighbouring cubes' faces match and every box side is split along the
// same diagonal direction.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <vector>

#include "volseg/mesh.h"
#include "volseg/tet_mesh.h"

namespace volseg::test {

struct TetGrid {
  int n[3] = {0, 0, 0};  // cubes per axis
  Vec3 origin{0, 0, 0};
  Vec3 h{1, 1, 1};                          // cube edge lengths
  TetMesh tets;
  TriMesh input;                            // the box surface the boundary faces lie on
  std::vector<std::array<int, 3>> tet_cube;  // cube (i, j, k) of each tet

  Vec3 size() const { return {n[0] * h[0], n[1] * h[1], n[2] * h[2]}; }
  double volume() const { return size()[0] * size()[1] * size()[2]; }
  double area() const {
    Vec3 s = size();
    return 2 * (s[0] * s[1] + s[1] * s[2] + s[0] * s[2]);
  }
  Vec3 centroid(size_t t) const {
    Vec3 c{0, 0, 0};
    for (uint32_t v : tets.tets[t])
      for (int k = 0; k < 3; ++k) c[k] += tets.positions[v][k] / 4;
    return c;
  }
  // Side of the box a boundary face lies on: axis * 2 + (1 at the max end).
  int side(const BoundaryFace& bf) const {
    Vec3 c{0, 0, 0};
    for (int q = 0; q < 3; ++q)
      for (int k = 0; k < 3; ++k)
        c[k] += tets.positions[tets.tets[bf.tet][kTetFace[bf.local][q]]][k] / 3;
    for (int a = 0; a < 3; ++a) {
      if (std::fabs(c[a] - origin[a]) < 1e-9 * h[a]) return 2 * a;
      if (std::fabs(c[a] - origin[a] - n[a] * h[a]) < 1e-9 * h[a]) return 2 * a + 1;
    }
    return -1;
  }
};

// nx × ny × nz cubes. The input surface is the box as 12 triangles, two per
// side split along the side's min-to-max diagonal, labelled by side (−x, +x,
// −y, +y, −z, +z → 0..5); that needs equal cube counts across each side, so
// when the counts differ, use_fine_input() must follow.
inline TetGrid make_tet_grid(int nx, int ny, int nz, Vec3 h = {1, 1, 1}, Vec3 origin = {0, 0, 0}) {
  TetGrid g;
  g.n[0] = nx, g.n[1] = ny, g.n[2] = nz;
  g.h = h;
  g.origin = origin;
  auto vid = [&](int i, int j, int k) {
    return static_cast<uint32_t>(i + (nx + 1) * (j + (ny + 1) * k));
  };
  for (int k = 0; k <= nz; ++k)
    for (int j = 0; j <= ny; ++j)
      for (int i = 0; i <= nx; ++i)
        g.tets.positions.push_back(
            {origin[0] + i * h[0], origin[1] + j * h[1], origin[2] + k * h[2]});
  static const int kPerm[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  g.tets.tets.reserve(6 * size_t(nx) * ny * nz);
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        for (const auto& p : kPerm) {
          // Path 000 → e_p0 → e_p0 + e_p1 → 111 along the cube's edges.
          int c[3] = {0, 0, 0};
          std::array<uint32_t, 4> t{};
          t[0] = vid(i, j, k);
          for (int s = 0; s < 3; ++s) {
            c[p[s]] = 1;
            t[s + 1] = vid(i + c[0], j + c[1], k + c[2]);
          }
          g.tets.tets.push_back(t);
          g.tet_cube.push_back({i, j, k});
          if (tet_volume(g.tets, g.tets.tets.size() - 1) < 0) std::swap(g.tets.tets.back()[0], g.tets.tets.back()[1]);
        }
  build_neighbors(g.tets);

  // The 12 input triangles.
  Vec3 L = g.size();
  for (int a = 0; a < 3; ++a) {
    int u = (a + 1) % 3, v = (a + 2) % 3;
    for (int s = 0; s < 2; ++s) {
      auto corner = [&](double cu, double cv) {
        Vec3 p = origin;
        p[a] += s * L[a];
        p[u] += cu * L[u];
        p[v] += cv * L[v];
        g.input.positions.push_back(p);
        return static_cast<uint32_t>(g.input.positions.size() - 1);
      };
      uint32_t p00 = corner(0, 0), p10 = corner(1, 0), p11 = corner(1, 1), p01 = corner(0, 1);
      // (u, v, a) is right-handed: counter-clockwise in (u, v) faces +a.
      Tri below{p00, p10, p11}, above{p00, p11, p01};
      if (s == 0) std::swap(below[1], below[2]), std::swap(above[1], above[2]);
      g.input.triangles.push_back(below);
      g.input.triangles.push_back(above);
      g.input.face_labels.push_back(2 * a + s);
      g.input.face_labels.push_back(2 * a + s);
    }
  }
  weld_exact(g.input);
  for (uint32_t t = 0; t < g.tets.tets.size(); ++t)
    for (int f = 0; f < 4; ++f) {
      if (g.tets.neighbors[t][f] != -1) continue;
      BoundaryFace bf{t, static_cast<uint8_t>(f), 0, 0};
      int side = g.side(bf);
      int a = side / 2, u = (a + 1) % 3, v = (a + 2) % 3;
      double cu = 0, cv = 0;  // centroid in cube units
      for (int q = 0; q < 3; ++q) {
        const Vec3& p = g.tets.positions[g.tets.tets[t][kTetFace[f][q]]];
        cu += (p[u] - origin[u]) / h[u] / 3;
        cv += (p[v] - origin[v]) / h[v] / 3;
      }
      bf.input_face = static_cast<uint32_t>(2 * side + (cu > cv ? 0 : 1));
      bf.label = static_cast<uint32_t>(side);
      g.tets.boundary.push_back(bf);
    }
  return g;
}

// Replaces the input by the boundary faces themselves (one input triangle
// each, on the tet mesh's vertices), labelled label_of(tet owning the face).
inline void use_fine_input(TetGrid& g, const std::function<uint32_t(size_t tet)>& label_of) {
  g.input = TriMesh{};
  g.input.positions = g.tets.positions;
  for (size_t i = 0; i < g.tets.boundary.size(); ++i) {
    BoundaryFace& bf = g.tets.boundary[i];
    const auto& t = g.tets.tets[bf.tet];
    g.input.triangles.push_back(
        {t[kTetFace[bf.local][0]], t[kTetFace[bf.local][1]], t[kTetFace[bf.local][2]]});
    bf.input_face = static_cast<uint32_t>(i);
    bf.label = label_of(bf.tet);
    g.input.face_labels.push_back(bf.label);
  }
}

// Region of each tet from a rule on its centroid.
inline std::vector<uint32_t> regions_by(const TetGrid& g,
                                        const std::function<uint32_t(const Vec3&)>& rule) {
  std::vector<uint32_t> r(g.tets.num_tets());
  for (size_t t = 0; t < r.size(); ++t) r[t] = rule(g.centroid(t));
  return r;
}

// Region of each tet from a rule on its cube's centre: whole cubes. With a
// linear or convex quadratic rule this gives manifold regions (of two cubes
// diagonal to each other, one of the cubes between them is on the same side);
// a rule on tet centroids can leave regions touching along an edge only.
inline std::vector<uint32_t> regions_by_cube(const TetGrid& g,
                                             const std::function<uint32_t(const Vec3&)>& rule) {
  std::vector<uint32_t> r(g.tets.num_tets());
  for (size_t t = 0; t < r.size(); ++t) {
    Vec3 c;
    for (int k = 0; k < 3; ++k) c[k] = g.origin[k] + (g.tet_cube[t][k] + 0.5) * g.h[k];
    r[t] = rule(c);
  }
  return r;
}

}  // namespace volseg::test
