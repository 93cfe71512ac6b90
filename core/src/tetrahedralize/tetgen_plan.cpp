#include "tetrahedralize/tetgen_plan.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace volseg::tetra {
namespace {

// Fitted to TetGen 1.5 counts (docs/method.md §3.1, "Size"). At radius-edge
// 1.6 (the default) as before: the sphere, cube, torus and dumbbell fixtures
// and CGAL's elephant, fandisk and knot1 at 50k..1M tets. The dependence on
// q was refitted on 2026-12-24 from 84 runs through discretize's own PLC
// (the sphere and cube fixtures, the benchmark's raw elephant and knot, at
// 1.6 and 2.0, 2k-2M tets). The old exponents (the bulk alone x
// (1.6/q)^1.3) put the raw knot at 2.0 at 0.77-0.98 of the prediction, and
// scaling-knot-400k (287,509 for 363,636) reran. Of the fits of the form
// kBulk (1.6/q)^p V/a + kSkin (1.6/q)^s S/a^(2/3), the one at 2.0 here keeps
// the 12 refined benchmark rows farthest inside the band that is not rerun
// and, with each row's growth after TetGen (up to x1.22 on the raw elephant
// at 100k, x1.32 on the knot at 400k), inside the target +-25 %: measured at
// the chosen bounds 0.84-1.21 of the count aimed at (the knot at 400k 0.84,
// the elephant at 100k 1.09). No fit does much better: TetGen's count is not
// smooth in the bound (the sphere at 1.6: 16.8k tets at a = 10, 26k at 8.5,
// 55k at 5.5; the cube at 1.6: 66k at 0.3, 74k at 0.247, 116k at 0.2), and
// at 2.0 the sphere comes out above the prediction (up to 1.5x) where the
// knot comes out below it (down to 0.82x; before 0.77x).
constexpr double kBulk = 1.44;
constexpr double kSkin = 10.26;
constexpr double kRatioRef = 1.6;
constexpr double kBulkRatioPower = 1.67;
constexpr double kSkinRatioPower = 0.2;
constexpr double kKeepPerFace = 3.8;  // / ratio: 2.4-3.2 per face at 1.6, 1.9-2.6 at 2.0
constexpr double kKeepNorm = 1.1;     // p of the p-norm joining surface and bulk
constexpr double kKeepBulk = 1.6;     // -Y's bulk: within 5% on the armadillo at 240k-1.26M

double bulk(const SurfaceFeatures& f, double a) { return a > 0 ? kKeepBulk * f.volume_mm3 / a : 0; }

// The count for a = x^-3 of the refine model, increasing in x.
double refine_count(const SurfaceFeatures& f, double x, double ratio) {
  return kBulk * std::pow(kRatioRef / ratio, kBulkRatioPower) * f.volume_mm3 * x * x * x +
         kSkin * std::pow(kRatioRef / ratio, kSkinRatioPower) * f.area_mm2 * x * x;
}

double p_norm(double s, double b) {
  return std::pow(std::pow(s, kKeepNorm) + std::pow(b, kKeepNorm), 1 / kKeepNorm);
}

// The bulk count that joined with surface count s gives n: inverse of p_norm.
double bulk_for(double n, double s) {
  const double r = std::pow(n, kKeepNorm) - std::pow(s, kKeepNorm);
  return r > 0 ? std::pow(r, 1 / kKeepNorm) : 0;
}

// A keep run's max volume for `wanted` given the surface's own count s: 0
// (no bound) when the bulk would add under a tenth of s.
double keep_volume(const SurfaceFeatures& f, double s, double wanted) {
  const double b = bulk_for(wanted, s);
  if (b < 0.1 * s || b <= 0) return 0;
  return kKeepBulk * f.volume_mm3 / b;
}

}  // namespace

const char* boundary_name(Boundary b) { return b == Boundary::kKeep ? "keep" : "refine"; }

bool count_needs_rerun(double tets, double wanted) {
  return tets > kRerunOver * wanted || tets < kRerunUnder * wanted;
}

double tet_edge_for(double a) { return std::cbrt(6 * std::sqrt(2.0) * a); }

double surface_bound_tets(const SurfaceFeatures& f, double ratio) {
  return kKeepPerFace / ratio * static_cast<double>(f.faces);
}

double predicted_tets(Boundary b, const SurfaceFeatures& f, double a, double ratio) {
  if (b == Boundary::kKeep) return p_norm(surface_bound_tets(f, ratio), bulk(f, a));
  if (a <= 0) return 0;  // refine without a bound: not used
  return refine_count(f, 1 / std::cbrt(a), ratio);
}

double max_volume_for(Boundary b, const SurfaceFeatures& f, double wanted, double ratio) {
  if (b == Boundary::kKeep) return keep_volume(f, surface_bound_tets(f, ratio), wanted);
  // x = a^(-1/3): bisect the increasing cubic.
  double lo = 0, hi = 1;
  while (refine_count(f, hi, ratio) < wanted && hi < 1e12) hi *= 2;
  for (int i = 0; i < 200 && hi - lo > 1e-12 * hi; ++i) {
    double mid = 0.5 * (lo + hi);
    (refine_count(f, mid, ratio) < wanted ? lo : hi) = mid;
  }
  return 1 / (hi * hi * hi);
}

