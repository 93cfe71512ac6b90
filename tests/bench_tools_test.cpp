// The benchmark's baseline (nearest painted face per tet) and the quality
// figures both methods are judged by (volseg/baseline.h), checked against
// independent recomputations on a small fixture.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>

#include "volseg/baseline.h"
#include "volseg/discretize.h"
#include "volseg/fixtures.h"
#include "volseg/pipeline.h"
#include "volseg/validate.h"

namespace volseg {
namespace {

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec3 axpy(const Vec3& p, double s, const Vec3& d) { return {p[0] + s * d[0], p[1] + s * d[1], p[2] + s * d[2]}; }

// Squared distance from p to triangle abc (Ericson, Real-Time Collision Detection 5.1.5).
double point_triangle_d2(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = sub(b, a), ac = sub(c, a), ap = sub(p, a);
  const double d1 = dot(ab, ap), d2 = dot(ac, ap);
  auto d2to = [&](const Vec3& q) { const Vec3 d = sub(p, q); return dot(d, d); };
  if (d1 <= 0 && d2 <= 0) return d2to(a);
  const Vec3 bp = sub(p, b);
  const double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return d2to(b);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return d2to(axpy(a, d1 / (d1 - d3), ab));
  const Vec3 cp = sub(p, c);
  const double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return d2to(c);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return d2to(axpy(a, d2 / (d2 - d6), ac));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return d2to(axpy(b, (d4 - d3) / ((d4 - d3) + (d5 - d6)), sub(c, b)));
  const double denom = 1 / (va + vb + vc);
  const Vec3 q = axpy(axpy(a, vb * denom, ab), vc * denom, ac);
  return d2to(q);
}

double tri_area(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 n = cross(sub(b, a), sub(c, a));
  return 0.5 * std::sqrt(dot(n, n));
}

// The sphere with its cap: two labels, small enough for brute force.
struct Fixture {
  TriMesh input;
  TetMesh tets;
};
const Fixture& setup() {
  static const Fixture s = [] {
    Fixture out;
    Context ctx;
    ValidationResult v = validate(fixtures::sphere_with_cap(), {}, ctx);
    EXPECT_TRUE(v.report.ok());
    out.input = v.mesh.mesh;
    DiscretizeOptions o;
    o.target_tets = 20'000;
    auto t = run_tetgen(out.input, o, ctx);
    EXPECT_TRUE(t.ok()) << t.error().to_string();
    if (t) out.tets = std::move(t.value());
    return out;
  }();
  return s;
}

const Baseline& baseline() {
  static const Baseline b = [] {
    Context ctx;
    auto r = nearest_face_baseline(setup().tets, setup().input, {}, ctx);
    EXPECT_TRUE(r.ok()) << r.error().to_string();
    return r ? std::move(r.value()) : Baseline{};
  }();
  return b;
}

TEST(Baseline, EveryTetHasTheLabelOfTheNearestInputFace) {
  const Fixture& s = setup();
  const Baseline& b = baseline();
  ASSERT_EQ(b.tet_label.size(), s.tets.num_tets());
  const double scale = bounding_box(s.input.positions).diagonal();
  size_t checked = 0;
  for (size_t t = 0; t < s.tets.num_tets(); t += 17) {
    Vec3 c{0, 0, 0};
    for (uint32_t v : s.tets.tets[t])
      for (int k = 0; k < 3; ++k) c[k] += s.tets.positions[v][k] / 4;
    // Nearest distance per label, by brute force over every input face.
    std::map<uint32_t, double> best;
    for (size_t f = 0; f < s.input.num_faces(); ++f) {
      const Tri& tri = s.input.triangles[f];
      const double d2 = point_triangle_d2(c, s.input.positions[tri[0]], s.input.positions[tri[1]],
                                          s.input.positions[tri[2]]);
      auto [it, fresh] = best.try_emplace(s.input.face_labels[f], d2);
      if (!fresh) it->second = std::min(it->second, d2);
    }
    auto nearest = std::min_element(best.begin(), best.end(),
                                    [](auto& x, auto& y) { return x.second < y.second; });
    bool tie = false;
    for (auto& [label, d2] : best)
      if (label != nearest->first && std::sqrt(d2) - std::sqrt(nearest->second) < 1e-9 * scale)
        tie = true;
    if (tie) continue;
    EXPECT_EQ(b.tet_label[t], nearest->first) << "tet " << t;
    ++checked;
  }
  EXPECT_GT(checked, s.tets.num_tets() / 20);
}

TEST(Baseline, PartsAreTheMaximalFaceConnectedSingleLabelGroups) {
  const Fixture& s = setup();
  const Baseline& b = baseline();
  ASSERT_EQ(b.tet_region.size(), s.tets.num_tets());
  std::vector<int64_t> region_label(b.parts.parts.size() + 1, -1);
  for (const Part& p : b.parts.parts) {
    ASSERT_LT(p.region, region_label.size());
    region_label[p.region] = p.label;
  }
  for (size_t t = 0; t < s.tets.num_tets(); ++t) {
    ASSERT_LT(b.tet_region[t], region_label.size());
    EXPECT_EQ(region_label[b.tet_region[t]], b.tet_label[t]) << "tet " << t;
    for (int32_t n : s.tets.neighbors[t]) {
      if (n >= 0 && b.tet_label[n] == b.tet_label[t]) {
        EXPECT_EQ(b.tet_region[n], b.tet_region[t]) << "tets " << t << ", " << n;
      }
    }
  }
  std::set<uint32_t> labels(b.tet_label.begin(), b.tet_label.end());
  EXPECT_EQ(labels, std::set<uint32_t>({0, 1}));
  EXPECT_GE(b.parts.parts.size(), labels.size());
}

TEST(Baseline, PartVolumesAddUpToTheInput) {
  const Fixture& s = setup();
  const Baseline& b = baseline();
  double sum = 0;
  for (const Part& p : b.parts.parts) sum += p.volume_mm3;
  const double input = signed_volume(s.input);
  EXPECT_NEAR(sum, input, 1e-9 * input);
  EXPECT_NEAR(b.check.relative_volume_error, std::fabs(sum - input) / input, 1e-12);
  EXPECT_EQ(b.tet_mesh.num_tets(), s.tets.num_tets());  // the TetGen mesh, not refined
}

TEST(QualityFigures, ConformanceMatchesACountOverBoundaryFaces) {
  const Fixture& s = setup();
  const Baseline& b = baseline();
  // Per input face: the area of the tet boundary faces on it whose tet carries its label.
  std::vector<double> on(s.input.num_faces(), 0), good(s.input.num_faces(), 0);
  for (const BoundaryFace& f : s.tets.boundary) {
    const auto& tet = s.tets.tets[f.tet];
    const double a = tri_area(s.tets.positions[tet[kTetFace[f.local][0]]],
                              s.tets.positions[tet[kTetFace[f.local][1]]],
                              s.tets.positions[tet[kTetFace[f.local][2]]]);
    on[f.input_face] += a;
    if (b.tet_label[f.tet] == s.input.face_labels[f.input_face]) good[f.input_face] += a;
  }
  double num = 0, den = 0;
  for (size_t i = 0; i < s.input.num_faces(); ++i) {
    const double area = triangle_area(s.input, i);
    ASSERT_GT(on[i], 0) << "input face " << i << " has no boundary face";
    num += area * good[i] / on[i];
    den += area;
  }
  const QualityFigures q = quality_figures(b.parts, b.check, b.thickness, 1.0);
  EXPECT_NEAR(q.attribute_conformance, num / den, 1e-12);
  EXPECT_LE(q.attribute_conformance, 1.0);
  EXPECT_GT(q.attribute_conformance, 0.5);
}

TEST(QualityFigures, AreConsistentWithThePartsTheyDescribe) {
  const Baseline& b = baseline();
  const double min_mm = 1.0;
  const QualityFigures q = quality_figures(b.parts, b.check, b.thickness, min_mm);
  EXPECT_EQ(q.parts, b.parts.parts.size());
  EXPECT_EQ(q.interfaces, b.parts.interfaces.size());
  // Each interface appears once in the figures and once on each side among the parts.
  double sides = 0;
  for (const Part& p : b.parts.parts) sides += p.interface_area_mm2;
  EXPECT_NEAR(2 * q.interface_area_mm2, sides, 1e-9 * sides);
  EXPECT_GT(q.interface_area_mm2, 0);
  EXPECT_GT(q.interface_mean_abs_curvature, 0);
  EXPECT_GT(q.interface_mean_abs_curvature_at_scale, 0);  // the staircase's steps show at 1 mm
  EXPECT_LE(q.valid_parts, q.watertight_parts);
  EXPECT_LE(q.watertight_parts, q.parts);
  EXPECT_LE(q.connected_parts, q.parts);
  EXPECT_EQ(q.verified, b.check.ok());
  size_t hits = 0, ok = 0, thin = 0;
  for (const ThicknessStats& t : b.thickness) {
    hits += t.samples.size() - t.misses;
    for (const ThicknessSample& smp : t.samples) {
      ok += std::isfinite(smp.thickness_mm) && smp.thickness_mm >= min_mm ? 1 : 0;
      thin += std::isfinite(smp.thickness_mm) && smp.input_mm < min_mm ? 1 : 0;
    }
  }
  EXPECT_EQ(q.thickness_thin_input, thin);
  EXPECT_DOUBLE_EQ(q.thickness_fraction_ok_attainable,
                   thin < hits ? static_cast<double>(ok) / (hits - thin) : 1.0);
  EXPECT_EQ(q.thickness_samples, hits);
  EXPECT_GT(q.thickness_samples, 0u);
  EXPECT_EQ(q.thickness_ok, ok);
  EXPECT_DOUBLE_EQ(q.thickness_fraction_ok, static_cast<double>(ok) / hits);
  // A stricter minimum can only lower the fraction.
  const QualityFigures strict = quality_figures(b.parts, b.check, b.thickness, 100.0);
  EXPECT_LE(strict.thickness_ok, q.thickness_ok);
  EXPECT_EQ(strict.thickness_ok, 0u);  // no wall of the 50 mm sphere is 100 mm thick
  EXPECT_EQ(strict.thickness_thin_input, strict.thickness_samples);  // nor is the sphere
  EXPECT_EQ(strict.thickness_fraction_ok_attainable, 1.0);
}

TEST(QualityFigures, OfVolsegsSegmentationShowAConformingVerifiedSet) {
  SegmentOptions o;
  o.discretize.target_tets = 20'000;
  o.smooth.method = SmoothMethod::kFairing;  // fast; the figures do not depend on the method
  Context ctx;
  auto seg = segment(fixtures::sphere_with_cap(), o, ctx);
  ASSERT_TRUE(seg.ok()) << seg.error().to_string();
  const QualityFigures q = quality_figures(seg->parts, seg->check, seg->thickness_after, 1.0);
  EXPECT_EQ(q.verified, seg->check.ok());
  EXPECT_TRUE(q.verified) << q.message;
  EXPECT_EQ(q.attribute_conformance, 1.0);
  EXPECT_EQ(q.watertight_parts, q.parts);
  EXPECT_EQ(q.valid_parts, q.parts);
  EXPECT_LT(q.relative_volume_error, 1e-9);
  // Two regions, plus the pieces stage 4's bi-splits added.
  size_t added = 0;
  for (const SplitRecord& s : seg->extraction.splits) added += s.pieces.size() - 1;
  EXPECT_EQ(q.parts, 2u + added);
}

TEST(QualityFigures, JsonHasEveryField) {
  const Baseline& b = baseline();
  const QualityFigures q = quality_figures(b.parts, b.check, b.thickness, 1.0);
  const auto j = nlohmann::json::parse(quality_figures_json(q));
  const std::set<std::string> expected = {
      "parts", "interfaces", "attribute_conformance", "relative_volume_error",
      "watertight_parts", "connected_parts", "valid_parts", "verified", "message",
      "interface_area_mm2", "interface_mean_abs_curvature", "interface_mean_abs_curvature_at_scale",
      "interface_fold_fraction",
      "interface_rim_fold_fraction", "interface_area_over_disk", "thickness_samples", "thickness_ok",
      "thickness_fraction_ok", "thickness_thin_input", "thickness_fraction_ok_attainable",
      "min_thickness_mm"};
  std::set<std::string> keys;
  for (auto it = j.begin(); it != j.end(); ++it) keys.insert(it.key());
  EXPECT_EQ(keys, expected);
  EXPECT_EQ(j["parts"].get<size_t>(), q.parts);
  EXPECT_EQ(j["verified"].get<bool>(), q.verified);
  EXPECT_DOUBLE_EQ(j["attribute_conformance"].get<double>(), q.attribute_conformance);
  EXPECT_DOUBLE_EQ(j["interface_area_mm2"].get<double>(), q.interface_area_mm2);
  EXPECT_DOUBLE_EQ(j["thickness_fraction_ok"].get<double>(), q.thickness_fraction_ok);
  EXPECT_DOUBLE_EQ(j["interface_fold_fraction"].get<double>(), q.interface_fold_fraction);
  EXPECT_GE(q.interface_area_over_disk, 1.0);  // an area is never below its vector area
  EXPECT_LE(q.interface_rim_fold_fraction, 1.0);
}

TEST(Baseline, RejectsEmptyInputs) {
  Context ctx;
  auto no_tets = nearest_face_baseline(TetMesh{}, setup().input, {}, ctx);
  ASSERT_FALSE(no_tets.ok());
  EXPECT_EQ(no_tets.error().code, ErrorCode::kInvalidOption);
  auto no_faces = nearest_face_baseline(setup().tets, TriMesh{}, {}, ctx);
  ASSERT_FALSE(no_faces.ok());
  EXPECT_EQ(no_faces.error().code, ErrorCode::kInvalidOption);
}

TEST(Baseline, LabelsDoNotDependOnThreads) {
  BaselineOptions serial;
  serial.parallel = false;
  Context ctx;
  auto r = nearest_face_baseline(setup().tets, setup().input, serial, ctx);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_EQ(r->tet_label, baseline().tet_label);
  EXPECT_EQ(r->tet_region, baseline().tet_region);
}

}  // namespace
}  // namespace volseg
