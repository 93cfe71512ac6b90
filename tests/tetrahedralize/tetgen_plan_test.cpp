// The choice of TetGen's switches and size (core/src/tetrahedralize/,
// docs/method.md §3.1): the figures that decide -q or -Y, the count the job
// delivers against the target, the surface-bound warning, and the race.
#include "tetrahedralize/tetgen_plan.h"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <string>

#include "cad_fixtures.h"
#include "detail/tetgen_runner.h"
#include "tetrahedralize/surface_features.h"
#include "volseg/discretize.h"
#include "volseg/fixtures.h"
#include "volseg/pipeline.h"

namespace volseg::tetra {
namespace {

bool no_children() {
  errno = 0;
  return ::waitpid(-1, nullptr, WNOHANG) == -1 && errno == ECHILD;
}

// A torus of square section 0.7 mm across, 24 segments of 5.2 mm around:
// coarse, thinner than the tets, and no corner below 8 deg.
TriMesh thin_ring() { return fixtures::torus_two_bands(20, 0.5, 24, 4).mesh; }

// discretize() with the defaults but the target.
Result<Discretization> discretize_for(const TriMesh& surface, uint64_t target_tets) {
  DiscretizeOptions o;
  o.target_tets = target_tets;
  Context ctx;
  return discretize(surface, o, ctx);
}

// TetGen's own count, grown by the usual split growth, within the target's band.
void expect_tetgen_count_in_band(size_t tetgen_tets, uint64_t target_tets) {
  const double n = static_cast<double>(tetgen_tets) * kSplitGrowth;
  EXPECT_GE(n, (1 - kCountTolerance) * static_cast<double>(target_tets)) << tetgen_tets;
  EXPECT_LE(n, (1 + kCountTolerance) * static_cast<double>(target_tets)) << tetgen_tets;
}

TEST(SurfaceFeatures, MeasuresEdgesAnglesAndCoarseArea) {
  const TriMesh sphere = fixtures::sphere_with_cap().mesh;
  const SurfaceFeatures f = measure_surface(sphere);
  EXPECT_NEAR(f.volume_mm3, 4.0 / 3 * M_PI * 25 * 25 * 25, 0.02 * f.volume_mm3);
  EXPECT_EQ(f.faces, sphere.triangles.size());
  EXPECT_GT(f.min_angle_deg, 30);  // a subdivided icosahedron
  EXPECT_EQ(f.sliver_faces, 0u);
  EXPECT_NEAR(area_fraction_coarser_than(f, 0), 1, 1e-12);
  EXPECT_NEAR(area_fraction_coarser_than(f, 2 * f.edge_max_mm), 0, 1e-12);
  const SurfaceFeatures needles = measure_surface(needle_box(20));
  EXPECT_LT(needles.min_angle_deg, kSliverAngleDeg);
  EXPECT_GT(needles.sliver_faces, needles.faces / 2);
}

TEST(BoundaryChoice, FineSurfaceKeptCoarseRefinedNeedlesRaced) {
  const SurfaceFeatures sphere = measure_surface(fixtures::sphere_with_cap().mesh);  // ~1.9 mm edges
  const SurfaceFeatures fine_sphere = measure_surface(fixtures::sphere_with_cap(25, 5).mesh);
  BoundaryChoice fine = choose_boundary(fine_sphere, 3.0);  // 20,480 faces of ~0.95 mm
  EXPECT_EQ(fine.boundary, Boundary::kKeep) << fine.reason;
  EXPECT_FALSE(fine.race);
  BoundaryChoice small = choose_boundary(sphere, 5.0);  // fine too, but only 5,120 faces
  EXPECT_EQ(small.boundary, Boundary::kRefine) << small.reason;
  EXPECT_FALSE(small.race);
  BoundaryChoice coarse = choose_boundary(sphere, 0.5);
  EXPECT_EQ(coarse.boundary, Boundary::kRefine) << coarse.reason;
  EXPECT_FALSE(coarse.race);
  EXPECT_NE(coarse.reason.find("refined (-q)"), std::string::npos) << coarse.reason;
  // Coarse and CAD-like: -q stalls at the small angles, so it is kept, no race.
  BoundaryChoice needles = choose_boundary(measure_surface(needle_box(20)), 1.0);
  EXPECT_EQ(needles.boundary, Boundary::kKeep) << needles.reason;
  EXPECT_FALSE(needles.race) << needles.reason;
  EXPECT_NE(needles.reason.find("refined (-r)"), std::string::npos) << needles.reason;
  // Coarse and thinner than a tet, without slivers: the choice is unclear, both race.
  BoundaryChoice thin = choose_boundary(measure_surface(thin_ring()), 1.5);
  EXPECT_TRUE(thin.race) << thin.reason;
  EXPECT_NE(thin.reason.find("race"), std::string::npos) << thin.reason;
}

// The torus fixture is a grid of planar quads, each split in two: every face
// is one of a coplanar pair. The cube's sides are flat too, but as patches of
// 128 faces, and the sphere has no coplanar neighbours.
TEST(SurfaceFeatures, CountsPlanarQuadsSplitInTwo) {
  const TriMesh torus = fixtures::torus_two_bands().mesh;
  EXPECT_EQ(measure_surface(torus).split_quad_faces, torus.triangles.size());
  EXPECT_EQ(measure_surface(fixtures::cube_six_colors(20, 8).mesh).split_quad_faces, 0u);
  EXPECT_EQ(measure_surface(fixtures::sphere_with_cap().mesh).split_quad_faces, 0u);
  // A bend across the diagonals (one vertex lifted by 0.1 mm) makes them real edges.
  TriMesh bent = fixtures::torus_two_bands(20, 7, 8, 4).mesh;
  const size_t pairs_before = measure_surface(bent).split_quad_faces;
  bent.positions[0][2] += 0.1;
  EXPECT_EQ(measure_surface(bent).split_quad_faces, pairs_before - 8)
      << "the 4 quads around vertex 0, two faces each";
}

// The torus at 300k tets (the bench row fixture-torus-300k: tet edge 1.19 mm
// for a = 0.1965 mm^3): before, -q was chosen and hung until its 69.5 s
// timeout, 92 % of the run thrown away. Now it is kept from the start; and a
// much coarser split-quad surface races instead of being kept.
TEST(BoundaryChoice, SplitQuadSurfaceKeptNotRefined) {
  const SurfaceFeatures torus = measure_surface(fixtures::torus_two_bands().mesh);
  ASSERT_LT(torus.faces, kKeepMinFaces);  // not kept as a fine surface
  for (double tet_edge : {1.19, 0.8, 2.0}) {
    BoundaryChoice c = choose_boundary(torus, tet_edge);
    EXPECT_EQ(c.boundary, Boundary::kKeep) << tet_edge << ": " << c.reason;
    EXPECT_FALSE(c.race) << c.reason;
    EXPECT_NE(c.reason.find("split in two"), std::string::npos) << c.reason;
  }
  BoundaryChoice coarse = choose_boundary(torus, 0.3);  // faces ~4.6x the tets
  EXPECT_TRUE(coarse.race) << coarse.reason;
  // A bent grid (no coplanar pairs) of the same shape stays refined at 1.19 mm.
  TriMesh bent = fixtures::torus_two_bands().mesh;
  for (size_t v = 0; v < bent.positions.size(); ++v)
    bent.positions[v][2] += 0.02 * static_cast<double>(v % 3);
  const SurfaceFeatures b = measure_surface(bent);
  EXPECT_LT(b.split_quad_faces, b.faces / 4);
  EXPECT_EQ(choose_boundary(b, 1.19).boundary, Boundary::kRefine);
}

// With the defaults the torus is tetrahedralized in one -Y attempt, nothing
// thrown away, within the target's band. At 55k tets -q loops for minutes on
// it (discretize_test's RetriesWhenTetGenHangs), so before, this run threw
// away the automatic timeout (25 s) before -Y.
TEST(DeliveredCount, SplitQuadTorusKeptInOneAttempt) {
  auto d = discretize_for(fixtures::torus_two_bands().mesh, 55'000);
  ASSERT_TRUE(d.ok()) << d.error().to_string();
  EXPECT_EQ(d->stats.tetgen_boundary, "keep") << d->stats.tetgen_choice_reason;
  EXPECT_EQ(d->stats.discarded_seconds, 0);
  EXPECT_EQ(d->stats.race_loser_seconds, 0);
  EXPECT_EQ(d->stats.tetgen_attempts, 1);
  expect_tetgen_count_in_band(d->stats.tetgen_tets, 55'000);
  EXPECT_TRUE(no_children());
}

// Few faces, but far finer than the tets and uneven (the collar's 0.13 mm
// edges beside 1 mm ones): kept, since -q would grade the tets down to the
// short edges. A uniform surface as much finer stays refined.
TEST(BoundaryChoice, UnevenFineSurfaceKeptUniformOneRefined) {
  const SurfaceFeatures collar = measure_surface(fixtures::dumbbell_with_collar().mesh);
  ASSERT_LT(collar.faces, kKeepMinFaces);
  BoundaryChoice c = choose_boundary(collar, 3.8);
  EXPECT_EQ(c.boundary, Boundary::kKeep) << c.reason;
  EXPECT_NE(c.reason.find("uneven"), std::string::npos) << c.reason;
  // Tets as fine as the median edge: not "much finer", but 63 % of the
  // collar's faces are split quads (its rings of revolution), so kept too.
  BoundaryChoice near = choose_boundary(collar, 2.0);
  EXPECT_EQ(near.boundary, Boundary::kKeep) << near.reason;
  EXPECT_NE(near.reason.find("split in two"), std::string::npos) << near.reason;
  const SurfaceFeatures sphere = measure_surface(fixtures::sphere_with_cap().mesh);
  EXPECT_EQ(choose_boundary(sphere, 7.0).boundary, Boundary::kRefine);  // uniform, 3.6x finer
}

// With the defaults, the collar at 20k gets the fewest tets its surface allows
// (-Y, no bound) and says so, where -q gave 120k at every bound; and there is
// no rerun that would only coarsen the interior.
TEST(DeliveredCount, UnevenFineSurfaceGetsTheFewestWithoutARerun) {
  auto d = discretize_for(fixtures::dumbbell_with_collar().mesh, 20'000);
  ASSERT_TRUE(d.ok()) << d.error().to_string();
  EXPECT_EQ(d->stats.tetgen_boundary, "keep");
  EXPECT_FALSE(d->stats.recalibrated);
  EXPECT_EQ(d->stats.discarded_seconds, 0);
  EXPECT_LT(d->stats.tetgen_tets, 40'000u);
}

TEST(CountModel, MaxVolumeInvertsThePrediction) {
  const SurfaceFeatures f = measure_surface(fixtures::sphere_with_cap().mesh);
  for (Boundary b : {Boundary::kRefine, Boundary::kKeep})
    for (double wanted : {40e3, 200e3}) {
      const double a = max_volume_for(b, f, wanted, 1.6);
      ASSERT_GT(a, 0);
      EXPECT_NEAR(predicted_tets(b, f, a, 1.6) / wanted, 1, 0.01) << boundary_name(b);
    }
  // Below what the kept surface alone forces: no volume bound at all.
  EXPECT_EQ(max_volume_for(Boundary::kKeep, f, 0.5 * surface_bound_tets(f, 1.6), 1.6), 0);
  // A run that gave twice the model's count asks for a larger bound next.
  const double a1 = max_volume_for(Boundary::kRefine, f, 100e3, 1.6);
  EXPECT_GT(recalibrated_max_volume(Boundary::kRefine, f, a1, 200e3, 100e3, 1.6), 1.5 * a1);
}

// TetGen's own count, through discretize's PLC, at the bound the model gives
// for `wanted` tets with radius-edge bound `ratio` (-q, refine).
double tetgen_count_at_model_bound(const TriMesh& surface, double wanted, double ratio) {
  const SurfaceFeatures f = measure_surface(surface);
  const double a = max_volume_for(Boundary::kRefine, f, wanted, ratio);
  char sw[64];
  std::snprintf(sw, sizeof sw, "pq%.4fa%.6eJnzQ", ratio, a);
  detail::TetgenRequest req;
  req.switches = sw;
  req.timeout_s = 60;
  Context ctx;
  auto out = detail::run_tetgen_raw(surface, req, ctx);
  EXPECT_TRUE(out.ok()) << sw << ": " << out.error().to_string();
  return out.ok() ? static_cast<double>(out->tets.size() / 4) : 0;
}

// The refine model against TetGen on the two refined fixtures at 100k tets:
// within +-20 % at the benchmark's radius-edge 2.0, whose dependence on the
// bound was refitted (measured: sphere 0.98, cube 0.96), and on the sphere
// at the default 1.6 (0.88; docs/method.md §3.1 "Size"). Not the cube at
// 1.6: its count jumps there (66k tets at a = 0.3, 69k at 0.275, 116k at
// 0.2), and 0.69 is what the model gets. The old exponents (the bulk alone
// scaled by (1.6/q)^1.3) gave the bench's raw knot 0.79 at 2.0, which is why
// its 400k row reran.
TEST(CountModel, PredictionWithinTwentyPercentOnTheFixtures) {
  const TriMesh sphere = fixtures::sphere_with_cap().mesh;
  const TriMesh cube = fixtures::cube_six_colors().mesh;
  const double s16 = tetgen_count_at_model_bound(sphere, 100e3, 1.6);
  EXPECT_NEAR(s16 / 100e3, 1, 0.2) << "sphere at 1.6: " << s16;
  const double s20 = tetgen_count_at_model_bound(sphere, 100e3, 2.0);
  EXPECT_NEAR(s20 / 100e3, 1, 0.2) << "sphere at 2.0: " << s20;
  const double c20 = tetgen_count_at_model_bound(cube, 100e3, 2.0);
  EXPECT_NEAR(c20 / 100e3, 1, 0.2) << "cube at 2.0: " << c20;
}

// A count short of the one aimed at but inside the band is kept: no rerun,
// nothing thrown away. The band edges, then a real run where TetGen comes
// out under the model's prediction but within the band.
TEST(DeliveredCount, ShortCountInsideTheBandIsNotRerun) {
  const double wanted = 100e3;
  EXPECT_FALSE(count_needs_rerun(0.83 * wanted, wanted));
  EXPECT_TRUE(count_needs_rerun(0.82 * wanted, wanted));
  EXPECT_FALSE(count_needs_rerun(1.37 * wanted, wanted));
  EXPECT_TRUE(count_needs_rerun(1.38 * wanted, wanted));
  EXPECT_FALSE(count_needs_rerun(wanted, wanted));

  DiscretizeOptions o;
  o.target_tets = 110'000;
  o.radius_edge_ratio = 2.0;
  Context ctx;
  auto d = discretize(fixtures::cube_six_colors().mesh, o, ctx);
  ASSERT_TRUE(d.ok()) << d.error().to_string();
  ASSERT_EQ(d->stats.tetgen_boundary, "refine") << d->stats.tetgen_choice_reason;
  ASSERT_GT(d->stats.predicted_tets, 0u);
  // Short of the prediction (TetGen's count at this bound, measured: 0.96x) ...
  EXPECT_LT(d->stats.tetgen_tets, d->stats.predicted_tets);
  // ... but within the band, so kept as it is.
  EXPECT_FALSE(count_needs_rerun(static_cast<double>(d->stats.tetgen_tets),
                                 static_cast<double>(o.target_tets) / kSplitGrowth));
  EXPECT_EQ(d->stats.tetgen_attempts, 1);
  EXPECT_FALSE(d->stats.recalibrated);
  EXPECT_EQ(d->stats.discarded_seconds, 0);
  expect_tetgen_count_in_band(d->stats.tetgen_tets, o.target_tets);
  for (const auto& w : ctx.warnings()) EXPECT_EQ(w.find("TetGen made"), std::string::npos) << w;
  // report.json says why: the count, the band, and that it was kept.
  EXPECT_NE(d->stats.count_reason.find("inside, kept as it is"), std::string::npos)
      << d->stats.count_reason;
}

// The tets segment() delivers (the splits included) against the target.
void expect_delivered_near(const AttributedMesh& model, uint64_t target, const char* name) {
  SegmentOptions o;
  o.discretize.target_tets = target;
  Context ctx;
  auto seg = segment(model, o, ctx);
  ASSERT_TRUE(seg.ok()) << name << ": " << seg.error().to_string();
  const double ratio = static_cast<double>(seg->tets) / static_cast<double>(target);
  EXPECT_GE(ratio, 1 - kCountTolerance) << name << " " << target << ": " << seg->tets << " tets, -"
                                        << seg->discretize.tetgen_switches;
  EXPECT_LE(ratio, 1 + kCountTolerance) << name << " " << target << ": " << seg->tets << " tets, -"
                                        << seg->discretize.tetgen_switches;
  EXPECT_FALSE(seg->discretize.tetgen_choice_reason.empty());
}

TEST(DeliveredCount, WithinTheToleranceOfTheTarget) {
  // A coarse surface (refined) at two targets, and one finer than the tets (kept).
  const AttributedMesh cap = fixtures::sphere_with_cap();
  expect_delivered_near(cap, 20'000, "sphere_with_cap");
  expect_delivered_near(cap, 60'000, "sphere_with_cap");
  expect_delivered_near(fixtures::sphere_with_cap(25, 5), 40'000, "sphere_with_cap, 20k faces");
}

TEST(DeliveredCount, SurfaceFinerThanAskedGivesTheFewestAndSaysSo) {
  const TriMesh fine = fixtures::sphere_with_cap(25, 5).mesh;  // 20,480 faces
  DiscretizeOptions o;
  o.target_tets = 5'000;
  Context ctx;
  auto d = discretize(fine, o, ctx);
  ASSERT_TRUE(d.ok()) << d.error().to_string();
  EXPECT_EQ(d->stats.tetgen_boundary, "keep");
  expect_surface_bound_used_and_said(*d, ctx);
}

TEST(Race, ThinCoarseSurfaceRacesBothAndKeepsOneValidMesh) {
  DiscretizeOptions o;
  o.target_tets = 1'000;
  Context ctx;
  auto d = discretize(thin_ring(), o, ctx);
  ASSERT_TRUE(d.ok()) << d.error().to_string();
  EXPECT_EQ(d->stats.tetgen_boundary.rfind("race: ", 0), 0u) << d->stats.tetgen_boundary;
  EXPECT_GE(d->stats.tetgen_attempts, 2);
  EXPECT_TRUE(no_children());
}

// The needle box is CAD-like: kept without a race (nothing thrown away).
TEST(DeliveredCount, NeedleSurfaceKeptWithoutARace) {
  auto d = discretize_for(needle_box(30), 20'000);
  ASSERT_TRUE(d.ok()) << d.error().to_string();
  EXPECT_EQ(d->stats.tetgen_boundary, "keep");
  EXPECT_EQ(d->stats.race_loser_seconds, 0);
  EXPECT_EQ(d->stats.discarded_seconds, 0);
  EXPECT_TRUE(no_children());
}

// A kept surface much coarser than the tets (a cube of 10 mm faces, 20k tets
// asked): -Y's first mesh comes out small, since points near the big kept
// faces would encroach on them. That mesh is refined (-r) to the size, not
// thrown away and rerun; the boundary still maps to the input faces.
TEST(DeliveredCount, SmallKeptMeshRefinedNotRerun) {
  const TriMesh cube = fixtures::cube_six_colors(20, 8).mesh;
  DiscretizeOptions o;
  o.target_tets = 20'000;
  o.boundary = TetgenBoundary::kKeep;
  Context ctx;
  auto d = discretize(cube, o, ctx);
  ASSERT_TRUE(d.ok()) << d.error().to_string();
  EXPECT_TRUE(d->stats.recalibrated);
  // -r (the first mesh refined), by the volume bound only, the boundary kept.
  EXPECT_EQ(d->stats.tetgen_switches.rfind("ra", 0), 0u) << d->stats.tetgen_switches;
  EXPECT_NE(d->stats.tetgen_switches.find('Y'), std::string::npos) << d->stats.tetgen_switches;
  EXPECT_EQ(d->stats.discarded_seconds, 0);
  expect_tetgen_count_in_band(d->stats.tetgen_tets, o.target_tets);
  // The kept boundary: exactly the input's triangles.
  EXPECT_EQ(d->tets.boundary.size(), cube.triangles.size());
  EXPECT_TRUE(no_children());
}

TEST(Race, FirstGoodOutputWinsAndTheOtherIsKilled) {
  const TriMesh cap = fixtures::sphere_with_cap().mesh;
  detail::TetgenRequest slow, quick;
  slow.switches = "pq1.6a1e-3JnzQ";  // millions of tets: minutes
  quick.switches = "pq1.6a5JnzQ";
  Context ctx;
  auto r = detail::run_tetgen_race(cap, slow, quick, [](const detail::TetgenOutput&) { return true; }, ctx);
  ASSERT_TRUE(r.output.ok()) << r.output.error().to_string();
  EXPECT_EQ(r.winner, 1);
  EXPECT_NE(r.loser_error[0].find("stopped"), std::string::npos) << r.loser_error[0];
  EXPECT_LT(r.seconds[0], 30);
  EXPECT_TRUE(no_children());
  // An output that is not good waits for the other; if that one fails, it is kept.
  detail::TetgenRequest broken = quick;
  broken.switches = "pq1.6a5JnzQ";
  broken.timeout_s = 1e-3;  // fails at once
  auto only_bad = detail::run_tetgen_race(
      cap, broken, quick, [](const detail::TetgenOutput&) { return false; }, ctx);
  ASSERT_TRUE(only_bad.output.ok()) << only_bad.output.error().to_string();
  EXPECT_EQ(only_bad.winner, 1);
  EXPECT_NE(only_bad.loser_error[0].find("timeout"), std::string::npos) << only_bad.loser_error[0];
  EXPECT_TRUE(no_children());
}

}  // namespace
}  // namespace volseg::tetra
