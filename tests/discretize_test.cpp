#include "volseg/discretize.h"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <boost/multiprecision/cpp_int.hpp>
#include <tbb/global_control.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <thread>

#include "detail/tetgen_runner.h"
#include "test_support.h"
#include "volseg/io.h"
#include "volseg/fixtures.h"
#include "volseg/tet_mesh.h"

namespace volseg {
namespace {

using Clock = std::chrono::steady_clock;

// elephant.off's triangles through the I/O module.
TriMesh read_off_triangles(const std::filesystem::path& path) {
  auto read = read_mesh(path);
  EXPECT_TRUE(read.ok()) << read.error().to_string();
  return read.ok() ? read->mesh : TriMesh{};
}

// The elephant painted with three labels by height bands (y is up).
TriMesh painted_elephant() {
  TriMesh m = read_off_triangles(test::real_mesh_path("elephant.off"));
  BoundingBox bb = bounding_box(m.positions);
  for (size_t f = 0; f < m.triangles.size(); ++f) {
    double y = 0;
    for (uint32_t v : m.triangles[f]) y += m.positions[v][1] / 3;
    double t = (y - bb.min[1]) / (bb.max[1] - bb.min[1]);
    m.face_labels[f] = static_cast<uint32_t>(std::min(2.0, std::floor(3 * t)));
  }
  return m;
}

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }

double tri_area(const Vec3& a, const Vec3& b, const Vec3& c) {
  return 0.5 * norm(cross(sub(b, a), sub(c, a)));
}

// Distance of p from the plane of triangle (a, b, c), and whether its
// projection lies inside the triangle (barycentrics >= -tol).
struct OnTriangle {
  double plane_distance;
  double min_barycentric;
};
OnTriangle on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  Vec3 n = cross(sub(b, a), sub(c, a));
  double n2 = dot(n, n);
  double d = dot(sub(p, a), n) / std::sqrt(n2);
  double wa = dot(cross(sub(c, b), sub(p, b)), n) / n2;
  double wb = dot(cross(sub(a, c), sub(p, c)), n) / n2;
  double wc = dot(cross(sub(b, a), sub(p, a)), n) / n2;
  return {std::abs(d), std::min({wa, wb, wc})};
}

// Sign of det(b-a, c-a, d-a) in exact rational arithmetic.
int exact_orientation(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  using Q = boost::multiprecision::cpp_rational;
  Q u[3], v[3], w[3];
  for (int k = 0; k < 3; ++k) {
    u[k] = Q(b[k]) - Q(a[k]);
    v[k] = Q(c[k]) - Q(a[k]);
    w[k] = Q(d[k]) - Q(a[k]);
  }
  Q det = u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0]) +
          u[2] * (v[0] * w[1] - v[1] * w[0]);
  return det.sign();
}

double mean_edge_length(const TetMesh& m) {
  double sum = 0;
  for (const auto& t : m.tets)
    for (int i = 0; i < 4; ++i)
      for (int j = i + 1; j < 4; ++j) sum += norm(sub(m.positions[t[i]], m.positions[t[j]]));
  return sum / (6.0 * static_cast<double>(m.tets.size()));
}

