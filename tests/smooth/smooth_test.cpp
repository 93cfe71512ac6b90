#include "volseg/smooth.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <set>

#include "test_support.h"
#include "grid_scene.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"
#include "volseg/paint.h"
#include "volseg/pipeline.h"
#include "volseg/thickness.h"
#include "volseg/parts.h"
#include "volseg/verify.h"

namespace volseg {
namespace {

using Scene = test::GridScene;

using test::TetGrid;

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double len(const Vec3& a) { return std::sqrt(dot(a, a)); }

using test::surface_distance;

// Interface area and mean |H| computed here from angles (not from the
// smoother's cotangent-of-cross-product code): |H| = |Σ (cot α + cot β)(xj - xi)| / (4 A_i),
// averaged with the vertex areas A_i (metrics.h: the mean over the surface).
struct AreaH {
  double area = 0, mean_abs_h = 0;
};
AreaH area_and_h(const std::vector<Vec3>& pos, const std::vector<Tri>& tris) {
  std::map<uint32_t, Vec3> lap;
  std::map<uint32_t, double> area;
  std::map<std::pair<uint32_t, uint32_t>, int> uses;
  AreaH r;
  for (const Tri& t : tris) {
    const double a = 0.5 * len(cross(sub(pos[t[1]], pos[t[0]]), sub(pos[t[2]], pos[t[0]])));
    r.area += a;
    for (int k = 0; k < 3; ++k) {
      const uint32_t i = t[(k + 1) % 3], j = t[(k + 2) % 3], o = t[k];
      area[o] += a / 3;
      uses[{std::min(i, j), std::max(i, j)}]++;
      const Vec3 u = sub(pos[i], pos[o]), w = sub(pos[j], pos[o]);
      const double angle = std::acos(std::clamp(dot(u, w) / (len(u) * len(w)), -1.0, 1.0));
      const double cot = std::cos(angle) / std::sin(angle);
      const Vec3 e = sub(pos[j], pos[i]);
      for (int c = 0; c < 3; ++c) {
        lap[i][c] += cot * e[c];
        lap[j][c] -= cot * e[c];
      }
    }
  }
  std::set<uint32_t> boundary;
  for (const auto& [e, n] : uses)
    if (n != 2) boundary.insert(e.first), boundary.insert(e.second);
  double sum = 0, weight = 0;
  for (const auto& [v, l] : lap) {
    if (boundary.count(v) || area[v] <= 0) continue;
    sum += len(l) / 4;
    weight += area[v];
  }
  if (weight > 0) r.mean_abs_h = sum / weight;
  return r;
}

// A staircase interface: two parts split by an oblique plane through whole cubes.
Scene oblique(int n = 12) {
  const double c = 0.5 * n * (1 + 0.6 + 0.3);
  return test::partition_grid(test::make_tet_grid(n, n, n),
                    [c](const Vec3& p) { return p[0] + 0.6 * p[1] + 0.3 * p[2] < c ? 0u : 1u; }, {0, 1});
}

// Three parts around a vertical axis: a junction curve along it.
Scene sectors(int n = 12) {
  const double m = 0.5 * n;
  return test::partition_grid(test::make_tet_grid(n, n, n), [m](const Vec3& p) {
    const double a = std::atan2(p[1] - m + 0.3 * (p[2] - m), p[0] - m);
    return a < -1.0 ? 0u : (a < 1.3 ? 1u : 2u);
  }, {0, 1, 2});
}


// A real mesh (CGAL demo data) scaled to 100 mm along its longest side and
// painted with paint().
AttributedMesh painted_real(const std::string& name, const PaintOptions& po) {
  auto r = read_mesh(test::real_mesh_path(name));
  EXPECT_TRUE(r.ok()) << r.error().to_string();
  TriMesh m = std::move(r.value().mesh);
  const BoundingBox bb = bounding_box(m.positions);
  double extent = 0;
  for (int k = 0; k < 3; ++k) extent = std::max(extent, bb.max[k] - bb.min[k]);
  for (Vec3& p : m.positions)
    for (double& c : p) c *= 100 / extent;
  return paint(std::move(m), po);
}

struct MeshScene {
  std::string name;
  AttributedMesh input;  // validated
  TetMesh tets;
  PartSet ps;
};

// Stages 1-2 and the parts, once per process (TetGen is the slow part);
// smoothed: with segment()'s own smoothing stage as well.
const MeshScene& mesh_scene(int which, bool smoothed = false) {
  static std::map<std::pair<int, bool>, MeshScene> cache;
  auto it = cache.find({which, smoothed});
  if (it != cache.end()) return it->second;
  MeshScene f;
  AttributedMesh input;
  switch (which) {
    case 0: f.name = "sphere_with_cap", input = fixtures::sphere_with_cap(); break;
    case 1: f.name = "cube_six_colors", input = fixtures::cube_six_colors(); break;
    case 2: f.name = "torus_two_bands", input = fixtures::torus_two_bands(); break;
    case 3: f.name = "dumbbell_with_ring", input = fixtures::dumbbell_with_ring(); break;
    case 4: {
      PaintOptions po;
      po.labels = 3;
      f.name = "knot1 3 patches", input = painted_real("knot1.off", po);
      break;
    }
    case 6: {
      PaintOptions po;
      po.labels = 4;
      f.name = "elephant 4 patches", input = painted_real("elephant.off", po);
      break;
    }
    case 7: {
      PaintOptions po;
      po.labels = 3;
      f.name = "fandisk 3 patches", input = painted_real("fandisk.off", po);
      break;
    }
    default: {
      // Height bands cut the knot's tube many times: 12 interfaces with junctions.
      PaintOptions po;
      po.labels = 3;
      po.method = PaintMethod::kHeightBands;
      f.name = "knot1 3 bands", input = painted_real("knot1.off", po);
      break;
    }
  }
  SegmentOptions opt;
  opt.discretize.target_tets = 20'000;
  opt.smoothing = smoothed;  // off: the parts as the partition left them
  opt.extraction = false;    // stage 3 alone: §3.4's plane cuts would add flat interfaces
  opt.verify = false;
  Context ctx;
  auto seg = segment(std::move(input), opt, ctx);
  EXPECT_TRUE(seg.ok()) << f.name << ": " << seg.error().to_string();
  if (seg.ok()) {
    f.input = std::move(seg->input);
    f.tets = std::move(seg->tet_mesh);
    f.ps = std::move(seg->parts);
  }
  return cache.emplace(std::make_pair(which, smoothed), std::move(f)).first->second;
}

std::set<uint32_t> outer_vertices(const TetMesh& tm) {
  std::set<uint32_t> out;
  for (const BoundaryFace& bf : tm.boundary)
    for (int k = 0; k < 3; ++k) out.insert(tm.tets[bf.tet][kTetFace[bf.local][k]]);
  return out;
}

// Every property smoothing must keep or bring, checked from the positions
// alone (nothing from the stats is trusted except where compared).
// must_improve: area and mean |H| strictly lower on every interface with free
// vertices (off for parts smoothed already, where they only must not rise).
void expect_smoothed(const TetMesh& tm, const PartSet& ps0, const TriMesh& input,
                     const SmoothOptions& o, const SmoothResult& r, bool must_improve = true) {
  ASSERT_EQ(r.positions.size(), ps0.positions.size());
  // The outer surface never moves.
  for (uint32_t v : outer_vertices(tm)) ASSERT_EQ(r.positions[v], ps0.positions[v]) << "outer vertex " << v;
  // Every tet stays positive: the tets still tile the solid.
  for (size_t t = 0; t < tm.num_tets(); ++t) {
    const auto& q = tm.tets[t];
    const Vec3 &a = r.positions[q[0]], &b = r.positions[q[1]], &c = r.positions[q[2]], &d = r.positions[q[3]];
    ASSERT_GT(dot(sub(b, a), cross(sub(c, a), sub(d, a))), 0) << "tet " << t;
  }
  // No vertex violates the minimum thickness that did not violate it before,
  // and (allow_moves_away) none of those got closer.
  size_t moved = 0;
  for (size_t v = 0; v < r.positions.size(); ++v) {
    if (r.positions[v] == ps0.positions[v]) continue;
    ++moved;
    const double after = surface_distance(input, r.positions[v]);
    if (after >= o.min_thickness_mm) continue;
    const double before = surface_distance(input, ps0.positions[v]);
    EXPECT_LT(before, o.min_thickness_mm) << "vertex " << v << " now violates: " << after;
    if (o.allow_moves_away) {
      EXPECT_GE(after, before - 1e-12) << "vertex " << v << " got closer";
    }
  }
  EXPECT_GT(moved, 0u);
  // Validity of the parts: as good as before (the grown partitions can be
  // non-manifold at some vertices before smoothing already), no overlap.
  PartSet ps = ps0;
  ASSERT_TRUE(update_positions(ps, r.positions).ok());
  TetMesh moved_tm = tm;
  moved_tm.positions = r.positions;
  const PartSetCheck before = check_partset(ps0, tm, input);
  const PartSetCheck after = check_partset(ps, moved_tm, input);
  EXPECT_EQ(after.ok(), before.ok()) << after.message;
  ASSERT_EQ(after.parts.size(), before.parts.size());
  for (size_t p = 0; p < after.parts.size(); ++p) {
    const PartCheck &pb = before.parts[p], &pa = after.parts[p];
    EXPECT_TRUE(pa.closed && pa.oriented && pa.outward && pa.intersection_free) << pa.message;
    EXPECT_EQ(pa.manifold_edges, pb.manifold_edges);
    EXPECT_EQ(pa.manifold_vertices, pb.manifold_vertices);
    EXPECT_EQ(pa.connected, pb.connected);
    EXPECT_EQ(pa.single_label, pb.single_label);
  }
  EXPECT_TRUE(after.overlap.ok()) << after.overlap.message;
  EXPECT_TRUE(after.overlap.checked_intersections);
  EXPECT_LT(after.relative_volume_error, 1e-9);
  EXPECT_EQ(after.conformance, before.conformance);
  EXPECT_EQ(after.interface_mismatches, 0u);
  EXPECT_EQ(after.stale_positions, 0u);
  // Smoother interfaces: area and mean |H| (computed here) lower on every
  // interface that had free vertices; the stats agree on the area.
  ASSERT_EQ(r.stats.interfaces.size(), ps0.interfaces.size());
  for (size_t i = 0; i < ps0.interfaces.size(); ++i) {
    const InterfaceSmoothStats& st = r.stats.interfaces[i];
    const AreaH h0 = area_and_h(ps0.positions, ps0.interfaces[i].triangles);
    const AreaH h1 = area_and_h(r.positions, ps0.interfaces[i].triangles);
    EXPECT_NEAR(st.area_before_mm2, h0.area, 1e-9 * h0.area);
    EXPECT_NEAR(st.area_after_mm2, h1.area, 1e-9 * h0.area);
    EXPECT_NEAR(st.mean_abs_h_before, h0.mean_abs_h, 1e-6 * h0.mean_abs_h);
    EXPECT_EQ(st.vertices, st.free_vertices + st.outer_vertices + st.junction_vertices +
                               st.kept_vertices);
    // Eq. 11 never rises from one outer iteration to the next (Fig. 18).
    for (size_t k = 1; k < st.fitness.size(); ++k)
      EXPECT_LE(st.fitness[k], st.fitness[k - 1]) << "interface " << st.a << "-" << st.b << " iteration " << k;
    if (st.free_vertices == 0) continue;
    ASSERT_GE(st.fitness.size(), 2u);
    EXPECT_LE(st.fitness.back(), st.fitness.front());
    // By construction (step 5): neither rises on any interface, even when
    // smoothing what was smoothed already (the tolerance covers the two ways
    // of computing the cotangents).
    EXPECT_LE(h1.area, h0.area * (1 + 1e-9)) << "interface " << st.a << "-" << st.b;
    EXPECT_LE(h1.mean_abs_h, h0.mean_abs_h * (1 + 1e-9)) << "interface " << st.a << "-" << st.b;
    if (!must_improve) continue;
    EXPECT_LT(h1.area, h0.area) << "interface " << st.a << "-" << st.b;
    EXPECT_LT(h1.mean_abs_h, h0.mean_abs_h) << "interface " << st.a << "-" << st.b;
    EXPECT_LT(st.fitness.back(), st.fitness.front());
  }
  // Summed over all interfaces, stopped ones included (junction curves next to
  // them may still move): no rise either.
  for (size_t k = 1; k < r.stats.fitness.size(); ++k) EXPECT_LE(r.stats.fitness[k], r.stats.fitness[k - 1]) << k;
}

// Per-interface numbers, printed with SMOOTH_VERBOSE=1 (for docs/method-smoothing.md).
void print_stats(const char* name, const SmoothResult& r) {
  const SmoothStats& s = r.stats;
  std::printf("%s: %.3f s (setup %.3f, optimize %.3f, guards %.3f), %u iterations, %llu evaluations\n", name,
              s.seconds, s.setup_seconds, s.optimize_seconds, s.guard_seconds, s.iterations,
              static_cast<unsigned long long>(s.fitness_evaluations));
  for (const auto& i : s.interfaces) {
    std::printf("  %u-%u: %zu v (%zu free, %zu outer, %zu junction, %zu kept) area %.2f -> %.2f, |H| %.4f -> %.4f, "
                "it %u, rejected thickness %llu inversion %llu fitness %llu, thin %zu -> %zu, frozen %zu band max %.2f mean %.2f\n",
                i.a, i.b, i.vertices, i.free_vertices, i.outer_vertices, i.junction_vertices,
                i.kept_vertices, i.area_before_mm2, i.area_after_mm2, i.mean_abs_h_before,
                i.mean_abs_h_after, i.iterations, static_cast<unsigned long long>(i.thickness_rejections),
                static_cast<unsigned long long>(i.inversion_rejections),
                static_cast<unsigned long long>(i.fitness_rejections), i.thin_vertices_before,
                i.thin_vertices_after, i.frozen_vertices, i.frozen_band_max_mm, i.frozen_band_mean_mm);
  }
  std::printf("  junction curve %zu fixed %zu (rejected %llu / %llu / %llu), interior %zu (rejected %llu)\n",
              s.junction_curve_vertices, s.junction_fixed_vertices,
              static_cast<unsigned long long>(s.junction_thickness_rejections),
              static_cast<unsigned long long>(s.junction_inversion_rejections),
              static_cast<unsigned long long>(s.junction_fitness_rejections), s.interior_vertices,
              static_cast<unsigned long long>(s.interior_inversion_rejections));
}

void report(const std::string& name, size_t tets, const SmoothResult& r) {
  const SmoothStats& s = r.stats;
  double h0 = 0, h1 = 0;
  size_t n = 0, frozen = 0;
  double band = 0;
  for (const auto& i : s.interfaces) {
    if (!i.free_vertices) continue;
    h0 += i.mean_abs_h_before, h1 += i.mean_abs_h_after, ++n;
    frozen += i.frozen_vertices;
    band = std::max(band, i.frozen_band_max_mm);
  }
  std::printf("[ smooth ] %-20s %7zu tets %2zu interfaces: area -%.1f%%, mean |H| -%.1f%%, %.3f s "
              "(%.3f s per 100k tets), %u iterations, frozen %zu (band <= %.2f mm)\n",
              name.c_str(), tets, s.interfaces.size(), 100 * (1 - s.area_after_mm2 / s.area_before_mm2),
              n ? 100 * (1 - h1 / h0) : 0.0, s.seconds, s.seconds * 1e5 / tets, s.iterations, frozen, band);
}

TEST(SmoothTest, StaircaseBecomesSmootherAndPartsStayValid) {
  Scene s = oblique();
  SmoothOptions o;
  Context ctx;
  auto r = smooth_interfaces(s.g.tets, s.ps, s.g.input, o, ctx);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  expect_smoothed(s.g.tets, s.ps, s.g.input, o, *r);
  const InterfaceSmoothStats& st = r->stats.interfaces[0];
  EXPECT_GT(st.free_vertices, 0u);
  EXPECT_EQ(st.junction_vertices, 0u);
  // Fig. 18: the fitness falls; one value per outer iteration plus the start.
  EXPECT_EQ(st.fitness.size(), st.iterations + 1);
  EXPECT_EQ(r->stats.fitness.size(), r->stats.iterations + 1);
  EXPECT_GT(r->stats.fitness_evaluations, 0u);
}

TEST(SmoothTest, FairingAlsoSmoothsWithTheSameGuards) {
  Scene s = oblique();
  SmoothOptions o;
  o.method = SmoothMethod::kFairing;
  Context ctx;
  auto r = smooth_interfaces(s.g.tets, s.ps, s.g.input, o, ctx);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  expect_smoothed(s.g.tets, s.ps, s.g.input, o, *r);
}

TEST(SmoothTest, JunctionCurvesMoveOnlyWhenAsked) {
  Scene s = sectors();
  // Junction vertices: on two or more interfaces, off the outer surface.
  std::map<uint32_t, std::set<size_t>> on;
  for (size_t i = 0; i < s.ps.interfaces.size(); ++i)
    for (const Tri& t : s.ps.interfaces[i].triangles)
      for (uint32_t v : t) on[v].insert(i);
  const std::set<uint32_t> outer = outer_vertices(s.g.tets);
  std::vector<uint32_t> junction;
  for (const auto& [v, set] : on)
    if (set.size() >= 2 && !outer.count(v)) junction.push_back(v);
  ASSERT_GT(junction.size(), 3u);
  for (JunctionMode mode : {JunctionMode::kFixed, JunctionMode::kCurve}) {
    SmoothOptions o;
    o.junctions = mode;
    Context ctx;
    auto r = smooth_interfaces(s.g.tets, s.ps, s.g.input, o, ctx);
    ASSERT_TRUE(r.ok()) << r.error().to_string();
    expect_smoothed(s.g.tets, s.ps, s.g.input, o, *r);
    size_t moved = 0;
    for (uint32_t v : junction) moved += r->positions[v] != s.ps.positions[v];
    if (mode == JunctionMode::kFixed) {
      EXPECT_EQ(moved, 0u);
      EXPECT_EQ(r->stats.junction_curve_vertices, 0u);
    } else {
      EXPECT_GT(moved, 0u);
      EXPECT_EQ(r->stats.junction_curve_vertices + r->stats.junction_fixed_vertices, junction.size());
    }
  }
}

TEST(SmoothTest, ThicknessConstraintBindsAndHolds) {
  // A minimum thicker than the grid step: many interface vertices start too close.
  Scene s = oblique();
  for (bool literal : {false, true}) {
    SmoothOptions o;
    o.min_thickness_mm = 2.5;
    if (literal) o.allow_moves_away = false, o.backtracking = 0;
    Context ctx;
    auto r = smooth_interfaces(s.g.tets, s.ps, s.g.input, o, ctx);
    ASSERT_TRUE(r.ok()) << r.error().to_string();
    expect_smoothed(s.g.tets, s.ps, s.g.input, o, *r);
    const InterfaceSmoothStats& st = r->stats.interfaces[0];
    EXPECT_GT(st.thin_vertices_before, 0u);
    EXPECT_GT(st.thickness_rejections, 0u);
    EXPECT_LE(st.thin_vertices_after, st.thin_vertices_before);
    if (literal) {
      // Algorithm 1 as written: a vertex too close can only jump out of the band.
      for (size_t v = 0; v < r->positions.size(); ++v)
        if (r->positions[v] != s.ps.positions[v]) {
          EXPECT_GE(surface_distance(s.g.input, r->positions[v]), o.min_thickness_mm) << v;
        }
    }
  }
}

TEST(SmoothTest, SameSeedSameResultAnyThreadCount) {
  Scene s = sectors();
  SmoothOptions o;
  Context ctx;
  auto a = smooth_interfaces(s.g.tets, s.ps, s.g.input, o, ctx);
  auto b = smooth_interfaces(s.g.tets, s.ps, s.g.input, o, ctx);
  o.parallel = false;
  auto serial = smooth_interfaces(s.g.tets, s.ps, s.g.input, o, ctx);
  o.parallel = true;
  o.seed = 7;
  auto other = smooth_interfaces(s.g.tets, s.ps, s.g.input, o, ctx);
  ASSERT_TRUE(a.ok() && b.ok() && serial.ok() && other.ok());
  EXPECT_EQ(a->positions, b->positions);
  EXPECT_EQ(a->positions, serial->positions);
  EXPECT_EQ(a->stats.fitness, serial->stats.fitness);
  EXPECT_NE(a->positions, other->positions);  // the DE's random choices matter
  // Fairing has no random choice: the seed does not change it.
  o.method = SmoothMethod::kFairing;
  auto f1 = smooth_interfaces(s.g.tets, s.ps, s.g.input, o, ctx);
  o.seed = 99;
  auto f2 = smooth_interfaces(s.g.tets, s.ps, s.g.input, o, ctx);
  ASSERT_TRUE(f1.ok() && f2.ok());
  EXPECT_EQ(f1->positions, f2->positions);
}

TEST(SmoothTest, CancelledContextStops) {
  Scene s = oblique();
  Context before;
  before.cancel();
  auto r = smooth_interfaces(s.g.tets, s.ps, s.g.input, {}, before);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kCancelled);
  // Cancelled from the progress callback after the first outer iteration.
  Context during;
  int calls = 0;
  during.set_progress_callback([&](std::string_view stage, double) {
    if (stage == "smooth" && ++calls == 1) during.cancel();
  });
  auto r2 = smooth_interfaces(s.g.tets, s.ps, s.g.input, {}, during);
  ASSERT_FALSE(r2.ok());
  EXPECT_EQ(r2.error().code, ErrorCode::kCancelled);
  EXPECT_EQ(calls, 1);
}

TEST(SmoothTest, BadOptionsAndMismatchedInputsAreErrors) {
  Scene s = oblique(4);
  Context ctx;
  auto code = [&](const SmoothOptions& o) {
    auto r = smooth_interfaces(s.g.tets, s.ps, s.g.input, o, ctx);
    return r.ok() ? ErrorCode::kOk : r.error().code;
  };
  const std::vector<std::function<void(SmoothOptions&)>> bad = {
      [](SmoothOptions& o) { o.population = 3; },       [](SmoothOptions& o) { o.de_f = 0; },
      [](SmoothOptions& o) { o.de_cr = 1.5; },          [](SmoothOptions& o) { o.generations = 0; },
      [](SmoothOptions& o) { o.outer_iterations = 0; }, [](SmoothOptions& o) { o.min_thickness_mm = -1; },
      [](SmoothOptions& o) { o.gamma = NAN; },          [](SmoothOptions& o) { o.fairing_step = 0; },
      [](SmoothOptions& o) { o.min_volume_ratio = 1; }, [](SmoothOptions& o) { o.backtracking = 99; },
  };
  for (const auto& set : bad) {
    SmoothOptions o;
    set(o);
    EXPECT_EQ(code(o), ErrorCode::kInvalidOption);
  }
  PartSet fewer = s.ps;
  fewer.positions.pop_back();
  EXPECT_EQ(smooth_interfaces(s.g.tets, fewer, s.g.input, {}, ctx).error().code, ErrorCode::kInvalidOption);
  PartSet wild = s.ps;
  wild.interfaces[0].triangles[0][0] = 1u << 30;
  EXPECT_EQ(smooth_interfaces(s.g.tets, wild, s.g.input, {}, ctx).error().code, ErrorCode::kInvalidOption);
  EXPECT_EQ(smooth_interfaces(s.g.tets, s.ps, TriMesh{}, {}, ctx).error().code, ErrorCode::kInvalidOption);
  // Without a thickness constraint the input surface is not needed.
  SmoothOptions free_o;
  free_o.min_thickness_mm = 0;
  EXPECT_TRUE(smooth_interfaces(s.g.tets, s.ps, TriMesh{}, free_o, ctx).ok());
}

TEST(SmoothTest, EnclosedInterfaceIsKept) {
  // A ball inside a box: its interface has no fixed vertex, and a minimal
  // surface without a boundary is a point, so it must not move.
  Scene s = test::partition_grid(test::make_tet_grid(8, 8, 8), [](const Vec3& p) {
    const double dx = p[0] - 4, dy = p[1] - 4, dz = p[2] - 4;
    return dx * dx + dy * dy + dz * dz < 2.5 * 2.5 ? 1u : 0u;
  }, {0, 1});
  Context ctx;
  auto r = smooth_interfaces(s.g.tets, s.ps, s.g.input, {}, ctx);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_EQ(r->positions, s.ps.positions);
  ASSERT_EQ(r->stats.interfaces.size(), 1u);
  EXPECT_EQ(r->stats.interfaces[0].free_vertices, 0u);
  EXPECT_EQ(r->stats.interfaces[0].kept_vertices, r->stats.interfaces[0].vertices);
}

TEST(SmoothTest, NonPositiveInputTetFreezesItsVertices) {
  Scene s = oblique();
  // Invert one tet touching the interface: the tiling argument no longer holds
  // around it, so its vertices must stay where they are.
  const Tri& t0 = s.ps.interfaces[0].triangles[s.ps.interfaces[0].triangles.size() / 2];
  TetMesh tm = s.g.tets;
  size_t bad = tm.num_tets();
  for (size_t t = 0; t < tm.num_tets() && bad == tm.num_tets(); ++t)
    for (uint32_t v : tm.tets[t])
      if (v == t0[0]) bad = t;
  ASSERT_LT(bad, tm.num_tets());
  std::swap(tm.tets[bad][0], tm.tets[bad][1]);
  Context ctx;
  auto r = smooth_interfaces(tm, s.ps, s.g.input, {}, ctx);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_EQ(r->stats.degenerate_tets, 1u);
  for (uint32_t v : tm.tets[bad]) EXPECT_EQ(r->positions[v], s.ps.positions[v]);
  EXPECT_NE(r->positions, s.ps.positions);
  ASSERT_FALSE(ctx.warnings().empty());
  EXPECT_NE(ctx.warnings()[0].find("non-positive"), std::string::npos);
  const InterfaceSmoothStats& st = r->stats.interfaces[0];
  EXPECT_GT(st.kept_vertices, 0u);
  EXPECT_EQ(st.vertices, st.free_vertices + st.outer_vertices + st.junction_vertices + st.kept_vertices);
}

class SmoothMeshes : public ::testing::TestWithParam<int> {};

// Fig. 20 numbers of the parts (all parts pooled): min, median and the
// fraction of samples at least min_thickness_mm thick.
struct Pooled {
  size_t samples = 0, misses = 0;
  double min = INFINITY, median = 0, fraction = 0;
};
Pooled pooled_thickness(const PartSet& ps, double min_mm) {
  ThicknessOptions to;
  to.min_thickness_mm = min_mm;
  Context ctx;
  auto t = measure_thickness(ps, to, ctx);
  EXPECT_TRUE(t.ok()) << t.error().to_string();
  Pooled p;
  if (!t.ok()) return p;
  std::vector<double> all;
  for (const ThicknessStats& st : *t) {
    p.misses += st.misses;
    for (const ThicknessSample& smp : st.samples)
      if (std::isfinite(smp.thickness_mm)) all.push_back(smp.thickness_mm);
  }
  p.samples = all.size();
  if (all.empty()) return p;
  std::sort(all.begin(), all.end());
  p.min = all.front();
  p.median = all[all.size() / 2];
  p.fraction = static_cast<double>(all.end() - std::lower_bound(all.begin(), all.end(), min_mm)) / all.size();
  return p;
}

TEST_P(SmoothMeshes, SmootherValidAndThick) {
  const MeshScene& f = mesh_scene(GetParam());
  ASSERT_FALSE(f.ps.parts.empty());
  SCOPED_TRACE(f.name);
  const Pooled t0 = pooled_thickness(f.ps, 1.0);
  EXPECT_GT(t0.samples, 0u);
  EXPECT_EQ(t0.misses, 0u);  // closed parts: every inward ray hits the part again
  for (SmoothMethod method : {SmoothMethod::kDifferentialEvolution, SmoothMethod::kFairing}) {
    SmoothOptions o;
    o.method = method;
    Context ctx;
    auto r = smooth_interfaces(f.tets, f.ps, f.input.mesh, o, ctx);
    ASSERT_TRUE(r.ok()) << r.error().to_string();
    expect_smoothed(f.tets, f.ps, f.input.mesh, o, *r);
    report(f.name + (method == SmoothMethod::kFairing ? " fair" : " DE"), f.tets.num_tets(), *r);
    PartSet ps = f.ps;
    ASSERT_TRUE(update_positions(ps, r->positions).ok());
    const Pooled t1 = pooled_thickness(ps, 1.0);
    EXPECT_EQ(t1.misses, 0u);
    std::printf("[ thick  ] %-20s samples %zu: min %.2f -> %.2f mm, median %.2f -> %.2f mm, >= 1 mm %.1f%% -> %.1f%%\n",
                f.name.c_str(), t1.samples, t0.min, t1.min, t0.median, t1.median, 100 * t0.fraction,
                100 * t1.fraction);
    if (std::getenv("SMOOTH_VERBOSE")) print_stats(f.name.c_str(), *r);
  }
}

INSTANTIATE_TEST_SUITE_P(FixturesAndRealMeshes, SmoothMeshes, ::testing::Range(0, 8));

// segment() smooths by default; smoothing its parts again is a pass that starts
// near where the guards stopped the first. The state after the guards is not
// the one the DE evaluated, and the cube's junction curves keep moving next to
// stopped interfaces, so without the per-interface acceptance this pass raised
// f* and the area of cube interfaces. It must keep every property and never
// raise any interface's f*.
TEST(SmoothTest, SmoothingSmoothedPartsNeverRaisesFitness) {
  const MeshScene& f = mesh_scene(1, /*smoothed=*/true);
  ASSERT_FALSE(f.ps.parts.empty());
  for (SmoothMethod method : {SmoothMethod::kDifferentialEvolution, SmoothMethod::kFairing}) {
    SmoothOptions o;
    o.method = method;
    Context ctx;
    auto r = smooth_interfaces(f.tets, f.ps, f.input.mesh, o, ctx);
    ASSERT_TRUE(r.ok()) << r.error().to_string();
    expect_smoothed(f.tets, f.ps, f.input.mesh, o, *r, /*must_improve=*/false);
    EXPECT_GT(r->stats.junction_curve_vertices, 0u);
    report(std::string("cube again") + (method == SmoothMethod::kFairing ? " fair" : " DE"), f.tets.num_tets(), *r);
    if (std::getenv("SMOOTH_VERBOSE")) print_stats("cube again", *r);
  }
}

// The measurements of docs/method-smoothing.md: every variant on every scene.
// Run with --gtest_also_run_disabled_tests --gtest_filter=*Variants*.
TEST(SmoothMeasure, DISABLED_Variants) {
  struct Variant {
    const char* name;
    std::function<void(SmoothOptions&)> set;
  };
  const std::vector<Variant> variants = {
      {"DE (defaults)", [](SmoothOptions&) {}},
      {"DE, Algorithm 1 literal", [](SmoothOptions& o) { o.backtracking = 0, o.allow_moves_away = false; }},
      {"DE, no backtracking", [](SmoothOptions& o) { o.backtracking = 0; }},
      {"DE, no moves away", [](SmoothOptions& o) { o.allow_moves_away = false; }},
      {"DE, junctions fixed", [](SmoothOptions& o) { o.junctions = JunctionMode::kFixed; }},
      {"DE, interior relaxed", [](SmoothOptions& o) { o.relax_interior = true; }},
      {"DE, min_volume_ratio 0", [](SmoothOptions& o) { o.min_volume_ratio = 0; }},
      {"DE, cotangent d_i", [](SmoothOptions& o) { o.de_weights = LaplacianWeights::kCotangent; }},
      {"DE, NP 8 G 10", [](SmoothOptions& o) { o.population = 8, o.generations = 10; }},
      {"DE, NP 32 G 60", [](SmoothOptions& o) { o.population = 32, o.generations = 60; }},
      {"DE, CR 0.1", [](SmoothOptions& o) { o.de_cr = 0.1; }},
      {"DE, seed 2", [](SmoothOptions& o) { o.seed = 2; }},
      {"fairing (defaults)", [](SmoothOptions& o) { o.method = SmoothMethod::kFairing; }},
      {"fairing, cotangent", [](SmoothOptions& o) {
         o.method = SmoothMethod::kFairing, o.fairing_weights = LaplacianWeights::kCotangent;
       }},
      {"fairing, 5 sweeps", [](SmoothOptions& o) { o.method = SmoothMethod::kFairing, o.fairing_sweeps = 5; }},
      {"fairing, literal", [](SmoothOptions& o) {
         o.method = SmoothMethod::kFairing, o.backtracking = 0, o.allow_moves_away = false;
       }},
  };
  for (int which = 0; which < 6; ++which) {
    const MeshScene& f = mesh_scene(which);
    if (f.ps.parts.empty()) continue;
    std::printf("\n%s, %zu tets, %zu interfaces\n", f.name.c_str(), f.tets.num_tets(), f.ps.interfaces.size());
    std::printf("| variant | area | mean abs H | worst H | s | s/100k tets | iterations | frozen | band max mm |\n");
    for (const Variant& v : variants) {
      SmoothOptions o;
      v.set(o);
      Context ctx;
      auto r = smooth_interfaces(f.tets, f.ps, f.input.mesh, o, ctx);
      ASSERT_TRUE(r.ok()) << r.error().to_string();
      const SmoothStats& s = r->stats;
      double h0 = 0, h1 = 0, worst = -INFINITY, band = 0;
      size_t frozen = 0;
      for (const auto& i : s.interfaces) {
        if (!i.free_vertices) continue;
        h0 += i.mean_abs_h_before, h1 += i.mean_abs_h_after;
        worst = std::max(worst, i.mean_abs_h_after / i.mean_abs_h_before - 1);
        frozen += i.frozen_vertices;
        band = std::max(band, i.frozen_band_max_mm);
      }
      std::printf("| %s | %+.1f%% | %+.1f%% | %+.1f%% | %.3f | %.3f | %u | %zu | %.2f |\n", v.name,
                  -100 * (1 - s.area_after_mm2 / s.area_before_mm2), -100 * (1 - h1 / h0), 100 * worst,
                  s.seconds, s.seconds * 1e5 / f.tets.num_tets(), s.iterations, frozen, band);
    }
  }
}

}  // namespace
}  // namespace volseg

