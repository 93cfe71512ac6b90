#include "volseg/baseline.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>

#include <chrono>
#include <cmath>
#include <exception>
#include <string>

#include "volseg/metrics.h"

namespace volseg {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Triangles = std::vector<K::Triangle_3>;
using Primitive = CGAL::AABB_triangle_primitive<K, Triangles::const_iterator>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<K, Primitive>>;
using Clock = std::chrono::steady_clock;

double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

K::Point_3 point(const Vec3& p) { return {p[0], p[1], p[2]}; }

// Nearest input face to each tet's centroid. The tree's answer is a function
// of the query alone, so the labels do not depend on the thread count.
std::vector<uint32_t> nearest_face_labels(const TetMesh& tets, const TriMesh& input, bool parallel) {
  Triangles triangles;
  triangles.reserve(input.num_faces());
  for (const Tri& t : input.triangles)
    triangles.emplace_back(point(input.positions[t[0]]), point(input.positions[t[1]]),
                           point(input.positions[t[2]]));
  Tree tree(triangles.begin(), triangles.end());
  tree.accelerate_distance_queries();
  std::vector<uint32_t> labels(tets.num_tets());
  auto label_range = [&](size_t begin, size_t end) {
    for (size_t t = begin; t < end; ++t) {
      double c[3] = {0, 0, 0};
      for (uint32_t v : tets.tets[t])
        for (int k = 0; k < 3; ++k) c[k] += tets.positions[v][k] / 4;
      auto hit = tree.closest_point_and_primitive(K::Point_3(c[0], c[1], c[2]));
      labels[t] = input.face_labels[static_cast<size_t>(hit.second - triangles.cbegin())];
    }
  };
  if (parallel)
    tbb::parallel_for(tbb::blocked_range<size_t>(0, tets.num_tets(), 4096),
                      [&](const tbb::blocked_range<size_t>& r) { label_range(r.begin(), r.end()); });
  else
    label_range(0, tets.num_tets());
  return labels;
}

// Face-connected groups of tets with one label: region id per tet, label per region.
std::vector<uint32_t> label_groups(const TetMesh& tets, const std::vector<uint32_t>& tet_label,
                                   std::vector<uint32_t>& region_label) {
  constexpr uint32_t kUnset = 0xFFFFFFFFu;
  std::vector<uint32_t> region(tets.num_tets(), kUnset);
  std::vector<uint32_t> stack;
  for (size_t seed = 0; seed < tets.num_tets(); ++seed) {
    if (region[seed] != kUnset) continue;
    const uint32_t id = static_cast<uint32_t>(region_label.size());
    region_label.push_back(tet_label[seed]);
    region[seed] = id;
    stack.assign(1, static_cast<uint32_t>(seed));
    while (!stack.empty()) {
      const uint32_t t = stack.back();
      stack.pop_back();
      for (int32_t n : tets.neighbors[t])
        if (n >= 0 && region[n] == kUnset && tet_label[n] == tet_label[t]) {
          region[n] = id;
          stack.push_back(static_cast<uint32_t>(n));
        }
    }
  }
  return region;
}

}  // namespace

Result<Baseline> nearest_face_baseline(TetMesh tets, const TriMesh& input,
                                       const BaselineOptions& options, Context& ctx) {
  if (tets.num_tets() == 0 || tets.neighbors.size() != tets.num_tets())
    return make_error(ErrorCode::kInvalidOption,
                      "baseline: the tet mesh has " + std::to_string(tets.num_tets()) + " tets and " +
                          std::to_string(tets.neighbors.size()) + " neighbour records");
  if (input.num_faces() == 0 || input.face_labels.size() != input.num_faces())
    return make_error(ErrorCode::kInvalidOption,
                      "baseline: the input has " + std::to_string(input.num_faces()) + " faces and " +
                          std::to_string(input.face_labels.size()) + " face labels");
  Baseline b;
  auto t0 = Clock::now();
  try {
    b.tet_label = nearest_face_labels(tets, input, options.parallel);
  } catch (const std::exception& e) {
    return make_error(ErrorCode::kInternal, std::string("baseline: CGAL failed: ") + e.what());
  } catch (...) {
    return make_error(ErrorCode::kInternal, "baseline: CGAL failed");
  }
  std::vector<uint32_t> region_label;
  b.tet_region = label_groups(tets, b.tet_label, region_label);
  b.label_seconds = since(t0);
  if (Status s = ctx.check(); !s.ok()) return s.error();

  t0 = Clock::now();
  auto parts = extract_parts(tets, b.tet_region, region_label, ctx);
  if (!parts) return parts.error();
  b.parts = std::move(parts.value());
  b.parts_seconds = since(t0);

  t0 = Clock::now();
  auto thickness = measure_thickness(b.parts, options.thickness, ctx);
  if (!thickness) return thickness.error();
  b.thickness = std::move(thickness.value());
  b.thickness_seconds = since(t0);

  t0 = Clock::now();
  b.check = check_partset(b.parts, tets, input, options.verify);
  b.verify_seconds = since(t0);
  b.tet_mesh = std::move(tets);
  return b;
}