// Every property stage 1 promises, checked on one result.
void expect_valid_discretization(const TriMesh& surface, const Discretization& d) {
  const TetMesh& m = d.tets;
  const double diag = bounding_box(surface.positions).diagonal();
  ASSERT_GT(m.num_tets(), 0u);
  ASSERT_EQ(m.neighbors.size(), m.num_tets());
  ASSERT_EQ(m.tet_labels.size(), m.num_tets());
  EXPECT_EQ(m.num_tets(), d.stats.tetgen_tets + d.stats.split_tets);

  // The input vertices come first, unchanged.
  ASSERT_GE(m.positions.size(), surface.positions.size());
  for (size_t v = 0; v < surface.positions.size(); ++v)
    ASSERT_EQ(m.positions[v], surface.positions[v]) << "vertex " << v;

  // Positive orientation (exactly, where rounding could decide), and volumes
  // adding up to the input's.
  const double mean_volume = signed_volume(surface) / static_cast<double>(m.num_tets());
  size_t nonpositive = 0, flat = 0;
  for (size_t t = 0; t < m.num_tets(); ++t) {
    double v = tet_volume(m, t);
    if (v > 1e-9 * mean_volume) continue;
    ++flat;
    const auto& q = m.tets[t];
    if (exact_orientation(m.positions[q[0]], m.positions[q[1]], m.positions[q[2]],
                          m.positions[q[3]]) <= 0)
      ++nonpositive;
  }
  EXPECT_EQ(nonpositive, 0u);
  EXPECT_LE(flat, m.num_tets() / 1000) << "tets flat to rounding";
  const double v_in = signed_volume(surface);
  EXPECT_LT(std::abs(total_volume(m) - v_in) / v_in, 1e-9) << total_volume(m) << " vs " << v_in;

  // Neighbours: symmetric and equal to a rebuild from the tets.
  TetMesh rebuilt;
  rebuilt.positions = m.positions;
  rebuilt.tets = m.tets;
  build_neighbors(rebuilt);
  EXPECT_EQ(rebuilt.neighbors, m.neighbors);
  size_t asymmetric = 0, open_faces = 0;
  for (size_t t = 0; t < m.num_tets(); ++t)
    for (int f = 0; f < 4; ++f) {
      int32_t u = m.neighbors[t][f];
      if (u < 0) {
        ++open_faces;
        continue;
      }
      const auto& nu = m.neighbors[static_cast<size_t>(u)];
      if (std::count(nu.begin(), nu.end(), static_cast<int32_t>(t)) != 1) ++asymmetric;
    }
  EXPECT_EQ(asymmetric, 0u);

  // Boundary: exactly the open faces, each once, each on its input triangle
  // with that triangle's label; per input face the areas tile the triangle.
  EXPECT_EQ(m.boundary.size(), open_faces);
  std::set<std::pair<uint32_t, int>> seen;
  std::vector<double> area_on(surface.num_faces(), 0);
  std::map<uint32_t, std::vector<uint32_t>> labels_of_tet;
  size_t off_plane = 0, outside = 0, wrong_label = 0, duplicates = 0, not_open = 0;
  size_t flipped = 0, sliver_faces = 0;
  for (const BoundaryFace& b : m.boundary) {
    ASSERT_LT(b.tet, m.num_tets());
    ASSERT_LT(b.local, 4);
    ASSERT_LT(b.input_face, surface.num_faces());
    if (!seen.insert({b.tet, b.local}).second) ++duplicates;
    if (m.neighbors[b.tet][b.local] != -1) ++not_open;
    if (b.label != surface.face_labels[b.input_face]) ++wrong_label;
    const Tri& tri = surface.triangles[b.input_face];
    const Vec3 &a = surface.positions[tri[0]], &bb = surface.positions[tri[1]],
               &c = surface.positions[tri[2]];
    Vec3 p[3];
    for (int k = 0; k < 3; ++k) p[k] = m.positions[m.tets[b.tet][kTetFace[b.local][k]]];
    for (const Vec3& q : p) {
      OnTriangle o = on_triangle(q, a, bb, c);
      if (o.plane_distance > 1e-9 * diag) ++off_plane;
      if (o.min_barycentric < -1e-9) ++outside;
    }
    // The face seen from outside the tet has the input triangle's orientation
    // (unless it is flat to rounding, see above).
    const Vec3 n_in = cross(sub(bb, a), sub(c, a)), n_out = cross(sub(p[1], p[0]), sub(p[2], p[0]));
    if (norm(n_out) > 1e-9 * norm(n_in)) {
      if (dot(n_out, n_in) <= 0) ++flipped;
    } else {
      ++sliver_faces;
    }
    area_on[b.input_face] += tri_area(p[0], p[1], p[2]);
    labels_of_tet[b.tet].push_back(b.label);
  }
  EXPECT_EQ(duplicates, 0u);
  EXPECT_EQ(not_open, 0u);
  EXPECT_EQ(wrong_label, 0u);
  EXPECT_EQ(off_plane, 0u);
  EXPECT_EQ(outside, 0u);
  EXPECT_EQ(flipped, 0u);
  EXPECT_LE(sliver_faces, m.boundary.size() / 1000);

  std::map<uint32_t, double> label_in, label_out;
  double total_in = 0, total_out = 0;
  size_t untiled = 0;
  for (size_t f = 0; f < surface.num_faces(); ++f) {
    double a = triangle_area(surface, f);
    if (std::abs(area_on[f] - a) > 1e-9 * a) ++untiled;
    label_in[surface.face_labels[f]] += a;
    label_out[surface.face_labels[f]] += area_on[f];
    total_in += a;
    total_out += area_on[f];
  }
  EXPECT_EQ(untiled, 0u);
  EXPECT_NEAR(total_out / total_in, 1.0, 1e-9);
  EXPECT_NEAR(total_in, surface_area(surface), 1e-9 * total_in);
  for (const auto& [label, a] : label_in) EXPECT_NEAR(label_out[label] / a, 1.0, 1e-9) << label;

  // After the split (Fig. 4): one label per boundary tet, carried by the tet.
  size_t mixed = 0, unlabelled = 0, stray = 0;
  for (const auto& [t, labels] : labels_of_tet) {
    if (std::any_of(labels.begin(), labels.end(), [&](uint32_t l) { return l != labels[0]; }))
      ++mixed;
    if (m.tet_labels[t] != labels[0]) ++unlabelled;
  }
  for (size_t t = 0; t < m.num_tets(); ++t)
    if (!labels_of_tet.count(static_cast<uint32_t>(t)) && m.tet_labels[t] != kNoLabel) ++stray;
  EXPECT_EQ(mixed, 0u);
  EXPECT_EQ(unlabelled, 0u);
  EXPECT_EQ(stray, 0u);
}

