// Flips inside one region (tet_edit/flips.h): on a perturbed grid of two
// regions, every 2-3 flip and edge removal made keeps each region's volume
// exactly, every tet positive (exactly), the outer and interface triangles
// as sets, and the mesh a manifold tet mesh; the flipped face or edge is
// gone; what would change a part face is refused; edge removal makes the
// best triangulation of the ring.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <set>

#include "detail/vec3_ops.h"
#include "tet_edit/flips.h"
#include "tet_grid.h"

namespace volseg {
namespace {

using Tri3 = std::array<uint32_t, 3>;
constexpr double kStep = 1.0 / 1024;  // coordinates are multiples: determinants exact in int64

// A 4×4×4 grid, regions x < 2 (0) and the rest (1), interior vertices moved
// by up to 0.1 in steps of 1/1024 so that no ring is planar.
struct Grid {
  TetMesh mesh;
  std::vector<uint32_t> region;
};

Grid perturbed_grid() {
  test::TetGrid g = test::make_tet_grid(4, 4, 4);
  Grid out;
  out.region = test::regions_by_cube(g, [](const Vec3& p) { return p[0] < 2 ? 0u : 1u; });
  uint64_t s = 12345;
  for (Vec3& p : g.tets.positions) {
    const bool inner = p[0] > 0 && p[0] < 4 && p[1] > 0 && p[1] < 4 && p[2] > 0 && p[2] < 4;
    for (int k = 0; k < 3 && inner; ++k) {
      s = s * 6364136223846793005ull + 1442695040888963407ull;
      p[k] += static_cast<double>(static_cast<int64_t>((s >> 33) % 201) - 100) * kStep;
    }
  }
  out.mesh = std::move(g.tets);
  return out;
}

// Six times the signed volume, exactly, in units of kStep³.
int64_t volume6(const TetMesh& m, const std::array<uint32_t, 4>& t) {
  std::array<std::array<int64_t, 3>, 3> d{};
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k)
      d[r][k] = std::llround((m.positions[t[r + 1]][k] - m.positions[t[0]][k]) / kStep);
  return d[0][0] * (d[1][1] * d[2][2] - d[1][2] * d[2][1]) - d[0][1] * (d[1][0] * d[2][2] - d[1][2] * d[2][0]) +
         d[0][2] * (d[1][0] * d[2][1] - d[1][1] * d[2][0]);
}

Tri3 sorted(uint32_t a, uint32_t b, uint32_t c) {
  Tri3 k{a, b, c};
  std::sort(k.begin(), k.end());
  return k;
}

// What no flip may change, and the checks of a valid mesh.
struct Snapshot {
  std::map<uint32_t, int64_t> volume;           // per region, exact
  std::set<std::pair<Tri3, uint32_t>> outer;    // outer triangles with their input face
  std::set<std::pair<Tri3, std::pair<uint32_t, uint32_t>>> interface;  // with the regions either side
};

Snapshot snapshot(const Grid& g) {
  Snapshot s;
  std::map<Tri3, std::vector<uint32_t>> faces;  // the tets at each face
  for (uint32_t t = 0; t < g.mesh.tets.size(); ++t) {
    const auto& tt = g.mesh.tets[t];
    EXPECT_GT(volume6(g.mesh, tt), 0) << "tet " << t;
    s.volume[g.region[t]] += volume6(g.mesh, tt);
    for (int f = 0; f < 4; ++f)
      faces[sorted(tt[kTetFace[f][0]], tt[kTetFace[f][1]], tt[kTetFace[f][2]])].push_back(t);
  }
  std::set<Tri3> open;
  for (const auto& [k, ts] : faces) {
    EXPECT_LE(ts.size(), 2u) << "a face in " << ts.size() << " tets";
    if (ts.size() == 1) open.insert(k);
    if (ts.size() == 2 && g.region[ts[0]] != g.region[ts[1]])
      s.interface.insert({k, std::minmax(g.region[ts[0]], g.region[ts[1]])});
  }
  std::set<Tri3> recorded;
  for (const BoundaryFace& bf : g.mesh.boundary) {
    const auto& tt = g.mesh.tets[bf.tet];
    const Tri3 k = sorted(tt[kTetFace[bf.local][0]], tt[kTetFace[bf.local][1]], tt[kTetFace[bf.local][2]]);
    EXPECT_EQ(g.mesh.neighbors[bf.tet][bf.local], -1);
    recorded.insert(k);
    s.outer.insert({k, bf.input_face});
  }
  EXPECT_EQ(recorded, open);  // each face of one tet is an outer face, and only those
  TetMesh fresh = g.mesh;
  build_neighbors(fresh);
  EXPECT_EQ(fresh.neighbors, g.mesh.neighbors);
  return s;
}

void expect_same(const Snapshot& a, const Snapshot& b) {
  EXPECT_EQ(a.volume, b.volume);
  EXPECT_EQ(a.outer, b.outer);
  EXPECT_EQ(a.interface, b.interface);
}

bool has_edge(const TetMesh& m, uint32_t a, uint32_t b) {
  for (const auto& t : m.tets)
    if (std::count(t.begin(), t.end(), a) && std::count(t.begin(), t.end(), b)) return true;
  return false;
}

std::set<std::pair<uint32_t, uint32_t>> edges_of(const TetMesh& m) {
  std::set<std::pair<uint32_t, uint32_t>> out;
  for (const auto& t : m.tets)
    for (int i = 0; i < 4; ++i)
      for (int j = i + 1; j < 4; ++j) out.insert(std::minmax(t[i], t[j]));
  return out;
}

TEST(TetEditFlips, EdgeRemovalKeepsVolumesPartFacesAndManifold) {
  const Grid g0 = perturbed_grid();
  const Snapshot s0 = snapshot(g0);
  std::map<size_t, size_t> made_by_ring;  // tets removed -> flips made
  size_t refused_part = 0;
  for (const auto& [a, b] : edges_of(g0.mesh)) {
    std::set<uint32_t> regions;
    size_t ring = 0;
    for (uint32_t t = 0; t < g0.mesh.tets.size(); ++t)
      if (std::count(g0.mesh.tets[t].begin(), g0.mesh.tets[t].end(), a) &&
          std::count(g0.mesh.tets[t].begin(), g0.mesh.tets[t].end(), b))
        regions.insert(g0.region[t]), ++ring;
    Grid g = g0;
    auto r = tet_edit::remove_edge(g.mesh, g.region, a, b);
    ASSERT_TRUE(r.ok()) << r.error().to_string();
    // An edge of an interface, or of the outer surface, is never removed.
    const bool on_outer = std::any_of(s0.outer.begin(), s0.outer.end(), [&](const auto& o) {
      return std::count(o.first.begin(), o.first.end(), a) && std::count(o.first.begin(), o.first.end(), b);
    });
    if (regions.size() > 1 || on_outer) {
      EXPECT_FALSE(*r) << a << "-" << b;
      refused_part += !*r;
      continue;
    }
    if (!*r) {
      EXPECT_EQ(g.mesh.tets, g0.mesh.tets);
      continue;
    }
    ++made_by_ring[ring];
    EXPECT_FALSE(has_edge(g.mesh, a, b));
    EXPECT_EQ(g.mesh.tets.size(), g0.mesh.tets.size() + ring - 4);  // n tets become 2n - 4
    ASSERT_EQ(g.region.size(), g.mesh.tets.size());
    expect_same(snapshot(g), s0);
  }
  for (const auto& [n, made] : made_by_ring) std::printf("[ measure ] %zu-to-%zu flips made: %zu\n", n, 2 * n - 4, made);
  std::printf("[ measure ] part edges refused: %zu\n", refused_part);
  EXPECT_GT(refused_part, 50u);
  EXPECT_GT(made_by_ring[4], 10u);  // 4-4 flips
  EXPECT_GT(made_by_ring[6], 10u);  // 6-8
}

// A tet's least height over its longest edge (the flips' quality), -1 unless
// exactly positive.
double quality(const TetMesh& m, const std::array<uint32_t, 4>& t) {
  if (volume6(m, t) <= 0) return -1;
  std::array<Vec3, 4> x;
  for (int k = 0; k < 4; ++k) x[k] = m.positions[t[k]];
  double h = 1e300, longest = 0;
  for (int k = 0; k < 4; ++k) {
    const Vec3& o = x[kTetFace[k][0]];
    const Vec3 n = cross(sub(x[kTetFace[k][1]], o), sub(x[kTetFace[k][2]], o));
    h = std::min(h, std::fabs(dot(sub(x[k], o), n)) / norm(n));
  }
  for (int i = 0; i < 4; ++i)
    for (int j = i + 1; j < 4; ++j) longest = std::max(longest, norm(sub(x[i], x[j])));
  return h / longest;
}

// Every triangulation of the polygon i .. j, as triangles (i, k, j) of ring positions.
std::vector<std::vector<std::array<size_t, 3>>> triangulations(size_t i, size_t j) {
  if (j < i + 2) return {{}};
  std::vector<std::vector<std::array<size_t, 3>>> out;
  for (size_t k = i + 1; k < j; ++k)
    for (const auto& left : triangulations(i, k))
      for (const auto& right : triangulations(k, j)) {
        auto t = left;
        t.insert(t.end(), right.begin(), right.end());
        t.push_back({i, k, j});
        out.push_back(std::move(t));
      }
  return out;
}

// Edge removal against every triangulation of the ring, enumerated: when it
// is made, the new tets' worst is the best any triangulation has; when it is
// refused with a ring of one region, the best is below the floor (the worst
// old tet, or 1e-6), or an optimal triangulation has a diagonal that is an
// edge already. (The program skips most evaluations; this checks it still
// finds the optimum.)
TEST(TetEditFlips, EdgeRemovalMakesTheBestTriangulationOfItsRing) {
  const Grid g0 = perturbed_grid();
  const auto edges = edges_of(g0.mesh);
  size_t made = 0, checked = 0;
  for (const auto& [a, b] : edges) {
    std::vector<uint32_t> around;
    std::map<uint32_t, uint32_t> next;  // ring: p -> q for each positive (a, b, p, q)
    std::set<uint32_t> regions;
    for (uint32_t t = 0; t < g0.mesh.tets.size(); ++t) {
      const auto& tt = g0.mesh.tets[t];
      if (!std::count(tt.begin(), tt.end(), a) || !std::count(tt.begin(), tt.end(), b)) continue;
      around.push_back(t), regions.insert(g0.region[t]);
      std::vector<uint32_t> o;
      for (uint32_t w : tt)
        if (w != a && w != b) o.push_back(w);
      if (volume6(g0.mesh, {a, b, o[0], o[1]}) > 0) next[o[0]] = o[1];
      else next[o[1]] = o[0];
    }
    if (regions.size() != 1 || next.size() != around.size() || around.size() < 3) continue;
    std::vector<uint32_t> r{next.begin()->first};
    while (r.size() < around.size() && next.count(r.back())) r.push_back(next[r.back()]);
    if (r.size() != around.size() || !next.count(r.back()) || next[r.back()] != r[0]) continue;  // open ring
    double worst = 1e300;
    for (uint32_t t : around) worst = std::min(worst, quality(g0.mesh, g0.mesh.tets[t]));
    double best = -1e300;
    std::vector<std::vector<std::array<size_t, 3>>> optimal;
    for (const auto& tri : triangulations(0, r.size() - 1)) {
      double v = 1e300;
      for (const auto& [i, k, j] : tri)
        v = std::min({v, quality(g0.mesh, {a, r[i], r[k], r[j]}), quality(g0.mesh, {b, r[i], r[j], r[k]})});
      if (v > best) best = v, optimal.clear();
      if (v == best) optimal.push_back(tri);
    }
    Grid g = g0;
    auto res = tet_edit::remove_edge(g.mesh, g.region, a, b);
    ASSERT_TRUE(res.ok()) << res.error().to_string();
    ++checked;
    if (*res) {
      ++made;
      double v = 1e300;
      for (size_t t = g0.mesh.tets.size() - around.size(); t < g.mesh.tets.size(); ++t)
        v = std::min(v, quality(g.mesh, g.mesh.tets[t]));
      EXPECT_NEAR(v, best, 1e-12 * best) << a << "-" << b << " ring " << r.size();
      EXPECT_GE(v, std::min(worst, 1e-6));
      continue;
    }
    const bool blocked = std::any_of(optimal.begin(), optimal.end(), [&](const auto& tri) {
      for (const auto& [i, k, j] : tri)
        if (j - i < r.size() - 1 && has_edge(g0.mesh, r[i], r[j])) return true;
      return false;
    });
    const bool face3 = r.size() == 3 && std::any_of(g0.mesh.tets.begin(), g0.mesh.tets.end(), [&](const auto& t) {
      return std::count(t.begin(), t.end(), r[0]) && std::count(t.begin(), t.end(), r[1]) &&
             std::count(t.begin(), t.end(), r[2]);
    });
    EXPECT_TRUE(best < std::min(worst, 1e-6) * (1 + 1e-9) || blocked || face3)
        << a << "-" << b << " ring " << r.size() << " best " << best << " worst " << worst;
  }
  std::printf("[ measure ] edges of one region checked: %zu, removed: %zu\n", checked, made);
  EXPECT_GT(made, 50u);
  EXPECT_GT(checked, made);
}

TEST(TetEditFlips, FaceFlipThenThreeTwoFlipGivesTheTetsBack) {
  const Grid g0 = perturbed_grid();
  const Snapshot s0 = snapshot(g0);
  auto tet_set = [](const TetMesh& m) {
    std::set<std::array<uint32_t, 4>> out;
    for (auto t : m.tets) std::sort(t.begin(), t.end()), out.insert(t);
    return out;
  };
  size_t flipped = 0, refused_part = 0;
  for (uint32_t t = 0; t < g0.mesh.tets.size(); ++t)
    for (int c = 0; c < 4; ++c) {
      const int32_t u = g0.mesh.neighbors[t][static_cast<size_t>(c)];
      if (u < 0 || static_cast<uint32_t>(u) < t) continue;  // each interior face once
      Grid g = g0;
      auto r = tet_edit::flip_face(g.mesh, g.region, t, c);
      ASSERT_TRUE(r.ok()) << r.error().to_string();
      if (g0.region[t] != g0.region[static_cast<size_t>(u)]) {
        EXPECT_FALSE(*r);
        refused_part += !*r;
        continue;
      }
      if (!*r) continue;
      ++flipped;
      const uint32_t apex = g0.mesh.tets[t][static_cast<size_t>(c)];
      uint32_t far = 0;
      for (uint32_t w : g0.mesh.tets[static_cast<size_t>(u)])
        if (!std::count(g0.mesh.tets[t].begin(), g0.mesh.tets[t].end(), w)) far = w;
      EXPECT_EQ(g.mesh.tets.size(), g0.mesh.tets.size() + 1);
      EXPECT_TRUE(has_edge(g.mesh, apex, far));
      expect_same(snapshot(g), s0);
      // The new edge has three tets: its removal is the 3-2 flip back.
      auto back = tet_edit::remove_edge(g.mesh, g.region, apex, far);
      ASSERT_TRUE(back.ok());
      EXPECT_TRUE(*back);
      EXPECT_EQ(tet_set(g.mesh), tet_set(g0.mesh));
      expect_same(snapshot(g), s0);
    }
  std::printf("[ measure ] 2-3 flips made (and undone by 3-2): %zu, interface faces refused: %zu\n", flipped,
              refused_part);
  EXPECT_GT(flipped, 50u);
  EXPECT_GT(refused_part, 10u);
}

TEST(TetEditFlips, BadArgumentsAreTypedErrors) {
  Grid g = perturbed_grid();
  EXPECT_EQ(tet_edit::remove_edge(g.mesh, g.region, 0, 1u << 30).error().code, ErrorCode::kInvalidOption);
  EXPECT_EQ(tet_edit::flip_face(g.mesh, g.region, 0, 4).error().code, ErrorCode::kInvalidOption);
  std::vector<uint32_t> wrong(3, 0);
  EXPECT_EQ(tet_edit::flip_face(g.mesh, wrong, 0, 0).error().code, ErrorCode::kInvalidOption);
  auto none = tet_edit::remove_edge(g.mesh, g.region, 0, static_cast<uint32_t>(g.mesh.positions.size() - 1));
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(*none);  // not an edge
}

}  // namespace
}  // namespace volseg
