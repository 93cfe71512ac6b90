// Flips inside one region (tet_edit/flips.h): on a perturbed grid of two
// regions, every 2-3 flip and edge removal made keeps each region's volume
// exactly, every tet positive (exactly), the outer and interface triangles
// as sets, and the mesh a manifold tet mesh; the flipped face or edge is
// gone; what would change a part face is refused.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <set>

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