// Tets with two boundary faces of different labels straight out of TetGen.
size_t count_mixed_tets(const TetMesh& m) {
  std::map<uint32_t, std::set<uint32_t>> labels;
  for (const BoundaryFace& b : m.boundary) labels[b.tet].insert(b.label);
  return static_cast<size_t>(
      std::count_if(labels.begin(), labels.end(), [](const auto& e) { return e.second.size() > 1; }));
}

// True when this process has no child (running or zombie).
bool no_children() {
  errno = 0;
  return ::waitpid(-1, nullptr, WNOHANG) == -1 && errno == ECHILD;
}

struct FixtureCase {
  const char* name;
  TriMesh (*make)();
  uint64_t target;
};

class DiscretizeFixtures : public ::testing::TestWithParam<FixtureCase> {};

TEST_P(DiscretizeFixtures, BoundaryLabelsVolumeAndTopology) {
  TriMesh surface = GetParam().make();
  DiscretizeOptions options;
  options.target_tets = GetParam().target;
  Context ctx;
  auto d = discretize(surface, options, ctx);
  ASSERT_TRUE(d.ok()) << d.error().to_string();
  expect_valid_discretization(surface, *d);
  EXPECT_GT(d->stats.max_volume_mm3, 0);
  EXPECT_GT(d->stats.tetgen_seconds, 0);
}

