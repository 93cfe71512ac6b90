// TetGen's switches and max volume for one input (docs/method.md §3.1):
// whether to refine the boundary (-q) or keep it as it is (-Y), or to race
// both, and the -a bound that gives the tet count asked for. Plain functions
// of the measured surface (surface_features.h); discretize.cpp runs them.
#pragma once

#include <cstdint>
#include <string>

#include "tetrahedralize/surface_features.h"

namespace volseg::tetra {

enum class Boundary {
  kRefine,  // -q: TetGen may put Steiner points on the surface (near-uniform tets)
  kKeep,    // -Y: the input triangles are kept whole (no boundary refinement)
};

const char* boundary_name(Boundary b);  // "refine" / "keep"

// What the job delivers over what TetGen makes: the multi-label split (Fig. 4),
// the partition's repairs and stage 4's carvings and cuts. The median of
// delivered / TetGen over the 26 committed benchmark runs (1.00-1.52).
constexpr double kSplitGrowth = 1.1;
// The delivered count is wanted within this fraction of the target.
constexpr double kCountTolerance = 0.25;
// TetGen is rerun (once) only when its own count, before any growth, is
// outside the target +-kCountTolerance: the growth that follows only adds
// tets (x1.00-1.52), and inside that band a rerun costs a whole TetGen run
// (on the quick start's sample 43% of the job) for a count likely in range
// already. Where the count is set by the surface's triangles it barely
// answers the bound either (the sample: a 1.41x larger bound for 9% fewer
// tets), so a rerun there would only coarsen the interior (the sample's
// stage 4 went from 3 splits without carving to 14).
constexpr double kRerunOver = kSplitGrowth * (1 + kCountTolerance);   // x the count aimed at
constexpr double kRerunUnder = kSplitGrowth * (1 - kCountTolerance);  // x the count aimed at

// Whether TetGen's own count `tets`, for `wanted` (the target over
// kSplitGrowth), calls for a rerun: outside [kRerunUnder, kRerunOver] x
// wanted. A short count inside that band is kept as it is.
bool count_needs_rerun(double tets, double wanted);

// TetGen's tet count for max volume a (mm^3) with radius-edge bound `ratio`;
// a == 0 means no volume bound.
//   refine: kBulk V / a + kSkin S / a^(2/3) (the bulk plus the graded layer at
//           the surface), the bulk scaled by (1.6 / ratio)^1.67 and the
//           skin by (1.6 / ratio)^0.2;
//   keep:   (N0^p + (kKeepBulk V / a)^p)^(1/p), N0 = kKeepPerFace / ratio * F the
//           tets the kept surface alone forces (measured: -pYq, no -a).
double predicted_tets(Boundary b, const SurfaceFeatures& f, double a, double ratio);

// The fewest tets TetGen gives with the surface kept (-pYq without -a), predicted.
double surface_bound_tets(const SurfaceFeatures& f, double ratio);

// The max volume with predicted_tets(b, f, a, ratio) = wanted; 0 when the
// kept surface alone forces about that many (no -a: the fewest available).
double max_volume_for(Boundary b, const SurfaceFeatures& f, double wanted, double ratio);

// The max volume for `wanted` after a run with bound a1 (0: none) gave n1
// tets: the model scaled by n1 / its prediction at a1, solved for `wanted`.
// 0 (keep) when the kept surface alone gives about `wanted` or more.
double recalibrated_max_volume(Boundary b, const SurfaceFeatures& f, double a1, double n1,
                               double wanted, double ratio);

// Mean edge of regular tets of volume a: (6 sqrt 2 a)^(1/3).
double tet_edge_for(double a);

struct BoundaryChoice {
  Boundary boundary = Boundary::kRefine;  // the one to run (or prefer, when racing)
  bool race = false;          // unclear: run -q and -Y at once, keep the first good one
  std::string reason;         // for report.json: which figures decided
  double coarse_fraction = 0; // area fraction in faces longer than kCoarseEdges x the tet edge
};

// A face is coarse when its longest edge exceeds this many tet edges.
constexpr double kCoarseEdges = 1.5;
// Keep (-Y) when at most this fraction of the area is coarse, and the surface
// has at least kKeepMinFaces faces: below that, -q's boundary refinement adds
// few tets (the sphere fixture's 5,120 faces land within 30% of 20k-100k with
// -q), and -Y's flat tets at the surface gave stage 4's exact cuts vertices
// that fall together in float32 (the CLI's sphere at 15k: 4 degenerate faces).
constexpr double kKeepCoarseFraction = 0.25;
constexpr size_t kKeepMinFaces = 20'000;
// ... or when the median face edge is under the tet edge over kKeepEdgeRatio
// and the shortest edge under the median over kKeepEdgeSpread: -q then grades
// the tets down to the surface's short edges whatever the bound (the collar
// fixture, 9,504 faces, edges 0.13-1.85 mm, median 1 mm, for tets of 3.8 mm:
// 120k tets from -q at every bound from 6.5 to 92 mm^3, 26k from -Y, for 18k
// wanted). A uniform surface meets the radius-edge bound as it is, so -q adds
// nothing over -Y there (the sphere, edges 1.73-1.96 mm: 10,939 tets either
// way without a bound) and keeps its near-uniform tets at the surface.
constexpr double kKeepEdgeRatio = 3;
constexpr double kKeepEdgeSpread = 4;
// CAD-like: at least this fraction of the faces are slivers (a corner below
// kSliverAngleDeg), or any corner below kNeedleAngleDeg.
constexpr double kCadSliverFraction = 0.01;
constexpr double kNeedleAngleDeg = 1;

// Split quads (SurfaceFeatures::split_quad_faces): when at least this fraction
// of the faces are planar quads split in two, -q is not tried first. The
// torus fixture (96 x 32 quads, all split; 300k tets asked, a = 0.1965 mm^3):
// -q ran into the 69.5 s automatic timeout in "splitting bad quality tets"
// (TetGen keeps the 3,072 diagonals as segments between coplanar facets and
// needs 181 Steiner points to recover them), where -Y made 255,704 tets in
// 3 s. Run alone, that -q took over 19 s of CPU (and was stopped) at
// a = 0.1965, 0.21 and 0.23, and 3.6 s at 0.17-0.19: no bound is known to
// be safe; at 55k tets it loops for minutes (discretize_test). At those
// three bounds it takes 2.1 s with one facet per quad (one marker: TetGen
// merges the pair) and 2.6 s with the vertices moved by up to 1 um (no pair
// coplanar any more): the coplanar facets are the cause. A large flat region (the cube's sides, patches of 128 faces) does
// not count: -q runs there in one attempt.
constexpr double kSplitQuadFraction = 0.25;
// ... kept (-Y) when the median edge is at most this many tet edges (the
// torus at 300k: 1.37 mm against 1.19 mm), raced otherwise: kept faces much
// coarser than the tets leave as coarse tets at the surface, and -q may
// finish there.
constexpr double kSplitQuadKeepEdges = 2;

// From the surface and the tet edge the target asks for.
BoundaryChoice choose_boundary(const SurfaceFeatures& f, double tet_edge_mm);

}  // namespace volseg::tetra