namespace volseg {
namespace {

// The benchmark's counterexample (bench/README.md, dragon-300k): a closed
// 100 mm OFF outside the test data, painted as the benchmark paints it and
// segmented with default options. Before step 5 also judged area and mean |H|,
// one interface's mean |H| rose 4.38 -> 6.34 1/mm: a cluster of tiny tets
// whose vertices f* hardly sees. Run with VOLSEG_SMOOTH_INPUT set to
// bench/inputs/dragon-300k.off and
// --gtest_also_run_disabled_tests --gtest_filter=*RealInput*
TEST(SmoothMeasure, DISABLED_RealInputEveryInterfaceImproves) {
  const char* path = std::getenv("VOLSEG_SMOOTH_INPUT");
  ASSERT_NE(path, nullptr) << "set VOLSEG_SMOOTH_INPUT to a closed OFF";
  auto rm = read_mesh(path);
  ASSERT_TRUE(rm.ok()) << rm.error().to_string();
  SegmentOptions opt;
  opt.discretize.target_tets = 300'000;
  opt.verify = false;
  Context ctx;
  auto seg = segment(paint(std::move(rm.value().mesh), {PaintMethod::kGeodesic, 4}), opt, ctx);
  ASSERT_TRUE(seg.ok()) << seg.error().to_string();
  SmoothResult r{seg->parts.positions, seg->smoothing};
  print_stats(path, r);
  for (const InterfaceSmoothStats& st : seg->smoothing.interfaces) {
    if (!st.free_vertices) continue;
    EXPECT_LT(st.area_after_mm2, st.area_before_mm2) << st.a << "-" << st.b;
    EXPECT_LT(st.mean_abs_h_after, st.mean_abs_h_before) << st.a << "-" << st.b;
  }
}

}  // namespace
}  // namespace volseg