INSTANTIATE_TEST_SUITE_P(
    All, DiscretizeFixtures,
    ::testing::Values(
        FixtureCase{"sphere_with_cap", [] { return fixtures::sphere_with_cap().mesh; }, 30'000},
        FixtureCase{"cube_six_colors", [] { return fixtures::cube_six_colors().mesh; }, 30'000},
        FixtureCase{"torus_two_bands",
                    [] { return fixtures::torus_two_bands(20, 7, 48, 16).mesh; }, 30'000},
        FixtureCase{"dumbbell_with_ring",
                    [] { return fixtures::dumbbell_with_ring(12, 5, 25, 6, 32, 60).mesh; },
                    30'000}),
    [](const auto& tpi) { return std::string(tpi.param.name); });

TEST(DiscretizeReal, PaintedElephant) {
  TriMesh surface = painted_elephant();
  ASSERT_EQ(used_labels(surface).size(), 3u);
  DiscretizeOptions options;
  options.target_tets = 60'000;
  Context ctx;
  auto d = discretize(surface, options, ctx);
  ASSERT_TRUE(d.ok()) << d.error().to_string();
  expect_valid_discretization(surface, *d);
}

TEST(DiscretizeSplit, CubeEdgesAreSplitUntilOneLabelPerTet) {
  // Along the cube's edges TetGen leaves tets with faces on two sides.
  TriMesh surface = fixtures::cube_six_colors(20, 8).mesh;
  DiscretizeOptions options;
  options.target_tets = 20'000;
  options.boundary = TetgenBoundary::kRefine;  // -Y keeps the sides' triangles, which need no split
  Context ctx;
  auto raw = run_tetgen(surface, options, ctx);
  ASSERT_TRUE(raw.ok()) << raw.error().to_string();
  const size_t mixed = count_mixed_tets(*raw);
  EXPECT_GT(mixed, 0u);
  auto d = discretize(surface, options, ctx);
  ASSERT_TRUE(d.ok()) << d.error().to_string();
  EXPECT_EQ(d->stats.tetgen_tets, raw->num_tets());
  // Every split edge splits at least the offending tet into two.
  EXPECT_GE(d->stats.split_tets, mixed);
  EXPECT_EQ(count_mixed_tets(d->tets), 0u);
  expect_valid_discretization(surface, *d);
}

TEST(DiscretizeSizing, TargetTetsLandsNearTheTarget) {
  struct Case {
    const char* name;
    TriMesh surface;
    uint64_t target;
  };
  std::vector<Case> cases;
  cases.push_back({"sphere 20k", fixtures::sphere_with_cap().mesh, 20'000});
  cases.push_back({"sphere 100k", fixtures::sphere_with_cap().mesh, 100'000});
  cases.push_back({"cube 50k", fixtures::cube_six_colors().mesh, 50'000});
  cases.push_back({"elephant 150k", painted_elephant(), 150'000});
  for (const Case& c : cases) {
    DiscretizeOptions options;
    options.target_tets = c.target;
    Context ctx;
    auto t = run_tetgen(c.surface, options, ctx);
    ASSERT_TRUE(t.ok()) << c.name << ": " << t.error().to_string();
    const double ratio = static_cast<double>(t->num_tets()) / static_cast<double>(c.target);
    EXPECT_GT(ratio, 0.7) << c.name << ": " << t->num_tets() << " tets";
    EXPECT_LT(ratio, 1.3) << c.name << ": " << t->num_tets() << " tets";
  }
}

TEST(DiscretizeSizing, MaxEdgeGivesThatMeanEdgeLength) {
  // Edges not much coarser than the input's triangles (sphere: ~1.9 mm).
  struct Case {
    TriMesh surface;
    double edge;
  };
  std::vector<Case> cases = {{fixtures::sphere_with_cap().mesh, 2.0},
                             {fixtures::cube_six_colors().mesh, 1.0},
                             {fixtures::cube_six_colors().mesh, 2.0}};
  for (const Case& c : cases) {
    DiscretizeOptions options;
    options.max_edge_mm = c.edge;
    Context ctx;
    auto t = run_tetgen(c.surface, options, ctx);
    ASSERT_TRUE(t.ok()) << t.error().to_string();
    const double mean = mean_edge_length(*t);
    EXPECT_NEAR(mean / c.edge, 1.0, 0.2) << "edge " << c.edge << ": mean " << mean;
  }
}

TEST(DiscretizeIsolation, InProcessAndIsolatedAgree) {
  TriMesh surface = fixtures::torus_two_bands(20, 7, 48, 16).mesh;
  DiscretizeOptions options;
  options.target_tets = 20'000;
  Context ctx;
  options.isolate = true;
  auto a = discretize(surface, options, ctx);
  options.isolate = false;
  auto b = discretize(surface, options, ctx);
  ASSERT_TRUE(a.ok()) << a.error().to_string();
  ASSERT_TRUE(b.ok()) << b.error().to_string();
  EXPECT_EQ(a->stats.tetgen_tets, b->stats.tetgen_tets);
  test::expect_same_tet_mesh(a->tets, b->tets);
  EXPECT_TRUE(no_children());
}

// The child's reply (in a memfd the parent maps, tetgen_runner.cpp) gives
// TetGen's arrays bit for bit as the same call in this process does, and
// the memfd is gone once read: no file descriptor is left open.
TEST(DiscretizeIsolation, TheChildsReplyIsTetGensOutputBitForBit) {
  TriMesh surface = fixtures::torus_two_bands(20, 7, 48, 16).mesh;
  auto open_fds = [] {
    size_t n = 0;
    for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator("/proc/self/fd")) ++n;
    return n;
  };
  const size_t fds_before = open_fds();
  detail::TetgenRequest req;
  req.switches = "pq1.6a0.5nzQ";
  Context ctx;
  req.isolate = true;
  auto child = detail::run_tetgen_raw(surface, req, ctx);
  req.isolate = false;
  auto here = detail::run_tetgen_raw(surface, req, ctx);
  ASSERT_TRUE(child.ok()) << child.error().to_string();
  ASSERT_TRUE(here.ok()) << here.error().to_string();
  EXPECT_GT(child->tets.size(), 4000u);
  EXPECT_EQ(child->points, here->points);  // doubles compared exactly
  EXPECT_EQ(child->tets, here->tets);
  EXPECT_EQ(child->neighbors, here->neighbors);
  EXPECT_FALSE(child->neighbors.empty());
  EXPECT_EQ(child->faces, here->faces);
  EXPECT_EQ(child->face_markers, here->face_markers);
  EXPECT_EQ(open_fds(), fds_before);
  EXPECT_TRUE(no_children());
}

// The reply is read from the pipe straight into its arrays and checked in
// parallel: the same mesh (neighbours and boundary faces too) on one thread
// and on all, and the neighbours TetGen sent are those build_neighbors finds.
TEST(DiscretizeIsolation, SameMeshOnOneThreadAndOnAll) {
  TriMesh surface = fixtures::torus_two_bands(20, 7, 48, 16).mesh;
  DiscretizeOptions options;
  options.target_tets = 20'000;
  options.isolate = true;
  Context ctx;
  auto all = discretize(surface, options, ctx);
  std::optional<Result<Discretization>> one;
  {
    tbb::global_control serial(tbb::global_control::max_allowed_parallelism, 1);
    one.emplace(discretize(surface, options, ctx));
  }
  ASSERT_TRUE(all.ok()) << all.error().to_string();
  ASSERT_TRUE(one->ok()) << one->error().to_string();
  const TetMesh &a = all->tets, &b = (*one)->tets;
  test::expect_same_tet_mesh(a, b);
  TetMesh rebuilt = a;
  build_neighbors(rebuilt);
  EXPECT_EQ(rebuilt.neighbors, a.neighbors);
  EXPECT_TRUE(no_children());
}

TEST(DiscretizeIsolation, CancelFromAnotherThreadKillsTetGen) {
  TriMesh surface = fixtures::sphere_with_cap().mesh;
  DiscretizeOptions options;
  options.target_tets = 2'000'000;  // tens of seconds of TetGen
  Context ctx;
  std::atomic<int64_t> cancelled_at{0};
  std::thread canceller([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    cancelled_at = Clock::now().time_since_epoch().count();
    ctx.cancel();
  });
  auto d = discretize(surface, options, ctx);
  const auto returned = Clock::now();
  canceller.join();
  ASSERT_FALSE(d.ok());
  EXPECT_EQ(d.error().code, ErrorCode::kCancelled) << d.error().to_string();
  const double lag = std::chrono::duration<double>(
                         returned - Clock::time_point(Clock::duration(cancelled_at.load())))
                         .count();
  EXPECT_LT(lag, 1.0);
  EXPECT_TRUE(no_children());
}

TEST(DiscretizeIsolation, TimeoutKillsTetGen) {
  TriMesh surface = fixtures::sphere_with_cap().mesh;
  DiscretizeOptions options;
  options.target_tets = 2'000'000;
  options.timeout_s = 0.3;
  Context ctx;
  const auto start = Clock::now();
  auto d = discretize(surface, options, ctx);
  ASSERT_FALSE(d.ok());
  EXPECT_EQ(d.error().code, ErrorCode::kTetrahedralizationFailed) << d.error().to_string();
  EXPECT_NE(d.error().message.find("timeout"), std::string::npos) << d.error().message;
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - start).count(), 1.5);
  EXPECT_TRUE(no_children());
}

// discretize() with the automatic retries must recover from what `failure`
// names (in the warning about the failed attempt) and give a valid mesh.
Discretization expect_recovers(const TriMesh& surface, uint64_t target_tets, const char* failure) {
  DiscretizeOptions options;
  options.target_tets = target_tets;
  options.boundary = TetgenBoundary::kRefine;  // -q first: the switch that hangs and aborts
  Context ctx;
  auto d = discretize(surface, options, ctx);
  EXPECT_TRUE(d.ok()) << d.error().to_string();
  if (!d.ok()) return {};
  expect_valid_discretization(surface, *d);
  EXPECT_GT(d->stats.tetgen_attempts, 1);
  bool warned = false;
  for (const auto& w : ctx.warnings()) warned = warned || w.find(failure) != std::string::npos;
  EXPECT_TRUE(warned) << "no warning names the failed attempt (" << failure << ")";
  EXPECT_TRUE(no_children());
  return std::move(*d);
}

TEST(DiscretizeIsolation, RetriesWhenTetGenHangs) {
  // TetGen 1.5 loops for minutes on this fixture at this size with -q (and
  // finishes in seconds at 45k or 55k): the automatic timeout retries with
  // -Y instead of hanging the job.
  // (TetGen aims at the target / 1.1, the growth of the splits after it: 50k.)
  expect_recovers(fixtures::torus_two_bands().mesh, 55'000, "timeout");
}

TEST(DiscretizeIsolation, RetriesWhenTetGenAborts) {
  // TetGen 1.5 fails an assertion in checkfac4split on this fixture at this
  // size with -q, at every nearby max volume: the retry keeps the input
  // triangles whole (-Y), which gives a mesh instead of an error.
  Discretization d = expect_recovers(fixtures::dumbbell_with_ring().mesh, 300'000, "SIGABRT");
  EXPECT_NE(d.stats.tetgen_switches.find('Y'), std::string::npos) << d.stats.tetgen_switches;
}

TEST(DiscretizeIsolation, OnlyHangsAndCrashesAreRetried) {
  using detail::retry_may_help;
  auto failed = [](std::string m) { return make_error(ErrorCode::kTetrahedralizationFailed, m); };
  EXPECT_TRUE(retry_may_help(failed("TetGen did not finish within the timeout of 3.0 s")));
  EXPECT_TRUE(retry_may_help(
      failed("TetGen's process was killed by signal 6 (SIGABRT: a failed internal assertion)")));
  EXPECT_TRUE(retry_may_help(
      failed("TetGen's process was killed by signal 11 (SIGSEGV: a crash inside TetGen)")));
  EXPECT_FALSE(retry_may_help(failed(
      "TetGen's process was killed by signal 9 (SIGKILL: killed from outside, e.g. out of memory)")));
  EXPECT_FALSE(retry_may_help(failed("TetGen failed with code 3: self-intersection")));
  EXPECT_FALSE(retry_may_help(
      make_error(ErrorCode::kCancelled, "TetGen did not finish within the timeout of 3.0 s")));
}

TEST(DiscretizeIsolation, ReportsProgressFromStartToEnd) {
  TriMesh surface = fixtures::sphere_with_cap().mesh;
  DiscretizeOptions options;
  options.target_tets = 10'000;
  Context ctx;
  std::vector<std::pair<std::string, double>> seen;
  ctx.set_progress_callback(
      [&](std::string_view stage, double f) { seen.emplace_back(std::string(stage), f); });
  auto d = discretize(surface, options, ctx);
  ASSERT_TRUE(d.ok()) << d.error().to_string();
  auto has = [&](const char* stage, double f) {
    return std::find(seen.begin(), seen.end(), std::pair<std::string, double>(stage, f)) !=
           seen.end();
  };
  EXPECT_TRUE(has("tetrahedralize", 0));
  EXPECT_TRUE(has("tetrahedralize", 1));
}

// Two cubes that overlap: the union's surface intersects itself.
TriMesh overlapping_cubes() {
  TriMesh a = fixtures::cube_six_colors(20, 2).mesh;
  TriMesh b = a;
  const uint32_t n = static_cast<uint32_t>(a.positions.size());
  for (Vec3& p : b.positions)
    for (double& c : p) c += 7.0;
  a.positions.insert(a.positions.end(), b.positions.begin(), b.positions.end());
  for (Tri t : b.triangles) a.triangles.push_back({t[0] + n, t[1] + n, t[2] + n});
  a.face_labels.insert(a.face_labels.end(), b.face_labels.begin(), b.face_labels.end());
  return a;
}

// A closed "mesh" of zero volume: one triangle, both sides.
TriMesh flat_double_triangle() {
  TriMesh m;
  m.positions = {{0, 0, 0}, {10, 0, 0}, {0, 10, 0}};
  m.triangles = {{0, 1, 2}, {0, 2, 1}};
  m.face_labels = {0, 1};
  return m;
}

// Every triangle with its own copies of its vertices (an unwelded soup):
// TetGen sees many duplicated points and no closed surface.
TriMesh duplicated_vertices() {
  TriMesh cube = fixtures::cube_six_colors(20, 2).mesh;
  TriMesh soup;
  for (size_t f = 0; f < cube.num_faces(); ++f) {
    Tri t{};
    for (int k = 0; k < 3; ++k) {
      t[k] = static_cast<uint32_t>(soup.positions.size());
      soup.positions.push_back(cube.positions[cube.triangles[f][k]]);
    }
    soup.triangles.push_back(t);
  }
  soup.face_labels = cube.face_labels;
  return soup;
}

// A cube with one triangle missing.
TriMesh open_cube() {
  TriMesh m = fixtures::cube_six_colors(20, 2).mesh;
  m.triangles.pop_back();
  m.face_labels.pop_back();
  return m;
}

class DiscretizeHostile : public ::testing::TestWithParam<bool> {};

TEST_P(DiscretizeHostile, ErrorsInsteadOfCrashing) {
  DiscretizeOptions options;
  options.isolate = GetParam();
  options.max_edge_mm = 2;  // sizes without needing a volume
  struct Case {
    const char* name;
    TriMesh surface;
  };
  std::vector<Case> cases = {{"duplicated vertices", duplicated_vertices()},
                             {"open surface", open_cube()}};
  // These crash TetGen 1.5 (SIGSEGV, failed assert): only the child survives them.
  if (GetParam()) {
    cases.push_back({"overlapping cubes", overlapping_cubes()});
    cases.push_back({"flat double triangle", flat_double_triangle()});
  }
  for (const Case& c : cases) {
    Context ctx;
    auto d = discretize(c.surface, options, ctx);
    EXPECT_FALSE(d.ok()) << c.name;
    if (!d.ok()) {
      EXPECT_FALSE(d.error().message.empty()) << c.name;
      EXPECT_TRUE(d.error().code == ErrorCode::kTetrahedralizationFailed) << c.name << ": "
                                                                           << d.error().to_string();
    }
  }
  EXPECT_TRUE(no_children());
}

INSTANTIATE_TEST_SUITE_P(IsolatedAndInProcess, DiscretizeHostile, ::testing::Values(true, false),
                         [](const auto& tpi) { return tpi.param ? "Isolated" : "InProcess"; });

TEST(DiscretizeInput, BadInputsAndOptionsAreTypedErrors) {
  Context ctx;
  TriMesh sphere = fixtures::sphere_with_cap(25, 2).mesh;
  {
    TriMesh empty;
    auto d = discretize(empty, {}, ctx);
    ASSERT_FALSE(d.ok());
    EXPECT_EQ(d.error().code, ErrorCode::kNoFaces);
  }
  {
    TriMesh bad = sphere;
    bad.triangles[3][1] = static_cast<uint32_t>(bad.positions.size() + 5);
    auto d = discretize(bad, {}, ctx);
    ASSERT_FALSE(d.ok());
    EXPECT_EQ(d.error().code, ErrorCode::kIndexOutOfRange);
    EXPECT_NE(d.error().message.find("face 3"), std::string::npos) << d.error().message;
  }
  {
    TriMesh bad = sphere;
    bad.positions[7][2] = std::nan("");
    auto d = discretize(bad, {}, ctx);
    ASSERT_FALSE(d.ok());
    EXPECT_EQ(d.error().code, ErrorCode::kNonFiniteVertex);
  }
  {
    TriMesh flat = flat_double_triangle();
    auto d = discretize(flat, {}, ctx);  // target_tets needs a volume
    ASSERT_FALSE(d.ok());
    EXPECT_EQ(d.error().code, ErrorCode::kTetrahedralizationFailed);
  }
  for (auto tweak : std::vector<void (*)(DiscretizeOptions&)>{
           [](DiscretizeOptions& o) { o.radius_edge_ratio = 1.0; },
           [](DiscretizeOptions& o) { o.max_edge_mm = -1; },
           [](DiscretizeOptions& o) { o.target_tets = 0; },
           [](DiscretizeOptions& o) { o.timeout_s = std::nan(""); }}) {
    DiscretizeOptions o;
    tweak(o);
    auto d = discretize(sphere, o, ctx);
    ASSERT_FALSE(d.ok());
    EXPECT_EQ(d.error().code, ErrorCode::kInvalidOption) << d.error().to_string();
  }
  {
    Context cancelled;
    cancelled.cancel();
    for (bool isolate : {true, false}) {
      DiscretizeOptions o;
      o.isolate = isolate;
      auto d = discretize(sphere, o, cancelled);
      ASSERT_FALSE(d.ok());
      EXPECT_EQ(d.error().code, ErrorCode::kCancelled);
    }
  }
}

}  // namespace
}  // namespace volseg