double recalibrated_max_volume(Boundary b, const SurfaceFeatures& f, double a1, double n1,
                               double wanted, double ratio) {
  // Scale the model by what it missed at a1, then solve at that scale.
  const double scale = n1 / std::max(1.0, predicted_tets(b, f, a1, ratio));
  return max_volume_for(b, f, wanted / std::max(scale, 1e-3), ratio);
}

BoundaryChoice choose_boundary(const SurfaceFeatures& f, double tet_edge_mm) {
  BoundaryChoice c;
  c.coarse_fraction = area_fraction_coarser_than(f, kCoarseEdges * tet_edge_mm);
  const double sliver_fraction =
      f.faces > 0 ? static_cast<double>(f.sliver_faces) / static_cast<double>(f.faces) : 0;
  const bool cad = sliver_fraction >= kCadSliverFraction || f.min_angle_deg < kNeedleAngleDeg;
  const bool thin = f.thin_mm > 0 && f.thin_mm < tet_edge_mm;
  const bool split_quads =
      static_cast<double>(f.split_quad_faces) >= kSplitQuadFraction * static_cast<double>(f.faces) &&
      f.faces > 0;
  char buf[512];
  const bool much_finer = f.edge_median_mm * kKeepEdgeRatio < tet_edge_mm &&
                          f.edge_min_mm * kKeepEdgeSpread < f.edge_median_mm;
  if (c.coarse_fraction <= kKeepCoarseFraction && (f.faces >= kKeepMinFaces || much_finer)) {
    c.boundary = Boundary::kKeep;
    char why[160];
    if (f.faces >= kKeepMinFaces)
      std::snprintf(why, sizeof why, "the surface is as fine as the tets");
    else
      std::snprintf(why, sizeof why,
                    "its edges (%.3g mm, median %.3g mm) are far finer than the tets and "
                    "uneven: -q would grade the tets down to the shortest",
                    f.edge_min_mm, f.edge_median_mm);
    std::snprintf(buf, sizeof buf,
                  "%.1f%% of the area is in faces longer than %.2gx the tet edge %.3g mm and %s, "
                  "so it is kept (-Y); refining it would only add tets and time",
                  100 * c.coarse_fraction, kCoarseEdges, tet_edge_mm, why);
  } else if (cad) {
    c.boundary = Boundary::kKeep;
    std::snprintf(buf, sizeof buf,
                  "%.1f%% of the area is in faces longer than %.2gx the tet edge %.3g mm (refine), "
                  "but %zu faces (%.2f%%) have a corner below %.0f deg (smallest %.2g deg), where "
                  "TetGen's boundary refinement stalls: kept (-Y), its mesh refined (-r) to the size",
                  100 * c.coarse_fraction, kCoarseEdges, tet_edge_mm, f.sliver_faces,
                  100 * sliver_fraction, kSliverAngleDeg, f.min_angle_deg);
  } else if (thin) {
    c.boundary = Boundary::kRefine;
    c.race = true;
    std::snprintf(buf, sizeof buf,
                  "%.1f%% of the area is in faces longer than %.2gx the tet edge %.3g mm (refine), "
                  "but the walls look thinner than a tet (4V/S %.3g mm): TetGen's boundary "
                  "refinement may stall there, so -q and -Y race",
                  100 * c.coarse_fraction, kCoarseEdges, tet_edge_mm, f.thin_mm);
  } else if (split_quads) {
    c.race = f.edge_median_mm > kSplitQuadKeepEdges * tet_edge_mm;
    c.boundary = c.race ? Boundary::kRefine : Boundary::kKeep;
    std::snprintf(buf, sizeof buf,
                  "%.1f%% of the area is in faces longer than %.2gx the tet edge %.3g mm (refine), "
                  "but %zu of %zu faces are planar quads split in two, whose diagonals TetGen's "
                  "-q keeps as segments between coplanar facets and can refine forever: %s",
                  100 * c.coarse_fraction, kCoarseEdges, tet_edge_mm, f.split_quad_faces, f.faces,
                  c.race ? "the faces are much coarser than the tets (median edge), so -q and -Y race"
                         : "kept (-Y), its mesh refined (-r) to the size if small");
  } else if (c.coarse_fraction <= kKeepCoarseFraction) {
    c.boundary = Boundary::kRefine;
    std::snprintf(buf, sizeof buf,
                  "%.1f%% of the area is in faces longer than %.2gx the tet edge %.3g mm, but only "
                  "%zu faces (under %zu): refined (-q), which adds few tets to so small a surface",
                  100 * c.coarse_fraction, kCoarseEdges, tet_edge_mm, f.faces, kKeepMinFaces);
  } else {
    c.boundary = Boundary::kRefine;
    std::snprintf(buf, sizeof buf,
                  "%.1f%% of the area is in faces longer than %.2gx the tet edge %.3g mm, and no "
                  "slivers (smallest corner %.2g deg): the surface is refined (-q) to the tet size",
                  100 * c.coarse_fraction, kCoarseEdges, tet_edge_mm, f.min_angle_deg);
  }
  c.reason = buf;
  return c;
}

}  // namespace volseg::tetra
