// Stage 1 (paper §3.1): tetrahedralize the closed surface with TetGen into
// near-uniform tets, carry the face labels to the boundary faces, and split
// boundary tets whose faces carry different labels (Fig. 4).
#pragma once

#include <cstdint>
#include <string>

#include "volseg/context.h"
#include "volseg/mesh.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"

namespace volseg {

// The range front ends accept for radius_edge_ratio: below 1.1 TetGen's
// refinement may not terminate (the core refuses it); past 100 the bound
// limits next to nothing, so such a value is a slip.
constexpr double kMinRadiusEdgeRatio = 1.1;
constexpr double kMaxRadiusEdgeRatio = 100;

// Whether TetGen may refine the input surface (docs/method.md §3.1).
enum class TetgenBoundary {
  kAuto,    // decided per input from its edge lengths, slivers and walls (report.json says why);
            // -q and -Y race where that is unclear
  kRefine,  // -q: Steiner points on the surface, near-uniform tets up to it
  kKeep,    // -Y: the input triangles kept whole
};

struct DiscretizeOptions {
  uint64_t target_tets = 50'000;  // tets delivered (the splits included), within about 25%,
                                  // or the fewest the surface allows; used when max_edge_mm == 0
  double max_edge_mm = 0;         // > 0: tets of about this mean edge length instead
  double radius_edge_ratio = 1.6; // TetGen -q quality bound (>= 1.1)
  TetgenBoundary boundary = TetgenBoundary::kAuto;  // -q, -Y, or chosen per input
  // > 0: TetGen taking longer (wall time) fails (kTetrahedralizationFailed);
  // 0: automatic, 15 s + 10 x the expected time of TetGen's CPU time (4 x
  // that in wall time at most), then one retry with the other boundary
  // switch (TetGen 1.5 can loop forever or abort), and one rerun with a
  // recalibrated max volume if the count misses the target; < 0: none.
  // Enforced only with isolate.
  double timeout_s = 0;
  bool isolate = true;            // run TetGen in a child process (survives aborts, cancellable)
};

struct DiscretizeStats {
  uint64_t tetgen_tets = 0;      // tets TetGen produced
  uint64_t split_tets = 0;       // tets added by the multi-label split
  double tetgen_seconds = 0;     // wall time inside TetGen
  double split_seconds = 0;      // wall time of the multi-label split
  double max_volume_mm3 = 0;     // the -a bound given to TetGen
  uint64_t predicted_tets = 0;   // the count model's prediction (tetgen_plan.h) for the
                                 // attempt that made the first mesh
  std::string count_reason;      // TetGen's count against the band kept without a rerun,
                                 // and what followed (kept, rerun, refined in place)
  std::string tetgen_switches;   // TetGen's command line (without the dash) that succeeded
  int tetgen_attempts = 0;       // runs it took: > 1 after a retry, a race or a rerun
  std::string tetgen_boundary;   // "refine" (-q), "keep" (-Y), "race: keep won", ...
  std::string tetgen_choice_reason;  // the figures that decided it
  double discarded_seconds = 0;  // wall time of TetGen runs whose output was not used
  double race_loser_seconds = 0; // how long the race's other run ran beside the winner
  uint64_t surface_bound_tets = 0;  // > 0: the surface alone forces this many, the fewest
                                    // possible, more than asked (what was used)
  bool recalibrated = false;     // rerun with a max volume from the first run's count
  uint64_t interior_points = 0;  // points inserted into a kept mesh that was too small (-ri)
  std::string interior_points_reason;  // how many and why, or why none (empty: not needed)
};

struct Discretization {
  TetMesh tets;        // tet_labels set on tets with a boundary face, kNoLabel elsewhere
  DiscretizeStats stats;
};

// surface must have passed validate(). Labels: each tet with a boundary face
// gets that face's label; after the split no tet has two boundary faces with
// different labels.
Result<Discretization> discretize(const TriMesh& surface, const DiscretizeOptions& options,
                                  Context& ctx);

// TetGen alone, with the same switches and retries as discretize() (for
// benchmarks); stats_out, if given, gets the TetGen fields of the stats.
Result<TetMesh> run_tetgen(const TriMesh& surface, const DiscretizeOptions& options,
                           Context& ctx, DiscretizeStats* stats_out = nullptr);

}  // namespace volseg