QualityFigures quality_figures(const PartSet& parts, const PartSetCheck& check,
                               const std::vector<ThicknessStats>& thickness,
                               double min_thickness_mm) {
  QualityFigures q;
  q.parts = parts.parts.size();
  q.interfaces = parts.interfaces.size();
  q.attribute_conformance = check.conformance;
  q.relative_volume_error = check.relative_volume_error;
  for (const PartCheck& p : check.parts) {
    const bool watertight = p.invalid == 0 && p.closed && p.manifold_edges && p.manifold_vertices &&
                            p.oriented;
    q.watertight_parts += watertight ? 1 : 0;
    q.connected_parts += p.invalid == 0 && p.connected ? 1 : 0;
    q.valid_parts += p.ok() ? 1 : 0;
  }
  q.verified = check.ok();
  q.message = check.message;

  double weighted_h = 0, scale_h = 0, folds = 0, rim_folds = 0, vector_area = 0;
  double interior_area = 0;  // surface_metrics' weights: the mean |H| is over the interfaces' area
  for (const Interface& f : parts.interfaces) {
    const SurfaceMetrics m = surface_metrics(parts.positions, f.triangles);
    q.interface_area_mm2 += m.area_mm2;
    weighted_h += m.mean_abs_curvature * m.interior_area_mm2;
    scale_h += mean_abs_curvature_at_scale(parts.positions, f.triangles, min_thickness_mm) * m.area_mm2;
    interior_area += m.interior_area_mm2;
    const FoldMetrics fm = fold_metrics(parts.positions, f.triangles, 30, min_thickness_mm);
    folds += fm.fold_fraction * m.area_mm2;
    rim_folds += fm.rim_fold_fraction * m.area_mm2;
    if (fm.flatness > 0) vector_area += m.area_mm2 / fm.flatness;
  }
  q.interface_mean_abs_curvature = interior_area > 0 ? weighted_h / interior_area : 0;
  if (q.interface_area_mm2 > 0) {
    q.interface_mean_abs_curvature_at_scale = scale_h / q.interface_area_mm2;
    q.interface_fold_fraction = folds / q.interface_area_mm2;
    q.interface_rim_fold_fraction = rim_folds / q.interface_area_mm2;
  }
  q.interface_area_over_disk = vector_area > 0 ? q.interface_area_mm2 / vector_area : 0;

  q.min_thickness_mm = min_thickness_mm;
  for (const ThicknessStats& t : thickness)
    for (const ThicknessSample& s : t.samples) {
      if (!std::isfinite(s.thickness_mm)) continue;  // misses are left out, as in thickness.h
      q.thickness_samples++;
      q.thickness_ok += s.thickness_mm >= min_thickness_mm ? 1 : 0;
      q.thickness_thin_input += s.input_mm < min_thickness_mm ? 1 : 0;
    }
  q.thickness_fraction_ok =
      q.thickness_samples ? static_cast<double>(q.thickness_ok) / q.thickness_samples : 1.0;
  // A thin_input sample is below the minimum (the part lies inside the input), so never ok.
  const size_t attainable = q.thickness_samples - q.thickness_thin_input;
  q.thickness_fraction_ok_attainable =
      attainable ? static_cast<double>(std::min(q.thickness_ok, attainable)) / attainable : 1.0;
  return q;
}

std::string quality_figures_json(const QualityFigures& q) {
  nlohmann::json j = {{"parts", q.parts},
                      {"interfaces", q.interfaces},
                      {"attribute_conformance", q.attribute_conformance},
                      {"relative_volume_error", q.relative_volume_error},
                      {"watertight_parts", q.watertight_parts},
                      {"connected_parts", q.connected_parts},
                      {"valid_parts", q.valid_parts},
                      {"verified", q.verified},
                      {"message", q.message},
                      {"interface_area_mm2", q.interface_area_mm2},
                      {"interface_mean_abs_curvature", q.interface_mean_abs_curvature},
                      {"interface_mean_abs_curvature_at_scale", q.interface_mean_abs_curvature_at_scale},
                      {"interface_fold_fraction", q.interface_fold_fraction},
                      {"interface_rim_fold_fraction", q.interface_rim_fold_fraction},
                      {"interface_area_over_disk", q.interface_area_over_disk},
                      {"thickness_samples", q.thickness_samples},
                      {"thickness_ok", q.thickness_ok},
                      {"thickness_fraction_ok", q.thickness_fraction_ok},
                      {"thickness_thin_input", q.thickness_thin_input},
                      {"thickness_fraction_ok_attainable", q.thickness_fraction_ok_attainable},
                      {"min_thickness_mm", q.min_thickness_mm}};
  return j.dump();
}

}  // namespace volseg
