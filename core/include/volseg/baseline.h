// The benchmark's baseline and the quality figures both methods are judged by
// (bench/README.md).
//
// The baseline is what slicers' paint-depth approach amounts to: every tet of
// the plain TetGen mesh takes the label of the input face nearest to its
// centroid; no multi-label split, no partition cleanup, no smoothing, no
// extraction refinement. Its parts are the face-connected groups of tets of
// one label, extracted and measured exactly like volseg's.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "volseg/context.h"
#include "volseg/mesh.h"
#include "volseg/parts.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"
#include "volseg/thickness.h"
#include "volseg/verify.h"

namespace volseg {

struct BaselineOptions {
  ThicknessOptions thickness;  // wall-thickness samples and the minimum they are held to
  VerifyOptions verify;        // tolerances of check_partset
  bool parallel = true;        // TBB over tets for the nearest-face queries (same labels either way)
};

struct Baseline {
  TetMesh tet_mesh;                         // the TetGen mesh it was given, unchanged
  std::vector<uint32_t> tet_label;          // label of the nearest input face, per tet
  std::vector<uint32_t> tet_region;         // face-connected single-label group, per tet
  PartSet parts;                            // one part per group
  std::vector<ThicknessStats> thickness;    // per part
  PartSetCheck check;
  double label_seconds = 0, parts_seconds = 0, thickness_seconds = 0, verify_seconds = 0;
};

// tets: run_tetgen() of the validated input (boundary records included);
// input: the validated, labelled surface. Fails with kInvalidOption when the
// tet mesh has no tets or the input no faces, kInternal if CGAL fails, and
// passes on extract_parts' and measure_thickness' errors and ctx's.
Result<Baseline> nearest_face_baseline(TetMesh tets, const TriMesh& input,
                                       const BaselineOptions& options, Context& ctx);

// Figures of one part set, the same for volseg and the baseline.
struct QualityFigures {
  size_t parts = 0;
  size_t interfaces = 0;
  double attribute_conformance = 0;  // PartSetCheck::conformance (1 = every input face's area
                                     // lands on parts of its own label)
  double relative_volume_error = 0;  // |sum of part volumes - input volume| / input volume
  size_t watertight_parts = 0;       // closed, edge- and vertex-manifold, consistently oriented
  size_t connected_parts = 0;        // one positive shell
  size_t valid_parts = 0;            // PartCheck::ok(): all of the above, single label, no
                                     // self-intersection
  bool verified = false;             // PartSetCheck::ok(): every independent check passed
  std::string message;               // the first failed check
  double interface_area_mm2 = 0;     // sum over interfaces
  // Mean of |H| over all interfaces (metrics.h, surface_metrics: ∫|H| dA / A
  // by the cotangent Laplacian at the interior vertices), 1/mm.
  double interface_mean_abs_curvature = 0;
  // The same at the printer's scale (metrics.h, mean_abs_curvature_at_scale,
  // balls of radius min_thickness_mm), area-weighted over all interfaces, 1/mm:
  // what a print shows, where the cotangent figure above spikes on needles.
  double interface_mean_abs_curvature_at_scale = 0;
  // fold_metrics (metrics.h) over all interfaces, area-weighted: edges folding
  // by more than 30°, in all, within min_thickness_mm of the loops (rim), and
  // the interfaces' area over their vector area (1: flat spanning disks).
  double interface_fold_fraction = 0;
  double interface_rim_fold_fraction = 0;
  double interface_area_over_disk = 0;
  size_t thickness_samples = 0;      // wall-thickness samples whose ray hit (all parts)
  size_t thickness_ok = 0;           // of those, at least min_thickness_mm
  double thickness_fraction_ok = 0;  // thickness_ok / thickness_samples (1 when no sample)
  // Of the samples, those where the input itself is thinner than the minimum
  // (ThicknessSample::input_mm), and thickness_ok over the others: what the
  // partition could have met and did (1 when no sample is attainable).
  size_t thickness_thin_input = 0;
  double thickness_fraction_ok_attainable = 1;
  double min_thickness_mm = 0;       // the threshold used
};

QualityFigures quality_figures(const PartSet& parts, const PartSetCheck& check,
                               const std::vector<ThicknessStats>& thickness,
                               double min_thickness_mm);

// The figures as a JSON object (keys as the field names above).
std::string quality_figures_json(const QualityFigures& figures);

}  // namespace volseg
