// The whole job: validate → discretize (§3.1) → partition (§3.2) → parts →
// smoothing (§3.3) → extraction refinement (§3.4) → verify.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "volseg/clearance.h"
#include "volseg/context.h"
#include "volseg/delivery.h"
#include "volseg/discretize.h"
#include "volseg/extract.h"
#include "volseg/mesh.h"
#include "volseg/outer_flips.h"
#include "volseg/partition.h"
#include "volseg/parts.h"
#include "volseg/regions.h"
#include "volseg/result.h"
#include "volseg/smooth.h"
#include "volseg/thickness.h"
#include "volseg/validate.h"
#include "volseg/verify.h"

namespace volseg {

struct SegmentOptions {
  ValidateOptions validate;
  DiscretizeOptions discretize;
  PartitionOptions partition;    // its min_thickness_mm follows smooth's (the thickness step; 0 here: off)
  bool smoothing = true;         // §3.3 interface smoothing (smooth.min_thickness_mm also sets
                                 // the threshold of the wall-thickness measure)
  SmoothOptions smooth;          // its seed is replaced by `seed` below
  double level_set_smooth_delta = 1e-3;  // with partition.interface = kLevelSet, smooth.delta is
                                         // raised to this (0: smooth.delta as given)
  uint32_t level_set_smooth_generations = 10;  // with kLevelSet, smooth.generations is lowered to
                                               // this (0: as given): the same area and folds
                                               // within 0.1 % (method.md "Smooth interfaces")
  ThicknessOptions thickness;    // Fig. 20 samples; min_thickness_mm follows smooth's
  bool extraction = true;        // §3.4: assembly order, directions, bi-splits of locked parts
  ExtractOptions extract;        // its search, split and peel limits
  VerifyOptions verify_options;  // tolerances of the final checks
  bool verify = true;            // run the independent checks on the final parts (check_partset)
  ClearanceOptions clearance;    // fit clearance, applied to the part surfaces after verify
  bool outer_flips = true;       // exact splits and coplanar flips of the parts' outer faces after
                                 // verify (outer_flips.h: the outer surface stays the input surface)
  uint64_t seed = 1;             // for every random choice of every stage (deterministic per seed)
};

struct StageTiming {
  std::string stage;  // "validate", "tetrahedralize", "partition", "parts", "thickness",
                      // "smooth", "extract", "verify", "outer_flips", "clearance"
  double seconds = 0;          // wall clock
  double cpu_seconds = 0;      // user + system CPU of this process, all its threads
  double child_cpu_seconds = 0;  // user + system CPU of the children that ended in it (TetGen)
};

struct Segmentation {
  AttributedMesh input;          // validated; inward components flipped
  ValidationReport validation;
  Regions regions;               // input-surface patches, one part each
  DiscretizeStats discretize;
  uint64_t tets = 0;                  // tets of the final tet mesh
  TetMesh tet_mesh;                   // the final tet mesh (PartSet::positions are its vertices)
  std::vector<uint32_t> tet_region;   // region id per tet
  PartitionStats partition;
  PartSet parts;
  SmoothStats smoothing;                      // empty when options.smoothing is off
  std::vector<ThicknessStats> thickness_before, thickness_after;  // per part, around smoothing
                                 // (after: re-measured on the final parts when extraction split)
  ExtractionPlan extraction;     // empty (no order) when options.extraction is off
  PartSetCheck check;            // filled when options.verify (on the exact parts, before clearance)
  OuterFlipStats outer_flips;    // options.outer_flips, after the check
  ClearanceReport clearance;     // applied when options.clearance.clearance_mm > 0
  std::vector<StageTiming> timings;
  std::vector<std::string> warnings;
  double total_seconds = 0;
};

// Switches every front end (CLI, service, bench) maps the same way.
// The thickness step on (it then follows smooth.min_thickness_mm) or off.
void set_thin_walls(SegmentOptions& options, bool on);
// The collapse after the plan: edges shorter than mm; 0 turns the whole step
// off, the relative length and the small-angle pass included.
void set_min_edge(SegmentOptions& options, double mm);

// Validation failures come back as the first problem's error (input errors);
// every stage checks ctx for cancellation.
Result<Segmentation> segment(AttributedMesh input, const SegmentOptions& options, Context& ctx);

// The volume the delivered parts add up to: the input's, less what the fit
// clearance took (clearance.h).
double delivered_volume_mm3(const Segmentation& seg);

// The delivered-file check (delivery.h) of seg's parts as written: against the
// volume they must add up to and with seg's input, whose own needles it counts
// apart. files[i] / bytes[i] hold seg.parts.parts[i].
DeliveryCheck check_delivered_files(const std::vector<std::filesystem::path>& files, const Segmentation& seg,
                                    DeliveryOptions options = {});
DeliveryCheck check_delivered_bytes(const std::vector<std::string_view>& bytes, const std::vector<std::string>& names,
                                    MeshFormat format, const Segmentation& seg, DeliveryOptions options = {});

// Peak resident set size so far, in MiB: the larger of this process's and of
// its largest finished child's (TetGen's), Linux; 0 elsewhere.
double peak_rss_mb();

}  // namespace volseg
