// Plane cuts of a region (tet_edit/plane_cut.cpp): exact, conforming, undoable.
#include <gtest/gtest.h>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <random>
#include <set>

#include "detail/rebuild_parts.h"
#include "extract/carve_cone.h"
#include "extract/collision.h"
#include "extract/surround_graph.h"
#include "plan_check.h"
#include "stage4_cases.h"
#include "tet_edit/plane_cut.h"
#include "tet_edit/vertex_stars.h"
#include "tet_grid.h"
#include "volseg/extract.h"
#include "volseg/parts.h"
#include "volseg/verify.h"

namespace volseg {
namespace {

using namespace test;  // NOLINT: the shared cases
using test::TetGrid;
using test::expect_plan_holds;
using test::sampled_sweep_collision;

// ---------------------------------------------------------------- plane cut

TEST(ExtractTest, PlaneCutIsExactAndConforming) {
  // Region 1 is a box [2,8]x[1,6]x[1,7] inside region 0; the plane crosses
  // only its vertical edges, so the volume below it is area × height at the centre.
  Case c = box_case(10, 7, 8, {1, 1, 1}, {0, 0, 0}, [](const Vec3& p) {
    return p[0] > 2 && p[0] < 8 && p[1] > 1 && p[1] < 6 && p[2] > 1 && p[2] < 7 ? 1u : 0u;
  }, {0, 1});
  const double before0 = c.parts.parts[0].volume_mm3, before1 = c.parts.parts[1].volume_mm3;
  const size_t tets_before = c.tets.num_tets();
  tet_edit::Plane plane{{5.1, 3.37, 4.23}, unit({0.13, -0.21, 1})};
  Context ctx;
  auto cut = tet_edit::cut_region(c.tets, c.region, 1, plane, 1e-12, ctx);
  ASSERT_TRUE(cut.ok()) << cut.error().to_string();
  EXPECT_GT(cut->split_edges, 0u);
  EXPECT_GT(c.tets.num_tets(), tets_before);
  EXPECT_EQ(c.region.size(), c.tets.num_tets());
  EXPECT_EQ(cut->side.size(), c.tets.positions.size());

  // Neighbours as build_neighbors finds them from scratch.
  TetMesh fresh = c.tets;
  build_neighbors(fresh);
  EXPECT_EQ(fresh.neighbors, c.tets.neighbors);
  double below = 0, above = 0;
  for (size_t t = 0; t < c.tets.num_tets(); ++t) {
    ASSERT_GT(tet_volume(c.tets, t), 0) << "tet " << t;
    if (c.region[t] != 1) continue;
    double lo = 1e9, hi = -1e9;
    for (uint32_t v : c.tets.tets[t]) {
      const Vec3& x = c.tets.positions[v];
      const double s = dot({x[0] - plane.anchor[0], x[1] - plane.anchor[1], x[2] - plane.anchor[2]},
                           plane.normal);
      lo = std::min(lo, s), hi = std::max(hi, s);
    }
    EXPECT_FALSE(lo < -1e-9 && hi > 1e-9) << "tet " << t << " still crosses the plane";
    (hi > 1e-9 ? above : below) += tet_volume(c.tets, t);
  }
  // z of the plane over the box's centre (5, 3.5).
  const Vec3& n = plane.normal;
  const double zc = plane.anchor[2] - (n[0] * (5 - plane.anchor[0]) + n[1] * (3.5 - plane.anchor[1])) / n[2];
  const double expect_below = 6 * 5 * (zc - 1);
  EXPECT_NEAR(below, expect_below, 1e-9 * before1);
  EXPECT_NEAR(below + above, before1, 1e-9 * before1);

  // Relabel one side and re-extract: three valid parts, volumes unchanged in sum.
  for (size_t t = 0; t < c.tets.num_tets(); ++t)
    if (c.region[t] == 1 && tet_edit::tet_side(c.tets, cut->side, t) > 0) c.region[t] = 2;
  c.region_label.push_back(1);
  finish(c);
  ASSERT_EQ(c.parts.parts.size(), 3u);
  expect_valid(c);
  EXPECT_NEAR(c.parts.parts[0].volume_mm3, before0, 1e-9 * before0) << "the neighbour keeps its shape";
  EXPECT_NEAR(c.parts.parts[1].volume_mm3, expect_below, 1e-9 * before1);
  // The cut faces lie on the plane.
  for (const Interface& in : c.parts.interfaces) {
    if (!(in.a == 1 && in.b == 2)) continue;
    EXPECT_NEAR(in.area_mm2, 6 * 5 / n[2], 1e-9 * 30);
    for (const Tri& t : in.triangles)
      for (uint32_t v : t) {
        const Vec3& x = c.parts.positions[v];
        EXPECT_NEAR(dot({x[0] - plane.anchor[0], x[1] - plane.anchor[1], x[2] - plane.anchor[2]},
                        plane.normal),
                    0, 1e-12);
      }
  }
}

TEST(ExtractTest, PlaneCutAlongExistingFacesChangesNothing) {
  Case c = box_case(4, 4, 4, {1, 1, 1}, {0, 0, 0}, [](const Vec3&) { return 0u; }, {0});
  const size_t nt = c.tets.num_tets();
  Context ctx;
  auto cut = tet_edit::cut_region(c.tets, c.region, 0, {{2, 2, 2}, {0, 0, 1}}, 1e-12, ctx);
  ASSERT_TRUE(cut.ok());
  EXPECT_EQ(cut->split_edges, 0u);
  EXPECT_EQ(c.tets.num_tets(), nt);
  tet_edit::Pieces pcs = tet_edit::pieces_by_side(c.tets, c.region, 0, cut->side);
  ASSERT_EQ(pcs.pieces.size(), 2u);
  EXPECT_NEAR(pcs.pieces[0].volume_mm3, 32, 1e-9);
  EXPECT_NEAR(pcs.pieces[1].volume_mm3, 32, 1e-9);
  EXPECT_GT(pcs.shared[0].at(1), 0u);
  EXPECT_EQ(pcs.shared[0].at(1), pcs.shared[1].at(0));
}

// The split ranks its trial planes by the pieces worked out without a cut:
// they must be the pieces the cut makes (count, sides, volumes, reach, which
// touch which), for planes in general position, through grid vertices and
// along tet faces, and where the plane leaves several pieces on one side.
TEST(ExtractTest, PiecesAcrossAPlaneAreThePiecesOfTheCut) {
  const Case ring = ring_on_bar();
  const Case box = box_case(6, 5, 4, {1, 1, 1}, {0, 0, 0}, [](const Vec3&) { return 0u; }, {0});
  // Two tets on the face (a, b, c), a and b on the plane z = 0 and c above
  // it, their other corners below: the material below is two pieces that
  // touch at the edge ab only.
  Case pair;
  pair.tets.positions = {{0, 0, 0}, {1, 0, 0}, {0.5, 0, 1}, {0.5, 1, -1}, {0.5, -1, -1}};
  for (uint32_t d : {3u, 4u}) {
    std::array<uint32_t, 4> t{0, 1, 2, d};
    pair.tets.tets.push_back(t);
    if (tet_volume(pair.tets, pair.tets.tets.size() - 1) < 0) std::swap(pair.tets.tets.back()[0], pair.tets.tets.back()[1]);
  }
  build_neighbors(pair.tets);
  pair.region = {0, 0};
  struct Trial {
    const Case* c;
    uint32_t region;
    tet_edit::Plane plane;
  };
  const std::vector<Trial> trials{
      {&ring, 0, {{2.1, 0.1, 0.3}, unit({1, 0.03, 0.02})}},   // the blocks' ends: two pieces a side
      {&ring, 1, {{0.0, 0.0, 0.2}, unit({1, 0.02, 0.0})}},    // the ring in two
      {&ring, 0, {{0.0, 0.0, 5.5}, unit({0.0, 0.0, 1})}},     // through grid vertices
      {&box, 0, {{3, 2, 2}, unit({1, 1, 1})}},                // through vertices, across tets
      {&box, 0, {{3, 2, 2}, {0, 0, 1}}},                      // along tet faces
      {&box, 0, {{2.31, 2.47, 1.9}, unit({0.37, -0.61, 0.7})}},
      {&pair, 0, {{0, 0, 0}, {0, 0, 1}}}};
  for (size_t i = 0; i < trials.size(); ++i) {
    const Trial& tr = trials[i];
    const tet_edit::PiecesAcross est =
        tet_edit::pieces_across(tr.c->tets, tr.c->region, tr.region, tr.plane, 1e-9);
    ASSERT_FALSE(est.flat) << "trial " << i;
    {  // with the volumes given, as the split's trials call it: the same pieces
      std::vector<double> volumes(tr.c->tets.num_tets());
      for (size_t t = 0; t < volumes.size(); ++t) volumes[t] = tet_volume(tr.c->tets, t);
      const tet_edit::PiecesAcross given =
          tet_edit::pieces_across(tr.c->tets, tr.c->region, tr.region, tr.plane, 1e-9, &volumes);
      ASSERT_EQ(given.pieces.pieces.size(), est.pieces.pieces.size()) << "trial " << i;
      for (size_t k = 0; k < est.pieces.pieces.size(); ++k) {
        EXPECT_EQ(given.pieces.pieces[k].volume_mm3, est.pieces.pieces[k].volume_mm3) << i << "/" << k;
        EXPECT_EQ(given.pieces.pieces[k].tets, est.pieces.pieces[k].tets) << i << "/" << k;
      }
    }
    TetMesh m = tr.c->tets;
    std::vector<uint32_t> region = tr.c->region;
    Context ctx;
    auto cut = tet_edit::cut_region(m, region, tr.region, tr.plane, 1e-9, ctx);
    ASSERT_TRUE(cut.ok()) << cut.error().to_string();
    const tet_edit::Pieces real = tet_edit::pieces_by_side(m, region, tr.region, cut->side);
    ASSERT_EQ(est.pieces.pieces.size(), real.pieces.size()) << "trial " << i;
    ASSERT_GE(real.pieces.size(), 2u) << "trial " << i;
    if (i == 0) {
      EXPECT_EQ(real.pieces.size(), 3u) << "the ends of both blocks, and the rest";
    }
    if (i + 1 == trials.size()) {
      EXPECT_EQ(real.pieces.size(), 3u) << "one above, two below";
    }
    // Same order (largest first); volumes may tie, so compare in order of volume.
    for (size_t k = 0; k < real.pieces.size(); ++k) {
      EXPECT_NEAR(est.pieces.pieces[k].volume_mm3, real.pieces[k].volume_mm3, 1e-9) << i << "/" << k;
      EXPECT_NEAR(est.pieces.pieces[k].reach_mm, real.pieces[k].reach_mm, 1e-9) << i << "/" << k;
    }
    // Which piece touches which, as (side, volume) pairs.
    auto touching = [](const tet_edit::Pieces& p) {
      std::multiset<std::pair<long long, long long>> out;
      for (size_t a = 0; a < p.pieces.size(); ++a)
        for (const auto& [b, faces] : p.shared[a])
          if (faces > 0)
            out.insert({std::llround(p.pieces[a].volume_mm3 * 1e6) * p.pieces[a].side,
                        std::llround(p.pieces[b].volume_mm3 * 1e6) * p.pieces[b].side});
      return out;
    };
    EXPECT_EQ(touching(est.pieces), touching(real)) << "trial " << i;
    // Every tet with material on a side is in a piece of that side.
    for (uint32_t t = 0; t < tr.c->tets.num_tets(); ++t) {
      if (tr.c->region[t] != tr.region) continue;
      double lo = 0, hi = 0;
      for (uint32_t v : tr.c->tets.tets[t]) lo = std::min(lo, est.side[v]), hi = std::max(hi, est.side[v]);
      EXPECT_EQ(est.plus[t] != tet_edit::kNoPiece, hi > 0) << "tet " << t;
      EXPECT_EQ(est.minus[t] != tet_edit::kNoPiece, lo < 0) << "tet " << t;
    }
  }
  // The clipped measure of a simplex: a cube's corner tet at the plane
  // x + y + z = 1/2 keeps 1/8 of its volume below; a triangle cut at half
  // height keeps a quarter above.
  const double s4[4] = {-0.5, 0.5, 0.5, 0.5};
  EXPECT_NEAR(tet_edit::fraction_above(s4, 4), 1 - 0.125, 1e-15);
  const double s3[3] = {1, -1, -1};
  EXPECT_NEAR(tet_edit::fraction_above(s3, 3), 0.25, 1e-15);
  const double s22[4] = {1, 1, -1, -1};  // symmetric: half
  EXPECT_NEAR(tet_edit::fraction_above(s22, 4), 0.5, 1e-15);
  // A section's area is the rate at which the clipped volume changes with
  // the plane's offset: checked by a central difference on tets cut 1-3 and 2-2.
  const std::array<Vec3, 4> corners{Vec3{0.1, 0.2, -0.3}, Vec3{1.3, 0.1, 0.2}, Vec3{0.2, 1.1, 0.4},
                                    Vec3{0.4, 0.3, 1.2}};
  for (const Vec3& nrm : {unit({0, 0, 1}), unit({0.3, -0.5, 0.8}), unit({1, 1, 0.1})}) {
    double lo = 1e9, hi = -1e9;
    for (const Vec3& x : corners) lo = std::min(lo, dot(x, nrm)), hi = std::max(hi, dot(x, nrm));
    for (double f : {0.2, 0.45, 0.7}) {
      const double off = lo + f * (hi - lo), h = 1e-6;
      double sd[4], up[4], dn[4];
      for (int k = 0; k < 4; ++k) {
        sd[k] = dot(corners[k], nrm) - off;
        up[k] = sd[k] + h, dn[k] = sd[k] - h;
      }
      TetMesh one;
      one.positions.assign(corners.begin(), corners.end());
      one.tets = {{0, 1, 2, 3}};
      const double vol = std::fabs(tet_volume(one, 0));
      const double rate = vol * (tet_edit::fraction_above(up, 4) - tet_edit::fraction_above(dn, 4)) / (2 * h);
      EXPECT_NEAR(tet_edit::section_area(corners, sd), rate, 1e-6) << f;
    }
  }
}

// pieces_across works its figures out in fewer passes than their
// definition (a byte per vertex for the sides, a tet on one side taking all
// its volume, reach from the components' vertices): they must be the
// definition's bit for bit, since the split ranks planes by them. Per piece,
// volume = the sum over its tets, in increasing order, of tet volume x the
// fraction on its side; reach = the largest distance of those tets' corners
// on its side; pieces largest first. Planes in general position, through
// grid vertices and along tet faces, with and without snapping, on a ring
// (several pieces a side) and on a sheared grid.
TEST(ExtractTest, PiecesAcrossFiguresAreTheirDefinitionExactly) {
  const Case ring = ring_on_bar();
  TetGrid grid = make_tet_grid(7, 6, 5);
  for (Vec3& p : grid.tets.positions)
    p = {p[0] + 0.13 * p[1] * p[2] / 5, p[1] + 0.07 * p[0], p[2] + 0.05 * p[0] * p[1] / 6};
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  size_t planes = 0, several = 0;
  const TetMesh* const meshes[] = {&ring.tets, &grid.tets};
  for (const TetMesh* m : meshes) {
    const std::vector<uint32_t> region =
        m == &ring.tets ? ring.region : std::vector<uint32_t>(m->num_tets(), 0);
    const BoundingBox box = bounding_box(m->positions);
    for (int trial = 0; trial < 40; ++trial) {
      Vec3 anchor;
      for (int k = 0; k < 3; ++k)
        anchor[k] = box.min[k] + (0.5 + 0.45 * u(rng)) * (box.max[k] - box.min[k]);
      Vec3 n = trial % 8 == 0 ? Vec3{0, 0, 1} : unit({u(rng), u(rng), u(rng)});
      if (trial % 8 == 4)
        anchor = m->positions[static_cast<size_t>(trial * 37) % m->positions.size()];
      const tet_edit::FeatureSize snap =
          trial % 2 ? tet_edit::FeatureSize(1e-9, 0.05, 1e-3) : tet_edit::FeatureSize(1e-9);
      const tet_edit::PiecesAcross pa = tet_edit::pieces_across(*m, region, 0, {anchor, n}, snap);
      if (pa.flat) continue;
      ++planes;
      const auto& ps = pa.pieces.pieces;
      several += ps.size() > 2;
      std::vector<double> volume(ps.size(), 0), reach(ps.size(), 0);
      std::vector<std::vector<uint32_t>> tets(ps.size());
      for (uint32_t t = 0; t < m->num_tets(); ++t) {
        if (region[t] != 0) continue;
        for (int s : {1, -1}) {
          const uint32_t id = s > 0 ? pa.plus[t] : pa.minus[t];
          double sd[4];
          bool on = false;
          for (int k = 0; k < 4; ++k) sd[k] = s * pa.side[m->tets[t][k]], on = on || sd[k] > 0;
          ASSERT_EQ(id != tet_edit::kNoPiece, on) << "tet " << t;
          if (!on) continue;
          ASSERT_LT(id, ps.size());
          ASSERT_EQ(ps[id].side, s);
          tets[id].push_back(t);
          volume[id] += tet_volume(*m, t) * tet_edit::fraction_above(sd, 4);
          for (double x : sd) reach[id] = std::max(reach[id], x);
        }
      }
      for (size_t i = 0; i < ps.size(); ++i) {
        EXPECT_EQ(ps[i].tets, tets[i]) << "plane " << trial << " piece " << i;
        EXPECT_EQ(ps[i].volume_mm3, volume[i]) << "plane " << trial << " piece " << i;
        EXPECT_EQ(ps[i].reach_mm, reach[i]) << "plane " << trial << " piece " << i;
        if (i > 0) {
          EXPECT_GE(ps[i - 1].volume_mm3, ps[i].volume_mm3);
        }
      }
    }
  }
  EXPECT_GE(planes, 70u);
  EXPECT_GT(several, 0u) << "some plane leaves several pieces on a side";
}

// A caller making many cuts keeps one boundary index: the cuts must come
// out exactly as with the scan of the records, and the index must still
// describe the records afterwards.
TEST(ExtractTest, PlaneCutsWithABoundaryIndexMatchTheScan) {
  // Region 1 reaches the outer surface (x >= 6), so the cuts split outer faces.
  Case a = box_case(8, 5, 5, {1, 1, 1}, {0, 0, 0}, [](const Vec3& p) { return p[0] > 5 ? 1u : 0u; },
                    {0, 1});
  Case b = a;
  const size_t records_before = a.tets.boundary.size();
  tet_edit::BoundaryIndex index(b.tets);
  const std::vector<tet_edit::Plane> planes{{{6.3, 2.2, 2.4}, unit({1, 0.31, -0.17})},
                                          {{6.9, 2.6, 2.5}, unit({0.2, 1, 0.45})},
                                          {{7.1, 2.5, 3.1}, unit({-0.3, 0.1, 1})}};
  Context ctx;
  for (const tet_edit::Plane& plane : planes) {
    auto x = tet_edit::cut_region(a.tets, a.region, 1, plane, 1e-12, ctx);
    ASSERT_TRUE(x.ok()) << x.error().to_string();
    std::vector<uint32_t> mine;
    for (uint32_t t = 0; t < b.tets.num_tets(); ++t)
      if (b.region[t] == 1) mine.push_back(t);
    auto y = tet_edit::cut_region(b.tets, b.region, 1, plane, 1e-12, ctx, &mine, &index);
    ASSERT_TRUE(y.ok()) << y.error().to_string();
    EXPECT_GT(y->split_edges, 0u);
    EXPECT_EQ(x->split_edges, y->split_edges);
  }
  EXPECT_EQ(a.tets.tets, b.tets.tets);
  EXPECT_EQ(a.tets.neighbors, b.tets.neighbors);
  EXPECT_EQ(a.tets.positions, b.tets.positions);
  {  // the cuts link the neighbours locally: as a rebuild from the tets would
    TetMesh rebuilt = b.tets;
    build_neighbors(rebuilt);
    EXPECT_EQ(rebuilt.neighbors, b.tets.neighbors);
  }
  ASSERT_EQ(a.tets.boundary.size(), b.tets.boundary.size());
  EXPECT_GT(b.tets.boundary.size(), records_before);  // outer faces were split
  for (size_t i = 0; i < a.tets.boundary.size(); ++i) {
    EXPECT_EQ(a.tets.boundary[i].tet, b.tets.boundary[i].tet) << "record " << i;
    EXPECT_EQ(a.tets.boundary[i].local, b.tets.boundary[i].local) << "record " << i;
    EXPECT_EQ(a.tets.boundary[i].input_face, b.tets.boundary[i].input_face) << "record " << i;
  }
  const tet_edit::BoundaryIndex fresh(b.tets);
  for (uint32_t t = 0; t < b.tets.num_tets(); ++t) {
    std::vector<uint32_t> kept, built;
    index.for_each(t, [&](uint32_t r) { kept.push_back(r); });
    fresh.for_each(t, [&](uint32_t r) { built.push_back(r); });
    std::sort(kept.begin(), kept.end());
    EXPECT_EQ(kept, built) << "tet " << t;
  }
  // The part extraction stage 4 uses after its own cuts gives the same parts.
  auto checked = extract_parts(b.tets, b.region, b.region_label, ctx);
  auto trusted = detail::rebuild_parts(b.tets, b.region, b.region_label, ctx);
  ASSERT_TRUE(checked.ok() && trusted.ok());
  ASSERT_EQ(checked->parts.size(), trusted->parts.size());
  for (size_t i = 0; i < checked->parts.size(); ++i) {
    EXPECT_EQ(checked->parts[i].mesh.triangles, trusted->parts[i].mesh.triangles);
    EXPECT_EQ(checked->parts[i].global_vertex, trusted->parts[i].global_vertex);
    EXPECT_EQ(checked->parts[i].face_neighbor, trusted->parts[i].face_neighbor);
  }
}

// A carving attempt that is not kept undoes its cuts from the journal: the
// mesh must come back exactly (every entry and size), whether the cuts split
// outer faces, split tets of other regions or cut tets made by an earlier
// cut of the same attempt; and a second attempt on the restored mesh must
// cut exactly as the first did.
TEST(ExtractTest, AJournalUndoesCutsExactly) {
  Case a = box_case(8, 5, 5, {1, 1, 1}, {0, 0, 0}, [](const Vec3& p) { return p[0] > 5 ? 1u : 0u; },
                    {0, 1});
  a.tets.tet_labels.assign(a.tets.num_tets(), 7);
  const TetMesh before = a.tets;
  const std::vector<tet_edit::Plane> planes{{{6.3, 2.2, 2.4}, unit({1, 0.31, -0.17})},
                                          {{6.9, 2.6, 2.5}, unit({0.2, 1, 0.45})},
                                          {{7.1, 2.5, 3.1}, unit({-0.3, 0.1, 1})}};
  Context ctx;
  tet_edit::CutScratch scratch;
  TetMesh first_attempt;
  for (int attempt = 0; attempt < 2; ++attempt) {
    std::vector<uint32_t> region = a.region;
    tet_edit::BoundaryIndex index(a.tets);
    scratch.journal.begin(a.tets);
    for (const tet_edit::Plane& plane : planes) {
      std::vector<uint32_t> mine;
      for (uint32_t t = 0; t < a.tets.num_tets(); ++t)
        if (region[t] == 1) mine.push_back(t);
      auto cut = tet_edit::cut_region(a.tets, region, 1, plane, 1e-12, ctx, &mine, &index, &scratch);
      ASSERT_TRUE(cut.ok()) << cut.error().to_string();
      EXPECT_GT(cut->split_edges, 0u);
    }
    ASSERT_GT(a.tets.num_tets(), before.num_tets());
    ASSERT_GT(a.tets.boundary.size(), before.boundary.size());
    TetMesh rebuilt = a.tets;
    build_neighbors(rebuilt);
    EXPECT_EQ(rebuilt.neighbors, a.tets.neighbors);
    if (attempt == 0) {
      first_attempt = a.tets;
    } else {
      EXPECT_EQ(a.tets.tets, first_attempt.tets);
      EXPECT_EQ(a.tets.neighbors, first_attempt.neighbors);
    }
    scratch.journal.restore(a.tets);
    EXPECT_FALSE(scratch.journal.active);
    EXPECT_EQ(a.tets.positions, before.positions);
    EXPECT_EQ(a.tets.tets, before.tets);
    EXPECT_EQ(a.tets.neighbors, before.neighbors);
    EXPECT_EQ(a.tets.tet_labels, before.tet_labels);
    ASSERT_EQ(a.tets.boundary.size(), before.boundary.size());
    for (size_t i = 0; i < before.boundary.size(); ++i) {
      EXPECT_EQ(a.tets.boundary[i].tet, before.boundary[i].tet) << "record " << i;
      EXPECT_EQ(a.tets.boundary[i].local, before.boundary[i].local) << "record " << i;
    }
  }
  // Not active: cuts log nothing.
  auto cut = tet_edit::cut_region(a.tets, a.region, 1, planes[0], 1e-12, ctx, nullptr, nullptr, &scratch);
  ASSERT_TRUE(cut.ok());
  EXPECT_TRUE(scratch.journal.tets_before.empty() && scratch.journal.neighbors_before.empty());
}


}  // namespace
}  // namespace volseg
