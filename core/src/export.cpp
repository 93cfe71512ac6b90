#include "volseg/export.h"

#include <chrono>
#include <cmath>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

#include "volseg/metrics.h"

namespace volseg {
namespace {

using nlohmann::json;

std::string slug(const std::string& name) {
  std::string s;
  for (char c : name) {
    if (std::isalnum(static_cast<unsigned char>(c))) {
      s += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    } else if (!s.empty() && s.back() != '-') {
      s += '-';
    }
  }
  while (!s.empty() && s.back() == '-') s.pop_back();
  return s.empty() ? "part" : s;
}

std::string label_name(const Segmentation& seg, uint32_t label) {
  const PaletteEntry* e = seg.input.palette.find(label);
  return e ? e->name : "label " + std::to_string(label);
}

const char* smooth_method_name(const SmoothOptions& o) {
  return o.method == SmoothMethod::kFairing ? "fairing" : "differential_evolution";
}

// What --repair did (validate.h RepairReport); null without --repair.
json repair_json(const RepairReport& r) {
  if (!r.ran) return nullptr;
  return {{"faces_before", r.faces_before},
          {"faces_after", r.faces_after},
          {"duplicate_faces_removed", r.duplicate_faces_removed},
          {"degenerate_faces_removed", r.degenerate_faces_removed},
          {"holes_filled", r.holes_filled},
          {"hole_faces_added", r.hole_faces_added},
          {"holes_left", r.holes_left},
          {"self_intersections_found", r.self_intersections_found},
          {"note", r.note}};
}

json options_json(const SegmentOptions& o) {
  const char* method = o.partition.method == ProposalMethod::kRbf ? "rbf" : "harmonic";
  return {{"validate",
           {{"max_labels", o.validate.max_labels},
            {"check_self_intersections", o.validate.check_self_intersections},
            {"allow_single_label", o.validate.allow_single_label},
            {"repair", o.validate.repair},
            {"degenerate_area_rel", o.validate.degenerate_area_rel}}},
          {"discretize",
           {{"target_tets", o.discretize.target_tets},
            {"max_edge_mm", o.discretize.max_edge_mm},
            {"radius_edge_ratio", o.discretize.radius_edge_ratio},
            {"boundary", o.discretize.boundary == TetgenBoundary::kKeep     ? "keep"
                         : o.discretize.boundary == TetgenBoundary::kRefine ? "refine"
                                                                            : "auto"},
            {"timeout_s", o.discretize.timeout_s},
            {"isolate", o.discretize.isolate}}},
          {"partition",
           {{"proposal", method},
            {"weights", o.partition.weights == HarmonicWeights::kUniform ? "uniform"
                                                                          : "inverse_squared_length"},
            {"solver_tolerance", o.partition.solver_tolerance},
            {"solver_max_iterations", o.partition.solver_max_iterations},
            {"rbf_max_control_points", o.partition.rbf_max_control_points},
            {"rbf_offset_rel", o.partition.rbf_offset_rel},
            {"rbf_offset_mm", o.partition.rbf_offset_mm},
            {"max_cleanup_rounds", o.partition.max_cleanup_rounds},
            {"max_refine_rounds", o.partition.max_refine_rounds},
            {"interface", o.partition.interface == InterfaceMethod::kLevelSet ? "level_set" : "staircase"},
            {"thin_walls", o.partition.min_thickness_mm > 0},
            {"small_patch_volume", o.partition.small_patch_volume}}},
          {"smoothing",
           {{"enabled", o.smoothing},
            {"method", smooth_method_name(o.smooth)},
            {"min_thickness_mm", o.smooth.min_thickness_mm},
            {"allow_moves_away", o.smooth.allow_moves_away},
            {"gamma", o.smooth.gamma},
            {"population", o.smooth.population},
            {"F", o.smooth.de_f},
            {"CR", o.smooth.de_cr},
            {"generations", o.smooth.generations},
            {"outer_iterations", o.smooth.outer_iterations},
            {"delta", o.smooth.delta},
            {"junctions", o.smooth.junctions == JunctionMode::kCurve ? "curve" : "fixed"},
            {"backtracking", o.smooth.backtracking},
            {"min_volume_ratio", o.smooth.min_volume_ratio}}},
          {"thickness",
           {{"spacing_mm", o.thickness.spacing_mm}, {"contours", o.thickness.contours}}},
          {"extraction",
           {{"enabled", o.extraction},
            {"direction_samples", o.extract.direction_samples},
            {"min_clearance", o.extract.min_clearance},
            {"max_global_tests", o.extract.max_global_tests},
            {"surround_min_convexity", o.extract.surround_min_convexity},
            {"max_splits", o.extract.max_splits},
            {"min_piece_volume_mm3", o.extract.min_piece_volume_mm3},
            {"min_piece_fraction", o.extract.min_piece_fraction},
            {"min_piece_thickness_mm", o.extract.min_piece_thickness_mm},
            {"split_max_thin_fraction", o.extract.split_max_thin_fraction},
            {"split_clean_tries", o.extract.split_clean_tries},
            {"plane_trials", o.extract.plane_trials},
            {"peel", o.extract.peel},
            {"straighten", o.extract.straighten},
            {"straighten_directions", o.extract.straighten_directions},
            {"carve", o.extract.carve},
            {"carve_max_volume", o.extract.carve_max_volume},
            {"carve_max_new_tets", o.extract.carve_max_new_tets},
            {"carve_sin_tilt", o.extract.carve_sin_tilt},
            {"min_feature_mm", o.extract.min_feature_mm},
            {"min_feature_rel", o.extract.min_feature_rel},
            {"carve_min_feature_rel", o.extract.carve_min_feature_rel},
            {"carve_min_feature_mm", o.extract.carve_min_feature_mm},
            {"collapse_min_edge_mm", o.extract.collapse_min_edge_mm},
            {"collapse_min_edge_rel", o.extract.collapse_min_edge_rel},
            {"collapse_min_angle_deg", o.extract.collapse_min_angle_deg},
            {"collapse_flips", o.extract.collapse_flips},
            {"trim", o.extract.trim},
            {"trim_plane", o.extract.trim_plane},
            {"split_retries", o.extract.split_retries},
            {"retry_with_trim", o.extract.retry_with_trim}}},
          {"verify", o.verify},
          {"clearance_mm", o.clearance.clearance_mm},
          {"seed", o.seed}};
}

json check_json(const PartSetCheck& c) {
  bool watertight = true, intersection_free = true, connected = true;
  for (const auto& p : c.parts) {
    watertight = watertight && p.closed && p.manifold_edges && p.manifold_vertices && p.oriented &&
                 p.outward;
    intersection_free = intersection_free && p.intersection_free;
    connected = connected && p.connected;
  }
  return {{"verified", c.ok()},
          {"message", c.message},
          {"volume_sum_mm3", c.volume_sum_mm3},
          {"input_volume_mm3", c.input_volume_mm3},
          {"relative_volume_error", c.relative_volume_error},
          {"attribute_conformance", c.conformance},
          {"watertight", watertight},
          {"connected", connected},
          {"self_intersection_free", intersection_free},
          {"parts_overlap_free", c.overlap.ok()},
          {"interfaces_coincide", c.interface_mismatches == 0},
          {"failed_parts", c.failed_parts}};
}

double stage_seconds(const Segmentation& seg, const std::string& stage) {
  double sum = 0;  // a stage may run more than once (thickness before and after smoothing)
  for (const auto& t : seg.timings)
    if (t.stage == stage) sum += t.seconds;
  return sum;
}

// CPU seconds (user + system) of a stage: this process's threads, and with
// `children` the TetGen children that ended in it.
double stage_cpu_seconds(const Segmentation& seg, const std::string& stage, bool self, bool children) {
  double sum = 0;
  for (const auto& t : seg.timings)
    if (t.stage == stage) sum += (self ? t.cpu_seconds : 0) + (children ? t.child_cpu_seconds : 0);
  return sum;
}

// report.json "timings_cpu_s": "tetrahedralize" is TetGen's children (every
// attempt), "label" the rest of stage 1 in this process.
json cpu_timings_json(const Segmentation& seg) {
  json j = {{"tetrahedralize", stage_cpu_seconds(seg, "tetrahedralize", false, true)},
            {"label", stage_cpu_seconds(seg, "tetrahedralize", true, false)}};
  double total = 0;
  for (const char* s : {"validate", "partition", "parts", "smooth", "thickness", "extract", "verify", "clearance"})
    j[s] = stage_cpu_seconds(seg, s, true, true);
  for (const auto& t : seg.timings) total += t.cpu_seconds + t.child_cpu_seconds;
  j["total"] = total;
  return j;
}

json thickness_json(const std::vector<ThicknessStats>& all, size_t part) {
  if (part >= all.size()) return nullptr;
  const ThicknessStats& t = all[part];
  return {{"samples", t.samples.size() - t.misses},
          {"misses", t.misses},
          {"min_mm", t.min_mm},
          {"median_mm", t.median_mm},
          {"fraction_ok", t.fraction_ok},
          {"thin_input", t.thin_input},
          {"fraction_ok_attainable", t.fraction_ok_attainable}};
}

json vec_json(const Vec3& v) { return json::array({v[0], v[1], v[2]}); }

// The assembly section (docs/report.md): null when extraction did not run.
json assembly_json(const Segmentation& seg, const SegmentOptions& options) {
  const ExtractionPlan& plan = seg.extraction;
  if (!options.extraction) return nullptr;
  json splits = json::array();
  for (const SplitRecord& s : plan.splits)
    splits.push_back({{"part", s.part},
                      {"region", s.region},
                      {"label", s.label},
                      {"blocked_direction", vec_json(s.blocked_direction)},
                      {"diameter", vec_json(s.diameter)},
                      {"plane", {{"point", vec_json(s.anchor)}, {"normal", vec_json(s.normal)}}},
                      {"plane_trial", s.plane_trial},
                      {"pieces", s.pieces},
                      {"piece_volumes_mm3", s.piece_volumes_mm3},
                      {"merged_pieces", s.merged_pieces},
                      {"thin_pieces", s.thin_pieces},
                      {"thinnest_wall_mm", s.thinnest_wall_mm},
                      {"split_edges", s.split_edges},
                      {"new_tets", s.new_tets}});
  json unextractable = json::array();
  for (uint32_t p : plan.unextractable)
    unextractable.push_back(
        {{"part", p}, {"reason", p < plan.parts.size() ? plan.parts[p].problem : std::string()}});
  json surround = json::array();
  for (const auto& e : plan.surround)
    surround.push_back({{"outer", e.outer}, {"inner", e.inner}, {"convexity", e.convexity}});
  return {{"verified", plan.verified},
          {"message", plan.message},
          {"sequence", plan.assembly_order},
          {"extraction_order", plan.extraction_order},
          {"splits", splits},
          {"unextractable", unextractable},
          {"cycle_breaks", plan.cycle_breaks},
          {"surround_edges", surround},
          {"peeled_parts", plan.peeled_parts},
          {"peeled_tets", plan.peeled_tets},
          {"straightened_parts", plan.straightened_parts},
          {"straightened_vertices", plan.straightened_vertices},
          {"carved_parts", plan.carved_parts},
          {"carved_tets", plan.carved_tets},
          {"collapsed_edges", plan.collapsed_edges},
          {"unblocked_edges", plan.unblocked_edges},
          {"collapse_flips", plan.collapse_flips},
          {"trims_tried", plan.trims_tried},
          {"trimmed_parts", plan.trimmed_parts},
          {"split_retries", plan.split_retries},
          {"split_choices", plan.split_choices},
          {"retried_with_trim", plan.retried_with_trim},
          {"short_edges_left", plan.short_edges_left},
          {"small_angle_faces", plan.small_angle_faces},
          {"small_angle_left", plan.small_angle_left},
          {"directions_tested", plan.directions_tested},
          {"collision_tests", plan.collision_tests},
          {"reused_checks", plan.reused_checks},
          {"seconds_by_step",
           {{"search", plan.step_seconds.search},
            {"peel", plan.step_seconds.peel},
            {"straighten", plan.step_seconds.straighten},
            {"carve", plan.step_seconds.carve},
            {"trim", plan.step_seconds.trim},
            {"split", plan.step_seconds.split},
            {"collapse", plan.step_seconds.collapse},
            {"verify", plan.step_seconds.verify},
            {"retries", plan.step_seconds.retries}}}};
}

// The part files as read back (delivery.h).
json delivery_json(const DeliveryCheck& c) {
  json parts = json::array();
  for (const DeliveredPart& p : c.parts)
    parts.push_back({{"file", p.file},
                     {"faces", p.faces},
                     {"vertices", p.vertices},
                     {"degenerate_faces", p.repeated_vertex_faces + p.zero_area_faces},
                     {"boundary_edges", p.boundary_edges},
                     {"nonmanifold_edges", p.nonmanifold_edges},
                     {"nonmanifold_vertices", p.nonmanifold_vertices},
                     {"misoriented_edges", p.misoriented_edges},
                     {"volume_mm3", p.volume_mm3},
                     {"short_edges", p.short_edges},
                     {"small_angle_faces", p.small_angle_faces},
                     {"input_small_angle_faces", p.input_small_angle_faces},
                     {"min_edge_mm", p.min_edge_mm},
                     {"min_angle_deg", p.min_angle_deg},
                     {"ok", p.ok()}});
  return {{"ok", c.ok()},
          {"message", c.message},
          {"failed_parts", c.failed_parts},
          {"volume_sum_mm3", c.volume_sum_mm3},
          {"relative_volume_error", c.relative_volume_error},
          {"parts", parts}};
}

// The fit clearance (clearance.h): null when none was asked for.
json clearance_json(const ClearanceReport& r) {
  if (!r.applied) return nullptr;
  json gaps = json::array();
  for (const InterfaceGap& g : r.gaps)
    gaps.push_back({{"part", g.a},
                    {"across", g.b},
                    {"samples", g.gap.samples},
                    {"min_mm", g.gap.min_mm},
                    {"median_mm", g.gap.median_mm},
                    {"max_mm", g.gap.max_mm},
                    {"interior_samples", g.gap.interior_samples},
                    {"interior_min_mm", g.gap.interior_min_mm},
                    {"interior_max_mm", g.gap.interior_max_mm}});
  return {{"clearance_mm", r.clearance_mm},
          {"boundary", "fixed"},
          {"moved_vertices", r.moved_vertices},
          {"fixed_vertices", r.fixed_vertices},
          {"stretched_vertices", r.stretched_vertices},
          {"shortened_vertices", r.shortened_vertices},
          {"turned_faces", r.turned_faces},
          {"invalid_parts", r.invalid_parts},
          {"overlapping_pairs", r.overlapping_pairs},
          {"outer_vertices_moved", r.outer_vertices_moved},
          {"volume_before_mm3", r.volume_before_mm3},
          {"volume_after_mm3", r.volume_after_mm3},
          {"plan_checked", r.plan_checked},
          {"plan_verified", r.plan_verified},
          {"plan_message", r.plan_message},
          {"gaps", gaps}};
}

json plate_entry_json(const PartPlacement& p) {
  return {{"plate", p.plate},
          {"rotation", {{p.rotation[0], p.rotation[1], p.rotation[2]},
                        {p.rotation[3], p.rotation[4], p.rotation[5]},
                        {p.rotation[6], p.rotation[7], p.rotation[8]}}},
          {"translation", vec_json(p.translation)},
          {"down", vec_json(p.down)},
          {"criterion", p.criterion},
          {"criterion_value", p.criterion_value},
          {"overhang_area_mm2", p.overhang_area_mm2},
          {"original_overhang_area_mm2", p.original_overhang_area_mm2},
          {"footprint_mm", {p.footprint_x_mm, p.footprint_y_mm}},
          {"height_mm", p.height_mm}};
}

json plate_json(const PlateLayout& l) {
  const PlateOptions& o = l.options;
  return {{"plates", l.plates},
          {"files", l.files},
          {"bed_mm", {o.bed_x_mm, o.bed_y_mm}},
          {"gap_mm", o.gap_mm},
          {"planar_min_fraction", o.planar_min_fraction},
          {"overhang_angle_deg", o.overhang_angle_deg},
          {"orient", o.orient}};
}

// Parts that a bi-split changed or created: their interfaces are no longer
// the ones smoothing measured.
std::vector<char> split_parts(const Segmentation& seg) {
  std::vector<char> out(seg.parts.parts.size(), 0);
  for (const SplitRecord& s : seg.extraction.splits)
    for (uint32_t p : s.pieces)
      if (p < out.size()) out[p] = 1;
  return out;
}

}  // namespace

std::string part_file_name(const Segmentation& seg, size_t part, MeshFormat format) {
  char index[16];
  std::snprintf(index, sizeof index, "%02zu", part);
  return std::string("part-") + index + "-" + slug(label_name(seg, seg.parts.parts[part].label)) +
         "." + format_name(format);
}

AttributedMesh part_mesh(const Segmentation& seg, size_t part) {
  const Part& p = seg.parts.parts[part];
  AttributedMesh m;
  m.mesh = p.mesh;
  if (const PaletteEntry* e = seg.input.palette.find(p.label)) m.palette.entries.push_back(*e);
  complete_palette(m.mesh, m.palette);
  return m;
}

std::vector<std::vector<AttributedMesh>> plate_part_meshes(const Segmentation& seg,
                                                           const PlateLayout& layout) {
  std::vector<std::vector<AttributedMesh>> out(layout.plates);
  for (const PartPlacement& p : layout.parts) {
    AttributedMesh m = part_mesh(seg, p.part);
    m.mesh = place_mesh(p, std::move(m.mesh));
    out[p.plate].push_back(std::move(m));
  }
  return out;
}

Result<std::vector<AttributedMesh>> exploded_part_meshes(const Segmentation& seg, double factor) {
  if (seg.extraction.parts.size() != seg.parts.parts.size() ||
      seg.extraction.extraction_order.size() != seg.parts.parts.size())
    return make_error(ErrorCode::kInvalidOption,
                      "exploded view: no extraction plan for the " +
                          std::to_string(seg.parts.parts.size()) +
                          " parts (extraction is off?)");
  if (!(factor >= 0) || !std::isfinite(factor))
    return make_error(ErrorCode::kInvalidOption,
                      "exploded view: factor must be finite and >= 0, got " + std::to_string(factor));
  std::vector<TriMesh> moved = exploded_view(seg.parts, seg.extraction, factor);
  std::vector<AttributedMesh> out;
  out.reserve(moved.size());
  for (size_t i = 0; i < moved.size(); ++i) {
    AttributedMesh m = part_mesh(seg, i);
    m.mesh.positions = std::move(moved[i].positions);
    out.push_back(std::move(m));
  }
  return out;
}

json input_json(const Segmentation& seg, const std::string& input_file) {
  json labels = json::array();
  for (const auto& e : seg.input.palette.entries)
    labels.push_back({{"label", e.label}, {"name", e.name}, {"color", to_hex(e.color)}});
  return {{"file", input_file},
          {"vertices", seg.input.mesh.num_vertices()},
          {"faces", seg.input.mesh.num_faces()},
          {"volume_mm3", seg.validation.volume_mm3},
          {"area_mm2", surface_area(seg.input.mesh)},
          {"components", seg.validation.components},
          {"flipped", seg.validation.flipped},
          {"repair", repair_json(seg.validation.repair)},
          {"regions", seg.regions.regions.size()},
          {"labels", labels}};
}

json tetgen_choice_json(const DiscretizeStats& d) {
  return {{"boundary", d.tetgen_boundary},
          {"reason", d.tetgen_choice_reason},
          {"discarded_s", d.discarded_seconds},
          {"race_loser_s", d.race_loser_seconds},
          {"predicted_tets", d.predicted_tets},
          {"count_reason", d.count_reason},
          {"recalibrated", d.recalibrated},
          {"surface_bound_tets", d.surface_bound_tets},
          {"interior_points", d.interior_points},
          {"interior_points_reason", d.interior_points_reason}};
}

json parts_json(const Segmentation& seg, const std::vector<std::string>& part_files, const PlateLayout* plate) {
  json parts = json::array();
  for (size_t i = 0; i < seg.parts.parts.size(); ++i) {
    const Part& p = seg.parts.parts[i];
    parts.push_back({{"index", i},
                     {"label", p.label},
                     {"label_name", label_name(seg, p.label)},
                     {"region", p.region},
                     {"file", i < part_files.size() ? json(part_files[i]) : json(nullptr)},
                     {"vertices", p.mesh.num_vertices()},
                     {"faces", p.mesh.num_faces()},
                     {"volume_mm3", p.volume_mm3},
                     {"outer_area_mm2", p.outer_area_mm2},
                     {"interface_area_mm2", p.interface_area_mm2},
                     {"wall_thickness",
                      {{"before_smoothing", thickness_json(seg.thickness_before, i)},
                       {"after_smoothing", thickness_json(seg.thickness_after, i)}}},
                     {"extraction_direction", nullptr},
                     {"assembly_order", nullptr},
                     {"extraction_verified", nullptr}});
    if (i < seg.extraction.parts.size() && seg.extraction.parts[i].order >= 0) {
      const PartExtraction& pe = seg.extraction.parts[i];
      json& entry = parts.back();
      entry["extraction_direction"] = vec_json(pe.direction);
      // Assembly is extraction reversed: the last part off is placed first.
      entry["assembly_order"] = seg.parts.parts.size() - 1 - static_cast<size_t>(pe.order);
      entry["extraction_verified"] = pe.verified;
      entry["extraction_clearance"] = pe.clearance;
      if (!pe.problem.empty()) entry["extraction_problem"] = pe.problem;
    }
    if (plate && i < plate->parts.size()) parts.back()["plate"] = plate_entry_json(plate->parts[i]);
  }
  return parts;
}

json interface_smoothing_json(const InterfaceSmoothStats& st) {
  return {{"free_vertices", st.free_vertices},
          {"iterations", st.iterations},
          {"fitness", st.fitness},
          {"thickness_rejections", st.thickness_rejections},
          {"inversion_rejections", st.inversion_rejections},
          {"fitness_rejections", st.fitness_rejections},
          {"quality_rejections", st.quality_rejections},
          {"frozen_vertices", st.frozen_vertices},
          {"frozen_band_max_mm", st.frozen_band_max_mm},
          {"thin_vertices_before", st.thin_vertices_before},
          {"thin_vertices_after", st.thin_vertices_after}};
}

json interfaces_json(const Segmentation& seg) {
  json interfaces = json::array();
  const std::vector<char> split = split_parts(seg);
  for (size_t k = 0; k < seg.parts.interfaces.size(); ++k) {
    const auto& f = seg.parts.interfaces[k];
    SurfaceMetrics m = surface_metrics(seg.parts.positions, f.triangles);
    json entry = {{"parts", {f.a, f.b}},
                  {"triangles", f.triangles.size()},
                  {"area_mm2", m.area_mm2},
                  {"mean_abs_curvature", m.mean_abs_curvature}};
    // Smoothing's numbers belong to the interface as it was before any split.
    const InterfaceSmoothStats* found = nullptr;
    if (!split[f.a] && !split[f.b])
      for (const auto& st : seg.smoothing.interfaces)
        if (st.a == f.a && st.b == f.b) found = &st;
    if (found) {
      entry["before_smoothing"] = {{"area_mm2", found->area_before_mm2},
                                   {"mean_abs_curvature", found->mean_abs_h_before}};
      entry["smoothing"] = interface_smoothing_json(*found);
    }
    interfaces.push_back(entry);
  }
  return interfaces;
}

// Stage 1's wall time: the TetGen run kept, the runs thrown away, the rest.
json timings_json(const Segmentation& seg, double export_seconds) {
  const double tetgen = seg.discretize.tetgen_seconds, discarded = seg.discretize.discarded_seconds;
  return {{"validate", stage_seconds(seg, "validate")},
          {"tetrahedralize", tetgen},
          {"tetrahedralize_discarded", discarded},
          {"label", std::max(0.0, stage_seconds(seg, "tetrahedralize") - tetgen - discarded)},
          {"partition", stage_seconds(seg, "partition")},
          {"parts", stage_seconds(seg, "parts")},
          {"smooth", stage_seconds(seg, "smooth")},
          {"thickness", stage_seconds(seg, "thickness")},
          {"extract", stage_seconds(seg, "extract")},
          {"verify", stage_seconds(seg, "verify")},
          {"outer_flips", stage_seconds(seg, "outer_flips")},
          {"clearance", stage_seconds(seg, "clearance")},
          {"export", export_seconds},
          {"total", seg.total_seconds + export_seconds}};
}

json partition_json(const PartitionStats& p) {
  return {{"fixed_tets", p.fixed_tets},       {"island_tets", p.island_tets},
          {"join_tets", p.join_tets},         {"manifold_tets", p.manifold_tets},
          {"refined_tets", p.refined_tets},   {"thin_wall_tets", p.thin_wall_tets},
          {"solver_iterations", p.solver_iterations}};
}

std::string report_json(const Segmentation& seg, const SegmentOptions& options,
                        const std::string& input_file, const std::vector<std::string>& part_files,
                        double export_seconds, const DeliveryCheck* delivery,
                        const PlateLayout* plate) {
  json j;
  j["input"] = input_json(seg, input_file);
  j["parameters"] = options_json(options);
  j["tets"] = seg.tets;
  j["tetgen_tets"] = seg.discretize.tetgen_tets;
  j["tetgen_switches"] = seg.discretize.tetgen_switches;
  j["tetgen_attempts"] = seg.discretize.tetgen_attempts;
  j["tetgen_choice"] = tetgen_choice_json(seg.discretize);
  j["split_tets"] = seg.discretize.split_tets;
  j["parts"] = parts_json(seg, part_files, plate);
  j["interfaces"] = interfaces_json(seg);
  if (options.smoothing)
    j["smoothing"] = {{"method", smooth_method_name(options.smooth)},
                      {"iterations", seg.smoothing.iterations},
                      {"area_before_mm2", seg.smoothing.area_before_mm2},
                      {"area_after_mm2", seg.smoothing.area_after_mm2},
                      {"fitness", seg.smoothing.fitness},
                      {"fitness_evaluations", seg.smoothing.fitness_evaluations},
                      {"degenerate_tets", seg.smoothing.degenerate_tets}};
  j["timings_s"] = timings_json(seg, export_seconds);
  j["timings_cpu_s"] = cpu_timings_json(seg);
  j["assembly"] = assembly_json(seg, options);
  j["quality"] = options.verify ? check_json(seg.check) : json(nullptr);
  j["partition"] = partition_json(seg.partition);
  j["delivery"] = delivery ? delivery_json(*delivery) : json(nullptr);
  j["outer_flips"] = options.outer_flips
                         ? json{{"flips", seg.outer_flips.flips},
                                {"split_vertices", seg.outer_flips.split_vertices},
                                {"small_angle_before", seg.outer_flips.small_angle_before},
                                {"small_angle_after", seg.outer_flips.small_angle_after}}
                         : json(nullptr);
  j["clearance"] = clearance_json(seg.clearance);
  j["plate"] = plate ? plate_json(*plate) : json(nullptr);
  j["warnings"] = seg.warnings;
  j["peak_rss_mb"] = peak_rss_mb();
  return j.dump(2) + "\n";
}

Result<ExportResult> export_segmentation(const Segmentation& seg, const SegmentOptions& options,
                                         const ExportOptions& eo,
                                         const std::filesystem::path& outdir) {
  auto start = std::chrono::steady_clock::now();
  std::error_code ec;
  std::filesystem::create_directories(outdir, ec);
  if (ec)
    return make_error(ErrorCode::kIoError,
                      "cannot create output directory " + outdir.string() + ": " + ec.message());
  ExportResult out;
  std::vector<std::string> names;
  std::vector<AttributedMesh> meshes;
  meshes.reserve(seg.parts.parts.size());
  for (size_t i = 0; i < seg.parts.parts.size(); ++i) {
    meshes.push_back(part_mesh(seg, i));
    names.push_back(part_file_name(seg, i, eo.format));
    auto path = outdir / names.back();
    if (auto st = write_mesh(path, meshes.back(), eo.format, eo.write); !st) return st.error();
    out.part_files.push_back(path);
  }
  if (eo.assembly_3mf) {
    std::vector<NamedPart> objects;
    for (size_t i = 0; i < meshes.size(); ++i)
      objects.push_back({std::filesystem::path(names[i]).stem().string(), &meshes[i]});
    out.assembly = outdir / "assembly.3mf";
    if (auto st = write_3mf_objects(out.assembly, objects); !st) return st.error();
  }
  if (eo.exploded) {
    auto moved = exploded_part_meshes(seg, eo.exploded_factor);
    if (!moved) return moved.error();
    std::vector<NamedPart> objects;
    for (size_t i = 0; i < moved->size(); ++i)
      objects.push_back({std::filesystem::path(names[i]).stem().string(), &(*moved)[i]});
    out.exploded = outdir / "exploded.3mf";
    if (auto st = write_3mf_objects(out.exploded, objects); !st) return st.error();
  }
  if (eo.plate) {
    Context ctx;
    auto layout = plan_plates(seg.parts, eo.plate_options, ctx);
    if (!layout) return layout.error();
    out.plate = std::move(layout.value());
    const auto plates = plate_part_meshes(seg, out.plate);
    for (size_t k = 0; k < plates.size(); ++k) {
      std::vector<NamedPart> objects;
      for (size_t i = 0; i < out.plate.parts.size(); ++i)
        if (out.plate.parts[i].plate == k)
          objects.push_back({std::filesystem::path(names[i]).stem().string(), nullptr});
      for (size_t i = 0; i < objects.size(); ++i) objects[i].mesh = &plates[k][i];
      const std::string file = k == 0 ? "plate.3mf" : "plate-" + std::to_string(k + 1) + ".3mf";
      out.plates.push_back(outdir / file);
      out.plate.files.push_back(file);
      if (auto st = write_3mf_objects(out.plates.back(), objects); !st) return st.error();
    }
  }
  if (eo.check_delivery) out.delivery = check_delivered_files(out.part_files, seg, eo.delivery);
  out.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  out.report = outdir / "report.json";
  std::ofstream f(out.report);
  f << report_json(seg, options, eo.input_file, names, out.seconds,
                   eo.check_delivery ? &out.delivery : nullptr, eo.plate ? &out.plate : nullptr);
  f.close();  // the last bytes reach the disk here: a full disk shows only now
  if (!f)
    return make_error(ErrorCode::kIoError, "cannot write " + out.report.string() + ": " + std::strerror(errno));
  return out;
}

}  // namespace volseg
