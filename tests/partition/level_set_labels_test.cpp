// The level-set interface (PartitionOptions::interface = kLevelSet): valid
// parts, and interfaces measurably smoother and closer to the spanning disks
// than the staircase, on the cap and the three-band sphere at 20k tets.
#include <cmath>

#include "partition/partition_support.h"
#include "volseg/metrics.h"
#include "volseg/pipeline.h"

namespace volseg::ptest {
namespace {


struct Figures {
  double area_over_disk = 0;  // interface area / |vector area| (the spanning plane polygons)
  double folds = 0, interior_folds = 0;  // area-weighted fractions of edges folding > 30°
  double thickness_ok = 0;
  double min_edge_mm = 0;
  bool verified = false;
};

Figures run_pipeline(const AttributedMesh& input, InterfaceMethod interface, bool smoothing,
                     uint32_t rim_levels = PartitionOptions{}.level_set_rim_levels) {
  SegmentOptions o;
  o.partition.level_set_rim_levels = rim_levels;
  o.discretize.target_tets = 20'000;
  o.partition.interface = interface;
  o.smoothing = smoothing;
  o.extraction = false;
  Context ctx;
  auto seg = segment(input, o, ctx);
  EXPECT_TRUE(seg.ok()) << seg.error().to_string();
  Figures f;
  if (!seg.ok()) return f;
  double area = 0, vector_area = 0, folds = 0, interior = 0;
  f.min_edge_mm = 1e9;
  for (const Interface& i : seg->parts.interfaces) {
    const FoldMetrics m = fold_metrics(seg->parts.positions, i.triangles, 30, o.smooth.min_thickness_mm);
    const double a = surface_metrics(seg->parts.positions, i.triangles).area_mm2;
    area += a;
    vector_area += a / m.flatness;
    folds += m.fold_fraction * a;
    interior += m.interior_fold_fraction * a;
    f.min_edge_mm = std::min(f.min_edge_mm, m.min_edge_mm);
  }
  f.area_over_disk = area / vector_area;
  f.folds = folds / area;
  f.interior_folds = interior / area;
  size_t ok = 0, n = 0;
  for (const ThicknessStats& t : seg->thickness_after)
    for (const ThicknessSample& s : t.samples)
      if (std::isfinite(s.thickness_mm)) ++n, ok += s.thickness_mm >= o.smooth.min_thickness_mm;
  f.thickness_ok = n ? static_cast<double>(ok) / n : 1;
  f.verified = seg->check.ok();
  std::printf("[ measure ] %s %s: area/disk %.4f, folds %.2f%% (interior %.2f%%), thickness ok %.4f, min edge %.3g mm\n",
              interface == InterfaceMethod::kLevelSet ? "level-set" : "staircase", smoothing ? "smoothed" : "raw",
              f.area_over_disk, 100 * f.folds, 100 * f.interior_folds, f.thickness_ok, f.min_edge_mm);
  return f;
}

TEST(PartitionLevelSet, CapPartsAreValidAndCutAlongTheLevelSet) {
  Case c = discretized_case(fixtures::sphere_with_cap(), 20'000);
  const double volume = total_volume(c.tets);
  PartitionOptions o;
  o.interface = InterfaceMethod::kLevelSet;
  Context ctx;
  auto p = partition(c.tets, c.surface, c.regions, o, ctx);
  ASSERT_TRUE(p.ok()) << p.error().to_string();
  expect_valid(c, *p);  // conforming, connected, manifold, volumes adding up
  EXPECT_NEAR(total_volume(c.tets), volume, 1e-9 * volume);
  EXPECT_GT(p->stats.level_set_cut_edges, 0u);
  EXPECT_EQ(p->stats.tets, c.tets.num_tets());
}

// The cut snaps a zero within 15 % of its edge of an end to that end (not
// 5 %, session 26): the sheet moves by at most 15 % of an edge, and the cut
// makes about two thirds of the vertices, so fewer small tets for stage 4's
// carving to cut through (the level-set cap and lion-300k back inside the
// asked size + 25 %, method-partition.md). The parts stay valid.
TEST(PartitionLevelSet, CutSnapsWithinFifteenPercentOfAnEdge) {
  Case fine = discretized_case(fixtures::sphere_with_cap(), 20'000);
  Case coarse = discretized_case(fixtures::sphere_with_cap(), 20'000);
  PartitionOptions o;
  o.interface = InterfaceMethod::kLevelSet;
  o.level_set_rim_levels = 0;  // the cut's own vertices only
  EXPECT_DOUBLE_EQ(o.level_set_snap_rel, 0.15);
  PartitionOptions five = o;
  five.level_set_snap_rel = 0.05;
  Context ctx;
  auto p = partition(fine.tets, fine.surface, fine.regions, o, ctx);
  auto q = partition(coarse.tets, coarse.surface, coarse.regions, five, ctx);
  ASSERT_TRUE(p.ok() && q.ok());
  expect_valid(fine, *p);
  std::printf("[ measure ] cap 20k, cut at 15 %%: %llu vertices, %llu ends snapped, %zu tets; at 5 %%: %llu, %llu, %zu\n",
              static_cast<unsigned long long>(p->stats.level_set_cut_edges),
              static_cast<unsigned long long>(p->stats.level_set_snapped), fine.tets.num_tets(),
              static_cast<unsigned long long>(q->stats.level_set_cut_edges),
              static_cast<unsigned long long>(q->stats.level_set_snapped), coarse.tets.num_tets());
  EXPECT_GT(p->stats.level_set_snapped, 2 * q->stats.level_set_snapped);
  EXPECT_LT(p->stats.level_set_cut_edges, 0.8 * static_cast<double>(q->stats.level_set_cut_edges));
  EXPECT_LT(fine.tets.num_tets(), coarse.tets.num_tets());
}

TEST(PartitionLevelSet, ThreeBandsAreValid) {
  Case c = discretized_case(test::three_band_sphere(), 20'000);
  PartitionOptions o;
  o.interface = InterfaceMethod::kLevelSet;
  Context ctx;
  auto p = partition(c.tets, c.surface, c.regions, o, ctx);
  ASSERT_TRUE(p.ok()) << p.error().to_string();
  ASSERT_EQ(c.regions.regions.size(), 3u);
  expect_valid(c, *p);
  // Deterministic: the same mesh and labels again.
  Case d = discretized_case(test::three_band_sphere(), 20'000);
  auto q = partition(d.tets, d.surface, d.regions, o, ctx);
  ASSERT_TRUE(q.ok());
  EXPECT_EQ(q->tet_region, p->tet_region);
  EXPECT_EQ(d.tets.positions, c.tets.positions);
}

TEST(PartitionLevelSet, NeedsTheHarmonicProposal) {
  Case c = discretized_case(fixtures::sphere_with_cap(), 5'000);
  PartitionOptions o;
  o.interface = InterfaceMethod::kLevelSet;
  o.method = ProposalMethod::kRbf;
  Context ctx;
  auto p = partition(c.tets, c.surface, c.regions, o, ctx);
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.error().code, ErrorCode::kInvalidOption);
}

// The figures of docs/method.md at 20k tets, with margin: the raw level set
// is already flatter than the staircase; after the DE (with the rim refined,
// the default) it is within 7 % (cap) and 11 % (bands) of the spanning disks,
// folds on at most 7.5 % of its area (the staircase: 21-22 %, the level set
// without rim refinement: 9.6-10.4 %), its interior barely folds, and walls,
// edges and checks hold. (At 50k tets the folds are 2.8-2.9 %: docs/method.md.)
TEST(PartitionLevelSet, SmoothedInterfacesBeatTheStaircase) {
  for (const AttributedMesh& input : {fixtures::sphere_with_cap(), test::three_band_sphere()}) {
    const bool cap = input.palette.entries.size() == 2;
    const Figures raw_stair = run_pipeline(input, InterfaceMethod::kStaircase, false);
    const Figures raw_level = run_pipeline(input, InterfaceMethod::kLevelSet, false);
    EXPECT_LT(raw_level.area_over_disk, raw_stair.area_over_disk - 0.2);
    EXPECT_LT(raw_level.folds, raw_stair.folds);
    const Figures stair = run_pipeline(input, InterfaceMethod::kStaircase, true);
    const Figures level = run_pipeline(input, InterfaceMethod::kLevelSet, true);
    EXPECT_TRUE(level.verified);
    EXPECT_LT(level.area_over_disk, stair.area_over_disk);
    EXPECT_LE(level.area_over_disk, cap ? 1.07 : 1.11);
    EXPECT_GT(stair.folds, 0.15);
    EXPECT_LE(level.folds, 0.075);
    EXPECT_LE(level.interior_folds, 0.03);
    EXPECT_GE(level.thickness_ok, 0.99);
    EXPECT_GE(level.min_edge_mm, 1e-3);
  }
}

// Without the rim refinement the ring of tet-sized triangles on the loop's
// zigzag folds: the refinement is what takes the folds below 7.5 % here.
TEST(PartitionLevelSet, RimRefinementTakesOutTheRimFolds) {
  const Figures plain = run_pipeline(fixtures::sphere_with_cap(), InterfaceMethod::kLevelSet, true, 0);
  const Figures refined = run_pipeline(fixtures::sphere_with_cap(), InterfaceMethod::kLevelSet, true, 1);
  EXPECT_GT(plain.folds, 0.08);
  EXPECT_LT(refined.folds, plain.folds - 0.025);
  EXPECT_TRUE(refined.verified);
}

// Level-set interfaces run the DE for at most level_set_smooth_generations (10)
// generations per outer iteration (smooth.generations: 10 since issue 25, 30
// before): each interface's evaluations are its iterations times NP (G + 1),
// the staircase keeps smooth.generations, and on the level set the fewer
// generations change the smoothed interface by less than 0.5 % of its area
// and 0.5 points of folds.
TEST(PartitionLevelSet, SmoothingRunsFewerGenerationsOnTheLevelSet) {
  struct Run {
    double area = 0, folds = 0;
    bool evaluations_match = false;
  };
  auto run = [](InterfaceMethod interface, uint32_t level_set_generations, uint32_t expect_generations) {
    SegmentOptions o;
    o.discretize.target_tets = 20'000;
    o.partition.interface = interface;
    o.level_set_smooth_generations = level_set_generations;
    o.extraction = false;
    Context ctx;
    auto seg = segment(fixtures::sphere_with_cap(), o, ctx);
    Run r;
    EXPECT_TRUE(seg.ok()) << seg.error().to_string();
    if (!seg.ok()) return r;
    EXPECT_TRUE(seg->check.ok());
    r.evaluations_match = !seg->smoothing.interfaces.empty();
    for (const InterfaceSmoothStats& i : seg->smoothing.interfaces)
      r.evaluations_match &= i.fitness_evaluations ==
                             uint64_t{i.iterations} * o.smooth.population * (expect_generations + 1);
    for (const Interface& i : seg->parts.interfaces) {
      const double a = surface_metrics(seg->parts.positions, i.triangles).area_mm2;
      r.area += a;
      r.folds += fold_metrics(seg->parts.positions, i.triangles, 30, o.smooth.min_thickness_mm).fold_fraction * a;
    }
    r.folds /= r.area;
    return r;
  };
  const Run fewer = run(InterfaceMethod::kLevelSet, SegmentOptions{}.level_set_smooth_generations, 10);
  const Run all = run(InterfaceMethod::kLevelSet, 0, SmoothOptions{}.generations);
  const Run stair = run(InterfaceMethod::kStaircase, SegmentOptions{}.level_set_smooth_generations, SmoothOptions{}.generations);
  EXPECT_EQ(SegmentOptions{}.level_set_smooth_generations, 10u);
  EXPECT_TRUE(fewer.evaluations_match);
  EXPECT_TRUE(all.evaluations_match);
  EXPECT_TRUE(stair.evaluations_match);
  EXPECT_NEAR(fewer.area, all.area, 0.005 * all.area);
  EXPECT_NEAR(fewer.folds, all.folds, 0.005);
  std::printf("[ measure ] level set, 10 / 30 generations: area %.2f / %.2f mm^2, folds %.2f%% / %.2f%%\n", fewer.area,
              all.area, 100 * fewer.folds, 100 * all.folds);
}

}  // namespace
}  // namespace volseg::ptest
