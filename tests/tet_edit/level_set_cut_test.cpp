#include "tet_edit/level_set_cut.h"

#include <cmath>

#include "partition/partition_support.h"
#include "volseg/parts.h"

namespace volseg::ptest {
namespace {

// A tilted plane z = c - 0.03 x through the 20 mm Kuhn box (cells of 5 mm).
std::vector<double> plane_field(const TetMesh& m, double c) {
  std::vector<double> f(m.positions.size());
  for (size_t v = 0; v < f.size(); ++v) f[v] = m.positions[v][2] - c + 0.03 * m.positions[v][0];
  return f;
}

double boundary_area(const TetMesh& m) {
  double a = 0;
  for (const BoundaryFace& b : m.boundary) a += detail::tet_face_area(m, b.tet, b.local);
  return a;
}

// Area of the faces with three corners on the zero set, each counted once.
double zero_face_area(const TetMesh& m, const std::vector<double>& f) {
  double a = 0;
  for (uint32_t t = 0; t < m.tets.size(); ++t)
    for (int k = 0; k < 4; ++k) {
      const int32_t nb = m.neighbors[t][k];
      if (nb >= 0 && static_cast<uint32_t>(nb) < t) continue;
      bool zero = true;
      for (int i = 0; i < 3; ++i) zero &= f[m.tets[t][kTetFace[k][i]]] == 0;
      if (zero) a += detail::tet_face_area(m, t, k);
    }
  return a;
}

struct Cut {
  Case c;
  std::vector<double> f;
  std::vector<uint32_t> tag;
  std::vector<double> t_of_new;
  Result<tet_edit::LevelSetCutStats> stats = make_error(ErrorCode::kInternal, "not run");
};

Cut run_cut(double c, tet_edit::LevelSetCutOptions o, bool lock_surface = false) {
  Cut r{box_case(fixtures::cube_six_colors(20, 4), 20, 4), {}, {}, {}};
  r.f = plane_field(r.c.tets, c);
  r.tag.assign(r.c.tets.num_tets(), 0);
  std::vector<uint8_t> locked;
  if (lock_surface) {
    locked.assign(r.c.tets.positions.size(), 0);
    for (const BoundaryFace& b : r.c.tets.boundary)
      for (int i = 0; i < 3; ++i) locked[r.c.tets.tets[b.tet][kTetFace[b.local][i]]] = 1;
  }
  Context ctx;
  r.stats = tet_edit::cut_level_set(
      r.c.tets, r.f, r.tag, [](uint32_t t) { return t == 0; }, locked,
      [&](uint32_t, uint32_t, double t, uint32_t) { r.t_of_new.push_back(t); }, o, ctx);
  return r;
}

TEST(LevelSetCut, ExactCutTilesThePlaneAndKeepsTheMeshValid) {
  tet_edit::LevelSetCutOptions o;
  o.feature = tet_edit::FeatureSize();  // exact
  Case before = box_case(fixtures::cube_six_colors(20, 4), 20, 4);
  Cut r = run_cut(1.3, o);
  ASSERT_TRUE(r.stats.ok()) << r.stats.error().to_string();
  EXPECT_GT(r.stats->edges_cut, 0u);
  EXPECT_EQ(r.stats->snapped, 0u);
  const TetMesh& m = r.c.tets;
  expect_consistent_mesh(m, r.c.surface.mesh);  // positive, conforming, boundary on its input faces
  EXPECT_NEAR(total_volume(m), total_volume(before.tets), 1e-9 * total_volume(before.tets));
  EXPECT_NEAR(boundary_area(m), boundary_area(before.tets), 1e-9 * boundary_area(before.tets));
  for (uint32_t t = 0; t < m.num_tets(); ++t) {
    bool pos = false, neg = false;
    for (uint32_t v : m.tets[t]) pos |= r.f[v] > 0, neg |= r.f[v] < 0;
    EXPECT_FALSE(pos && neg) << "tet " << t << " still crosses";
  }
  // New vertices lie on the plane; the zero faces tile the box's section.
  for (size_t v = before.tets.positions.size(); v < m.positions.size(); ++v)
    EXPECT_NEAR(m.positions[v][2] - 1.3 + 0.03 * m.positions[v][0], 0, 1e-9);
  EXPECT_NEAR(zero_face_area(m, r.f), 400 * std::sqrt(1 + 0.03 * 0.03), 1e-6);
}

TEST(LevelSetCut, SnapsCutsNearAnEndAndLeavesNoShortPiece) {
  // The plane passes 0.1 mm above the grid plane z = 0 at x = 0: on 5 mm
  // edges that is within 5 % of their lower ends, which take the cut.
  tet_edit::LevelSetCutOptions o;  // 5 %, 1 µm
  Cut r = run_cut(0.1, o);
  ASSERT_TRUE(r.stats.ok()) << r.stats.error().to_string();
  EXPECT_GT(r.stats->snapped, 0u);
  for (double t : r.t_of_new) {
    EXPECT_GE(t, 0.05 - 1e-12);
    EXPECT_LE(t, 0.95 + 1e-12);
  }
  expect_consistent_mesh(r.c.tets, r.c.surface.mesh);
  // The snapped zero set still separates: every tet on one side.
  for (uint32_t t = 0; t < r.c.tets.num_tets(); ++t) {
    int side = tet_edit::tet_side(r.c.tets, r.f, t);
    bool pos = false, neg = false;
    for (uint32_t v : r.c.tets.tets[t]) pos |= r.f[v] > 0, neg |= r.f[v] < 0;
    EXPECT_FALSE(pos && neg);
    EXPECT_EQ(side, pos ? 1 : (neg ? -1 : 0));
  }
}

TEST(LevelSetCut, LockedEndsKeepTheirValues) {
  tet_edit::LevelSetCutOptions o;
  o.feature = tet_edit::FeatureSize(0, 0.45, 0);  // would snap almost everything
  const Case before = box_case(fixtures::cube_six_colors(20, 4), 20, 4);
  const std::vector<double> original = plane_field(before.tets, 0.1);
  Cut r = run_cut(0.1, o, /*lock_surface=*/true);
  ASSERT_TRUE(r.stats.ok());
  EXPECT_GT(r.stats->snapped, 0u);  // the interior ends did snap
  for (const BoundaryFace& b : r.c.tets.boundary)
    for (int i = 0; i < 3; ++i) {
      const uint32_t v = r.c.tets.tets[b.tet][kTetFace[b.local][i]];
      if (v < original.size() && std::fabs(original[v]) > 1e-12) {
        EXPECT_NE(r.f[v], 0) << "locked vertex " << v << " snapped";
      }
    }
  expect_consistent_mesh(r.c.tets, r.c.surface.mesh);
}

TEST(LevelSetCut, OnlyActiveTetsAreCut) {
  Case c = box_case(fixtures::cube_six_colors(20, 4), 20, 4);
  std::vector<double> f = plane_field(c.tets, 1.3);
  std::vector<uint32_t> tag(c.tets.num_tets(), 1);  // nothing active
  Context ctx;
  auto st = tet_edit::cut_level_set(c.tets, f, tag, [](uint32_t t) { return t == 0; }, {}, nullptr, {}, ctx);
  ASSERT_TRUE(st.ok());
  EXPECT_EQ(st->edges_cut, 0u);
  std::vector<uint32_t> short_tags(3, 0);
  auto bad = tet_edit::cut_level_set(c.tets, f, short_tags, [](uint32_t) { return true; }, {}, nullptr, {}, ctx);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, ErrorCode::kInternal);
}

// The cut keeps its tet lists from round to round (EdgeSplitter) and lists
// each round's crossing edges from those the last round skipped, instead of
// a pass over the mesh and a fresh split_edges per round. Same mesh, bit for
// bit, as that plain loop, on a curved zero set (a sphere through a 10 mm
// Kuhn box of 1 mm cells: many rounds), with part of the tets inactive and
// the ends near the sphere snapped.
TEST(LevelSetCut, RoundsGiveTheSameMeshAsAPassPerRound) {
  for (const bool snap : {false, true}) {
    Case fast = box_case(fixtures::cube_six_colors(10, 10), 10, 10);
    Case plain = box_case(fixtures::cube_six_colors(10, 10), 10, 10);
    auto sphere = [](const TetMesh& m) {
      std::vector<double> f(m.positions.size());
      for (size_t v = 0; v < f.size(); ++v) {
        const Vec3& p = m.positions[v];
        f[v] = std::sqrt((p[0] - 3.1) * (p[0] - 3.1) + (p[1] - 4.2) * (p[1] - 4.2) + (p[2] - 5.3) * (p[2] - 5.3)) - 3.7;
      }
      return f;
    };
    std::vector<double> f = sphere(fast.tets);
    std::vector<uint32_t> tag(fast.tets.num_tets(), 0);
    for (uint32_t t = 0; t < tag.size(); ++t) tag[t] = fast.tets.positions[fast.tets.tets[t][0]][1] > 7;  // y > 7 inactive
    std::vector<uint32_t> plain_tag = tag;
    auto active = [](uint32_t g) { return g == 0; };
    tet_edit::LevelSetCutOptions o;
    if (!snap) o.feature = tet_edit::FeatureSize();
    Context ctx;
    auto st = tet_edit::cut_level_set(fast.tets, f, tag, active, {}, nullptr, o, ctx);
    ASSERT_TRUE(st.ok()) << st.error().to_string();
    EXPECT_GT(st->rounds, 3u);
    EXPECT_EQ(st->snapped > 0, snap);
    // The plain loop, on the field as the cut left it at the old vertices
    // (snapped ends at 0): a pass over all tets and split_edges per round.
    std::vector<double> g = sphere(plain.tets);
    for (size_t v = 0; v < g.size(); ++v) g[v] = f[v];
    std::vector<tet_edit::EdgeCut> cuts, done;
    uint32_t rounds = 0;
    for (tet_edit::crossing_edges(plain.tets, g, plain_tag, active, cuts); !cuts.empty();
         tet_edit::crossing_edges(plain.tets, g, plain_tag, active, cuts)) {
      const size_t n = tet_edit::split_edges(plain.tets, cuts, &plain_tag, &done);
      ASSERT_GT(n, 0u);
      g.resize(g.size() + n, 0);
      ++rounds;
    }
    EXPECT_EQ(st->rounds, rounds);
    EXPECT_EQ(fast.tets.positions, plain.tets.positions);
    EXPECT_EQ(fast.tets.tets, plain.tets.tets);
    EXPECT_EQ(fast.tets.neighbors, plain.tets.neighbors);
    EXPECT_EQ(fast.tets.tet_labels, plain.tets.tet_labels);
    ASSERT_EQ(fast.tets.boundary.size(), plain.tets.boundary.size());
    for (size_t i = 0; i < fast.tets.boundary.size(); ++i) {
      const BoundaryFace &a = fast.tets.boundary[i], &b = plain.tets.boundary[i];
      EXPECT_TRUE(a.tet == b.tet && a.local == b.local && a.input_face == b.input_face && a.label == b.label) << i;
    }
    EXPECT_EQ(tag, plain_tag);
    EXPECT_EQ(f, g);
    expect_consistent_mesh(fast.tets, fast.surface.mesh);
  }
}

}  // namespace
}  // namespace volseg::ptest
