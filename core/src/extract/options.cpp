#include "extract/internal.h"

#include <cmath>
#include <string>

namespace volseg::extract {

Status check_options(const ExtractOptions& o) {
  auto bad = [](const std::string& what) { return make_error(ErrorCode::kInvalidOption, what); };
  if (o.direction_samples < 0 || o.direction_samples > 100000)
    return bad("direction_samples must be in [0, 100000]");
  // Sliding contact (clearance 0) is not accepted: the collision test counts
  // a ray grazing along a shared face as a hit.
  if (!(o.min_clearance > 0 && o.min_clearance < 1)) return bad("min_clearance must be in (0, 1)");
  if (o.max_global_tests < 1) return bad("max_global_tests must be >= 1");
  if (o.straighten_directions < 1) return bad("straighten_directions must be >= 1");
  if (!(o.surround_min_convexity >= 0 && o.surround_min_convexity <= 1))
    return bad("surround_min_convexity must be in [0, 1]");
  if (o.max_splits < 0) return bad("max_splits must be >= 0");
  if (o.split_retries < 0 || o.split_retries > 1000) return bad("split_retries must be in [0, 1000]");
  if (!(o.min_piece_volume_mm3 >= 0) || !std::isfinite(o.min_piece_volume_mm3))
    return bad("min_piece_volume_mm3 must be >= 0");
  if (!(o.min_piece_fraction >= 0 && o.min_piece_fraction < 0.5))
    return bad("min_piece_fraction must be in [0, 0.5)");
  if (!(o.min_piece_thickness_mm >= 0) || !std::isfinite(o.min_piece_thickness_mm))
    return bad("min_piece_thickness_mm must be >= 0");
  if (!(o.split_max_thin_fraction >= 0 && o.split_max_thin_fraction <= 1))
    return bad("split_max_thin_fraction must be in [0, 1]");
  if (o.split_clean_tries < 0 || o.split_clean_tries > 100)
    return bad("split_clean_tries must be in [0, 100]");
  if (o.plane_trials < 1) return bad("plane_trials must be >= 1");
  if (!(o.snap_rel_tol >= 0 && o.snap_rel_tol < 1e-3)) return bad("snap_rel_tol must be in [0, 1e-3)");
  if (!(o.min_feature_rel >= 0 && o.min_feature_rel < 0.5))
    return bad("min_feature_rel must be in [0, 0.5)");
  if (!(o.min_feature_mm >= 0) || !std::isfinite(o.min_feature_mm))
    return bad("min_feature_mm must be >= 0");
  if (!(o.carve_min_feature_rel >= 0 && o.carve_min_feature_rel < 0.5))
    return bad("carve_min_feature_rel must be in [0, 0.5)");
  if (!(o.carve_min_feature_mm >= 0) || !std::isfinite(o.carve_min_feature_mm))
    return bad("carve_min_feature_mm must be >= 0");
  if (!(o.carve_sin_tilt >= 0 && o.carve_sin_tilt < 1)) return bad("carve_sin_tilt must be in [0, 1)");
  if (!(o.peel_max_violating >= 0 && o.peel_max_violating <= 1))
    return bad("peel_max_violating must be in [0, 1]");
  if (!(o.peel_max_tets >= 0 && o.peel_max_tets <= 1)) return bad("peel_max_tets must be in [0, 1]");
  if (o.peel_max_rounds < 0) return bad("peel_max_rounds must be >= 0");
  if (!(o.carve_max_volume > 0 && o.carve_max_volume <= 1))
    return bad("carve_max_volume must be in (0, 1]");
  if (!(o.carve_max_new_tets > 0 && o.carve_max_new_tets <= 10))
    return bad("carve_max_new_tets must be in (0, 10]");
  if (o.trim_max_facets < 4) return bad("trim_max_facets must be >= 4");
  if (!(o.trim_max_volume >= 0 && o.trim_max_volume <= 1)) return bad("trim_max_volume must be in [0, 1]");
  if (!(o.trim_max_tets > 0 && o.trim_max_tets <= 10)) return bad("trim_max_tets must be in (0, 10]");
  if (!(o.trim_budget >= 0 && o.trim_budget <= 100)) return bad("trim_budget must be in [0, 100]");
  if (!(o.collapse_min_edge_mm >= 0) || !std::isfinite(o.collapse_min_edge_mm))
    return bad("collapse_min_edge_mm must be >= 0");
  if (!(o.collapse_min_edge_rel >= 0 && o.collapse_min_edge_rel < 0.5))
    return bad("collapse_min_edge_rel must be in [0, 0.5)");
  if (!(o.collapse_min_angle_deg >= 0 && o.collapse_min_angle_deg < 30))
    return bad("collapse_min_angle_deg must be in [0, 30)");
  return {};
}

}  // namespace volseg::extract
