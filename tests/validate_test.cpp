#include "volseg/validate.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <thread>

#include "test_support.h"
#include "volseg/fixtures.h"

namespace volseg {
namespace {

// Minimal OFF reader (vertices, polygons fanned into triangles) until the I/O
// module lands; enough for the CGAL sample meshes.
AttributedMesh read_off(const std::filesystem::path& path) {
  AttributedMesh out;
  std::ifstream in(path);
  std::string magic;
  in >> magic;
  EXPECT_EQ(magic, "OFF") << path;
  size_t nv = 0, nf = 0, ne = 0;
  in >> nv >> nf >> ne;
  out.mesh.positions.resize(nv);
  for (auto& p : out.mesh.positions) in >> p[0] >> p[1] >> p[2];
  for (size_t f = 0; f < nf; ++f) {
    size_t n = 0;
    in >> n;
    std::vector<uint32_t> poly(n);
    for (auto& v : poly) in >> v;
    std::string rest;
    std::getline(in, rest);  // optional colour
    for (size_t k = 1; k + 1 < n; ++k) out.mesh.triangles.push_back({poly[0], poly[k], poly[k + 1]});
  }
  EXPECT_TRUE(in || in.eof()) << path;
  out.mesh.face_labels.assign(out.mesh.triangles.size(), 0);
  out.palette.ensure(0);
  return out;
}

ValidationResult run(AttributedMesh m, ValidateOptions opt = {}) {
  Context ctx;
  return validate(std::move(m), opt, ctx);
}

// The problem with `code`; fails the test when it is missing.
const ValidationProblem& expect_problem(const ValidationReport& r, ErrorCode code) {
  static const ValidationProblem kNone;
  const ValidationProblem* p = r.find(code);
  EXPECT_NE(p, nullptr) << "no " << error_code_name(code) << " in report: "
                        << (r.ok() ? "ok" : r.first_error().to_string());
  if (!p) return kNone;
  std::printf("  %s: %s\n", error_code_name(p->code), p->message.c_str());  // for the log
  return *p;
}

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

std::string edge_text(uint64_t a, uint64_t b) {
  return "(" + std::to_string(a) + "," + std::to_string(b) + ")";
}

void translate(TriMesh& m, Vec3 d) {
  for (auto& p : m.positions)
    for (int k = 0; k < 3; ++k) p[k] += d[k];
}

void flip_all(TriMesh& m) {
  for (auto& t : m.triangles) std::swap(t[1], t[2]);
}

// b's faces follow a's; labels kept.
AttributedMesh merge(const AttributedMesh& a, const AttributedMesh& b) {
  AttributedMesh out = a;
  const uint32_t offset = static_cast<uint32_t>(a.mesh.positions.size());
  out.mesh.positions.insert(out.mesh.positions.end(), b.mesh.positions.begin(),
                            b.mesh.positions.end());
  for (Tri t : b.mesh.triangles) out.mesh.triangles.push_back({t[0] + offset, t[1] + offset, t[2] + offset});
  out.mesh.face_labels.insert(out.mesh.face_labels.end(), b.mesh.face_labels.begin(),
                              b.mesh.face_labels.end());
  return out;
}

AttributedMesh cube(double size, Vec3 centre = {0, 0, 0}, int n = 1) {
  AttributedMesh m = fixtures::cube_six_colors(size, n);
  translate(m.mesh, centre);
  return m;
}

// Brute-force edge table for reference answers: (min, max) -> faces using it.
std::map<std::pair<uint32_t, uint32_t>, std::vector<uint32_t>> edge_faces(const TriMesh& m) {
  std::map<std::pair<uint32_t, uint32_t>, std::vector<uint32_t>> e;
  for (uint32_t f = 0; f < m.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) {
      uint32_t a = m.triangles[f][k], b = m.triangles[f][(k + 1) % 3];
      e[std::minmax(a, b)].push_back(f);
    }
  return e;
}

// Real meshes without colours have one label: allowed explicitly.
ValidateOptions single_label_allowed() {
  ValidateOptions o;
  o.allow_single_label = true;
  return o;
}

void expect_valid_unchanged(const AttributedMesh& m, size_t components, ValidateOptions opt = {}) {
  auto r = run(m, opt);
  ASSERT_TRUE(r.report.ok()) << r.report.first_error().to_string();
  EXPECT_EQ(r.report.components, components);
  EXPECT_FALSE(r.report.flipped);
  EXPECT_TRUE(r.report.warnings.empty());
  EXPECT_EQ(r.mesh.mesh.triangles, m.mesh.triangles);
  EXPECT_NEAR(r.report.volume_mm3, signed_volume(m.mesh), 1e-9 * std::fabs(signed_volume(m.mesh)));
}

// ---------------------------------------------------------------- valid input

TEST(ValidateValid, ProceduralFixtures) {
  expect_valid_unchanged(fixtures::sphere_with_cap(), 1);
  expect_valid_unchanged(fixtures::cube_six_colors(), 1);
  expect_valid_unchanged(fixtures::torus_two_bands(), 1);
  expect_valid_unchanged(fixtures::dumbbell_with_ring(), 1);
}

TEST(ValidateValid, RealMeshElephant) {
  AttributedMesh m = read_off(test::real_mesh_path("elephant.off"));
  ASSERT_EQ(m.mesh.num_faces(), 5558u);
  expect_valid_unchanged(m, 1, single_label_allowed());
}

TEST(ValidateValid, OtherRealMeshes) {
  for (const char* name : {"fandisk.off", "knot1.off", "armadillo.off"}) {
    SCOPED_TRACE(name);
    expect_valid_unchanged(read_off(test::real_mesh_path(name)), 1, single_label_allowed());
  }
}

TEST(ValidateErrors, SingleLabelIsNothingToSegment) {
  AttributedMesh m = read_off(test::real_mesh_path("elephant.off"));
  auto r = run(m);
  ASSERT_EQ(r.report.problems.size(), 1u);
  const auto& p = expect_problem(r.report, ErrorCode::kSingleLabel);
  EXPECT_TRUE(contains(p.message, "nothing to segment")) << p.message;
  EXPECT_TRUE(contains(p.message, "--allow-single-label")) << p.message;
  EXPECT_TRUE(run(m, single_label_allowed()).report.ok());
  // Two labels need no flag; a geometric error still comes first.
  EXPECT_TRUE(run(fixtures::sphere_with_cap()).report.ok());
  auto lion = run(read_off(test::real_mesh_path("lion.off")));
  EXPECT_EQ(lion.report.first_error().code, ErrorCode::kOpenBoundary);
}

// The command line: an STL (one label) is refused by inspect and segment unless
// --allow-single-label is given.
TEST(ValidateErrors, SingleLabelOnTheCommandLine) {
  const auto dir = test::temp_dir();
  const std::string cli = VOLSEG_CLI_PATH;
  auto sh = [](const std::string& c) { return std::system((c + " >/dev/null 2>&1").c_str()); };
  ASSERT_EQ(sh(cli + " fixture cube -o " + (dir / "cube.stl").string()), 0);
  const std::string stl = (dir / "cube.stl").string();
  EXPECT_EQ(WEXITSTATUS(sh(cli + " inspect " + stl)), 2);
  EXPECT_EQ(WEXITSTATUS(sh(cli + " inspect --allow-single-label " + stl)), 0);
  const std::string out = (dir / "err.txt").string();
  EXPECT_EQ(WEXITSTATUS(std::system((cli + " segment -q " + stl + " -o " + (dir / "out").string() + " 2>" + out).c_str())), 2);
  std::ifstream in(out);
  const std::string err{std::istreambuf_iterator<char>(in), {}};
  EXPECT_TRUE(contains(err, "SINGLE_LABEL")) << err;
  EXPECT_TRUE(contains(err, "nothing to segment")) << err;
}

// ------------------------------------------------------------------- --repair

// A closed cube whose triangle (a, b, c) is split at the midpoint m of a-b, with
// the zero-area cap (a, b, m) closing the T-junction: DEGENERATE_FACE.
AttributedMesh cube_with_cap() {
  AttributedMesh m = cube(20, {0, 0, 0}, 2);
  const Tri t = m.mesh.triangles[0];
  const uint32_t a = t[0], b = t[1], c = t[2];
  const uint32_t mid = static_cast<uint32_t>(m.mesh.positions.size());
  Vec3 pm;
  for (int k = 0; k < 3; ++k) pm[k] = (m.mesh.positions[a][k] + m.mesh.positions[b][k]) / 2;
  m.mesh.positions.push_back(pm);
  const uint32_t l = m.mesh.face_labels[0];
  m.mesh.triangles[0] = {a, mid, c};
  m.mesh.triangles.push_back({mid, b, c});
  m.mesh.triangles.push_back({a, b, mid});
  m.mesh.face_labels.push_back(l);
  m.mesh.face_labels.push_back(l);
  return m;
}

ValidateOptions with_repair() {
  ValidateOptions o;
  o.repair = true;
  return o;
}

TEST(ValidateRepair, ZeroAreaFaceIsRemoved) {
  const AttributedMesh m = cube_with_cap();
  auto plain = run(m);
  const auto& p = expect_problem(plain.report, ErrorCode::kDegenerateFace);
  EXPECT_TRUE(contains(p.message, "--repair")) << p.message;
  EXPECT_FALSE(plain.report.repair.ran);
  auto r = run(m, with_repair());
  ASSERT_TRUE(r.report.ok()) << r.report.first_error().to_string();
  EXPECT_TRUE(r.report.repair.ran);
  EXPECT_GE(r.report.repair.degenerate_faces_removed, 1u);
  EXPECT_NEAR(r.report.volume_mm3, 8000.0, 1e-6);
  EXPECT_TRUE(test::topology(r.mesh.mesh).closed_manifold_oriented());
  EXPECT_EQ(used_labels(r.mesh.mesh).size(), 6u);  // every label kept
  ASSERT_FALSE(r.report.warnings.empty());
  EXPECT_TRUE(contains(r.report.warnings[0], "zero-area faces removed")) << r.report.warnings[0];
}

TEST(ValidateRepair, SmallHoleIsFilledWithTheRimLabel) {
  AttributedMesh m = cube(20, {0, 0, 0}, 4);
  const uint32_t l = m.mesh.face_labels[5];
  m.mesh.triangles.erase(m.mesh.triangles.begin() + 5);
  m.mesh.face_labels.erase(m.mesh.face_labels.begin() + 5);
  auto plain = run(m);
  EXPECT_TRUE(contains(expect_problem(plain.report, ErrorCode::kOpenBoundary).message, "--repair"));
  auto r = run(m, with_repair());
  ASSERT_TRUE(r.report.ok()) << r.report.first_error().to_string();
  EXPECT_EQ(r.report.repair.holes_filled, 1u);
  EXPECT_GE(r.report.repair.hole_faces_added, 1u);
  EXPECT_NEAR(r.report.volume_mm3, 8000.0, 1e-3);
  // The patch lies in the face's plane and has the face's label.
  std::map<uint32_t, double> area;
  for (size_t f = 0; f < r.mesh.mesh.num_faces(); ++f) area[r.mesh.mesh.face_labels[f]] += triangle_area(r.mesh.mesh, f);
  EXPECT_NEAR(area[l], 400.0, 1e-3);
}

TEST(ValidateRepair, WhatCannotBeRepairedIsAClearError) {
  AttributedMesh m = cube(20, {0, 0, 0}, 4);
  // A hole of 4 edges (the two triangles of one grid square), over a limit of 3.
  m.mesh.triangles.erase(m.mesh.triangles.begin(), m.mesh.triangles.begin() + 2);
  m.mesh.face_labels.erase(m.mesh.face_labels.begin(), m.mesh.face_labels.begin() + 2);
  ValidateOptions o = with_repair();
  o.repair_max_hole_edges = 3;
  auto r = run(m, o);
  ASSERT_FALSE(r.report.ok());
  EXPECT_EQ(r.report.first_error().code, ErrorCode::kOpenBoundary);
  EXPECT_EQ(r.report.first_error().message.rfind("after --repair", 0), 0u) << r.report.first_error().message;
  EXPECT_TRUE(contains(r.report.first_error().message, "too large to fill")) << r.report.first_error().message;
}

// CGAL's camel (libcgal-demo): a real scan whose surface crosses itself.
TEST(ValidateRepair, CamelSelfIntersectionsAreRemoved) {
  AttributedMesh m = read_off(test::real_mesh_path("camel.off"));
  auto plain = run(m, single_label_allowed());
  const auto& p = expect_problem(plain.report, ErrorCode::kSelfIntersection);
  EXPECT_TRUE(contains(p.message, "--repair")) << p.message;
  ValidateOptions o = with_repair();
  o.allow_single_label = true;
  auto r = run(m, o);
  ASSERT_TRUE(r.report.ok()) << r.report.first_error().to_string();
  EXPECT_EQ(r.report.repair.self_intersections_found, p.count);
  std::printf("  camel: %s\n", r.report.repair.summary().c_str());
  const double before = std::fabs(signed_volume(m.mesh));
  EXPECT_NEAR(r.report.volume_mm3, before, 0.01 * before);
}

TEST(ValidateErrors, RealOpenMeshLion) {
  AttributedMesh m = read_off(test::real_mesh_path("lion.off"));
  const size_t open_edges = test::topology(m.mesh).boundary_edges;
  ASSERT_GT(open_edges, 0u);  // the sample has holes
  auto r = run(m);
  EXPECT_EQ(r.report.first_error().code, ErrorCode::kOpenBoundary);
  EXPECT_EQ(expect_problem(r.report, ErrorCode::kOpenBoundary).count, open_edges);
}

TEST(ValidateValid, SequentialMatchesParallel) {
  AttributedMesh m = merge(cube(20), cube(20, {10, 5, 3}, 2));
  ValidateOptions seq, par;
  seq.parallel = false;
  par.parallel = true;
  auto a = run(m, seq), b = run(m, par);
  const auto& pa = expect_problem(a.report, ErrorCode::kSelfIntersection);
  const auto& pb = expect_problem(b.report, ErrorCode::kSelfIntersection);
  EXPECT_EQ(pa.count, pb.count);
  EXPECT_EQ(pa.where, pb.where);
  EXPECT_EQ(pa.message, pb.message);
}

TEST(ValidateValid, TwoDisjointCubes) {
  AttributedMesh m = merge(cube(20), cube(20, {30, 0, 0}));
  auto r = run(m);
  ASSERT_TRUE(r.report.ok()) << r.report.first_error().to_string();
  EXPECT_EQ(r.report.components, 2u);
  EXPECT_FALSE(r.report.flipped);
  EXPECT_NEAR(r.report.volume_mm3, 2 * 8000.0, 1e-9);
}

TEST(ValidateValid, InwardSphereIsFlipped) {
  AttributedMesh outward = fixtures::sphere_with_cap();
  AttributedMesh inward = outward;
  flip_all(inward.mesh);
  ASSERT_LT(signed_volume(inward.mesh), 0);
  Context ctx;
  auto r = validate(inward, {}, ctx);
  ASSERT_TRUE(r.report.ok()) << r.report.first_error().to_string();
  EXPECT_TRUE(r.report.flipped);
  ASSERT_EQ(r.report.warnings.size(), 1u);
  EXPECT_EQ(r.report.warnings[0], "component 0 (5120 faces) was inward-oriented: flipped");
  EXPECT_EQ(ctx.warnings(), r.report.warnings);
  EXPECT_EQ(r.mesh.mesh.triangles, outward.mesh.triangles);
  EXPECT_EQ(r.mesh.mesh.face_labels, outward.mesh.face_labels);
  EXPECT_NEAR(r.report.volume_mm3, signed_volume(outward.mesh), 1e-9 * signed_volume(outward.mesh));
  EXPECT_GT(signed_volume(r.mesh.mesh), 0);
}

TEST(ValidateValid, OnlyTheInwardComponentIsFlipped) {
  AttributedMesh a = cube(20), b = cube(10, {40, 0, 0});
  flip_all(b.mesh);
  auto r = run(merge(a, b));
  ASSERT_TRUE(r.report.ok()) << r.report.first_error().to_string();
  EXPECT_TRUE(r.report.flipped);
  ASSERT_EQ(r.report.warnings.size(), 1u);
  EXPECT_EQ(r.report.warnings[0], "component 1 (12 faces) was inward-oriented: flipped");
  EXPECT_EQ(r.mesh.mesh.triangles, merge(a, cube(10, {40, 0, 0})).mesh.triangles);
  EXPECT_NEAR(r.report.volume_mm3, 8000.0 + 1000.0, 1e-9);
}

// ------------------------------------------------------------------ bad input

// A triangle and its reverse: closed, manifold and consistently wound, but it
// encloses nothing. The self-intersection test reports it; admission runs
// without that test, so the volume check must refuse it too.
TEST(ValidateErrors, FlatClosedSheetBesideACube) {
  AttributedMesh m = cube(20);
  const auto v0 = static_cast<uint32_t>(m.mesh.positions.size());
  m.mesh.positions.push_back({40, 0, 0});
  m.mesh.positions.push_back({50, 0, 0});
  m.mesh.positions.push_back({40, 10, 0});
  m.mesh.triangles.push_back({v0, v0 + 1, v0 + 2});
  m.mesh.triangles.push_back({v0, v0 + 2, v0 + 1});
  m.mesh.face_labels.push_back(0);
  m.mesh.face_labels.push_back(0);
  ValidateOptions off;
  off.check_self_intersections = false;
  for (const ValidateOptions& o : {ValidateOptions{}, off}) {
    auto r = run(m, o);
    const auto& p = expect_problem(r.report, ErrorCode::kSelfIntersection);
    if (!o.check_self_intersections) {
      EXPECT_EQ(p.count, 1u);
      EXPECT_TRUE(contains(p.message, "encloses no volume")) << p.message;
      EXPECT_TRUE(contains(p.message, "component 1 (2 faces from face 12)")) << p.message;
    }
  }
}


TEST(ValidateErrors, EmptyMesh) {
  auto r = run({});
  EXPECT_EQ(r.report.first_error().code, ErrorCode::kNoFaces);
  EXPECT_EQ(r.report.problems.size(), 1u);
}

TEST(ValidateErrors, LabelArraySizeMismatch) {
  AttributedMesh m = cube(20);
  m.mesh.face_labels.pop_back();
  auto r = run(m);
  EXPECT_EQ(r.report.first_error().code, ErrorCode::kParseError);
  EXPECT_TRUE(contains(r.report.problems[0].message, "11 entries for 12 faces"))
      << r.report.problems[0].message;
}

TEST(ValidateErrors, IndexOutOfRange) {
  AttributedMesh m = cube(20);
  m.mesh.triangles[7][1] = 100;
  m.mesh.triangles[9][2] = 8;  // one past the last vertex
  auto r = run(m);
  const auto& p = expect_problem(r.report, ErrorCode::kIndexOutOfRange);
  EXPECT_EQ(p.count, 2u);
  EXPECT_EQ(p.where, (std::vector<uint64_t>{7, 9}));
  EXPECT_TRUE(contains(p.message, "face 7 (")) << p.message;
  EXPECT_EQ(r.report.problems.size(), 1u);  // nothing after: the faces are meaningless
}

TEST(ValidateErrors, NonFiniteVertex) {
  AttributedMesh m = cube(20);
  m.mesh.positions[3][1] = std::numeric_limits<double>::quiet_NaN();
  m.mesh.positions[5][2] = std::numeric_limits<double>::infinity();
  auto r = run(m);
  const auto& p = expect_problem(r.report, ErrorCode::kNonFiniteVertex);
  EXPECT_EQ(p.count, 2u);
  EXPECT_EQ(p.where, (std::vector<uint64_t>{3, 5}));
  EXPECT_TRUE(contains(p.message, "vertex 3 (")) << p.message;
  EXPECT_EQ(r.report.problems.size(), 1u);
}

TEST(ValidateErrors, TooManyLabels) {
  AttributedMesh m = fixtures::cube_six_colors(20, 2);
  ValidateOptions opt;
  opt.max_labels = 4;
  auto r = run(m, opt);
  const auto& p = expect_problem(r.report, ErrorCode::kTooManyLabels);
  EXPECT_EQ(p.count, 2u);  // labels 4 and 5 are over the limit
  const auto& labels = m.mesh.face_labels;
  uint64_t first4 = std::find(labels.begin(), labels.end(), 4u) - labels.begin();
  uint64_t first5 = std::find(labels.begin(), labels.end(), 5u) - labels.begin();
  EXPECT_EQ(p.where, (std::vector<uint64_t>{first4, first5}));
  EXPECT_TRUE(contains(p.message, "label 4 in face " + std::to_string(first4))) << p.message;
  EXPECT_EQ(r.report.problems.size(), 1u);  // the geometry was checked and is fine
  opt.max_labels = 6;
  EXPECT_TRUE(run(m, opt).report.ok());
}

TEST(ValidateErrors, ZeroAreaFace) {
  // Split edge (a,b) of one triangle at its exact midpoint m and close the
  // T-junction with the flat triangle (a,b,m): closed and manifold, but flat.
  AttributedMesh mesh = cube(20);
  TriMesh& tm = mesh.mesh;
  const Tri t = tm.triangles[0];
  const uint32_t a = t[0], b = t[1], c = t[2];
  const Vec3 &pa = tm.positions[a], &pb = tm.positions[b];
  tm.positions.push_back({(pa[0] + pb[0]) / 2, (pa[1] + pb[1]) / 2, (pa[2] + pb[2]) / 2});
  const uint32_t mid = static_cast<uint32_t>(tm.positions.size() - 1);
  tm.triangles[0] = {a, mid, c};
  tm.triangles.push_back({mid, b, c});
  tm.triangles.push_back({a, b, mid});
  tm.face_labels.resize(tm.triangles.size(), 0);
  ASSERT_TRUE(test::topology(tm).closed_manifold_oriented());
  auto r = run(mesh);
  const auto& p = expect_problem(r.report, ErrorCode::kDegenerateFace);
  EXPECT_EQ(p.count, 1u);
  EXPECT_EQ(p.where, (std::vector<uint64_t>{13}));
  EXPECT_TRUE(contains(p.message, "face 13 (")) << p.message;
  EXPECT_EQ(r.report.problems.size(), 1u);
}

TEST(ValidateErrors, RepeatedVertexIndex) {
  AttributedMesh m = cube(20);
  m.mesh.triangles[5][1] = m.mesh.triangles[5][0];
  auto r = run(m);
  const auto& p = expect_problem(r.report, ErrorCode::kDegenerateFace);
  EXPECT_EQ(p.where, (std::vector<uint64_t>{5}));
  EXPECT_TRUE(contains(p.message, "face 5 (")) << p.message;
  EXPECT_TRUE(contains(p.message, "repeats a vertex")) << p.message;
  EXPECT_EQ(r.report.problems.size(), 1u);  // no edge noise from the collapsed edge
}

TEST(ValidateErrors, CubeWithOneFaceRemoved) {
  const int n = 2;
  AttributedMesh full = fixtures::cube_six_colors(20, n);
  AttributedMesh m;
  m.mesh.positions = full.mesh.positions;
  for (size_t f = 0; f < full.mesh.num_faces(); ++f) {
    if (full.mesh.face_labels[f] == 5) continue;  // the +z side
    m.mesh.triangles.push_back(full.mesh.triangles[f]);
    m.mesh.face_labels.push_back(full.mesh.face_labels[f]);
  }
  auto r = run(m);
  const auto& p = expect_problem(r.report, ErrorCode::kOpenBoundary);
  EXPECT_EQ(p.count, 4u * n);
  // Reference: the lowest face with a once-used edge, that edge as it winds.
  auto edges = edge_faces(m.mesh);
  uint32_t best_face = ~0u;
  std::pair<uint32_t, uint32_t> best_edge;
  for (uint32_t f = 0; f < m.mesh.num_faces() && best_face == ~0u; ++f)
    for (int k = 0; k < 3; ++k) {
      uint32_t a = m.mesh.triangles[f][k], b = m.mesh.triangles[f][(k + 1) % 3];
      if (edges[std::minmax(a, b)].size() == 1) {
        best_face = f;
        best_edge = {a, b};
        break;
      }
    }
  ASSERT_GE(p.where.size(), 2u);
  EXPECT_EQ(p.where[0], best_edge.first);
  EXPECT_EQ(p.where[1], best_edge.second);
  const std::string text = r.report.first_error().to_string();
  EXPECT_TRUE(contains(text, "OPEN_BOUNDARY: 8 edges are used by one face only, first: " +
                                 edge_text(best_edge.first, best_edge.second) + " in face " +
                                 std::to_string(best_face)))
      << text;
  EXPECT_EQ(p.where.size(), 2 * ValidateOptions{}.max_listed);
  EXPECT_TRUE(contains(text, ", ...")) << text;
}

TEST(ValidateErrors, ThreeFacesOnOneEdge) {
  AttributedMesh m = cube(20);
  const Tri t = m.mesh.triangles[3];
  m.mesh.positions.push_back({0, 0, 40});
  m.mesh.triangles.push_back({t[0], t[1], static_cast<uint32_t>(m.mesh.positions.size() - 1)});
  m.mesh.face_labels.push_back(0);
  auto r = run(m);
  const auto& p = expect_problem(r.report, ErrorCode::kNonManifoldEdge);
  EXPECT_EQ(p.count, 1u);
  auto [lo, hi] = std::minmax(t[0], t[1]);
  EXPECT_EQ(p.where, (std::vector<uint64_t>{lo, hi}));
  std::string faces;
  const auto edges = edge_faces(m.mesh);
  for (uint32_t f : edges.at({lo, hi})) faces += (faces.empty() ? "" : ", ") + std::to_string(f);
  EXPECT_TRUE(contains(p.message, edge_text(lo, hi) + " in faces " + faces)) << p.message;
  // The fin's two free edges are open.
  EXPECT_EQ(expect_problem(r.report, ErrorCode::kOpenBoundary).count, 2u);
  EXPECT_EQ(r.report.find(ErrorCode::kNonManifoldVertex), nullptr);  // skipped: meaningless
}

TEST(ValidateErrors, TwoCubesTouchingAtOneVertex) {
  AttributedMesh m = merge(cube(2), cube(2, {2, 2, 2}));
  weld_exact(m.mesh);  // the corner (1,1,1) becomes one vertex
  ASSERT_EQ(m.mesh.num_vertices(), 15u);
  uint32_t shared = 0;
  for (uint32_t v = 0; v < m.mesh.num_vertices(); ++v)
    if (m.mesh.positions[v] == Vec3{1, 1, 1}) shared = v;
  auto r = run(m);
  const auto& p = expect_problem(r.report, ErrorCode::kNonManifoldVertex);
  EXPECT_EQ(p.count, 1u);
  EXPECT_EQ(p.where, (std::vector<uint64_t>{shared}));
  EXPECT_TRUE(contains(p.message, "vertex " + std::to_string(shared) + " (2 fans)")) << p.message;
  EXPECT_EQ(r.report.problems.size(), 1u);
}

TEST(ValidateErrors, OneFlippedFace) {
  AttributedMesh m = fixtures::sphere_with_cap();
  const uint32_t flipped = 10;
  std::swap(m.mesh.triangles[flipped][1], m.mesh.triangles[flipped][2]);
  auto r = run(m);
  const auto& p = expect_problem(r.report, ErrorCode::kInconsistentOrientation);
  EXPECT_EQ(p.count, 3u);
  ASSERT_EQ(p.where.size(), 6u);
  const Tri& t = m.mesh.triangles[flipped];
  for (size_t k = 0; k < 6; k += 2) {
    bool edge_of_face = false;
    for (int c = 0; c < 3; ++c)
      edge_of_face |= p.where[k] == t[c] && p.where[k + 1] == t[(c + 1) % 3];
    EXPECT_TRUE(edge_of_face) << edge_text(p.where[k], p.where[k + 1]);
  }
  EXPECT_TRUE(contains(p.message, edge_text(p.where[0], p.where[1]) + " in faces ")) << p.message;
  EXPECT_TRUE(contains(p.message, " and " + std::to_string(flipped)) ||
              contains(p.message, "faces " + std::to_string(flipped) + " and"))
      << p.message;
  EXPECT_EQ(r.report.problems.size(), 1u);
}

TEST(ValidateErrors, InterpenetratingCubes) {
  AttributedMesh a = cube(20, {0, 0, 0}, 2);
  AttributedMesh m = merge(a, cube(20, {10, 5, 3}, 2));
  const uint32_t na = static_cast<uint32_t>(a.mesh.num_faces());
  auto r = run(m);
  const auto& p = expect_problem(r.report, ErrorCode::kSelfIntersection);
  EXPECT_GT(p.count, 0u);
  ASSERT_EQ(p.where.size(), 2 * std::min<uint64_t>(p.count, ValidateOptions{}.max_listed));
  // Each cube alone is clean: every pair has one face of each; boxes overlap.
  auto box = [&](uint64_t f) {
    std::vector<Vec3> pts;
    for (uint32_t v : m.mesh.triangles[f]) pts.push_back(m.mesh.positions[v]);
    return bounding_box(pts);
  };
  for (size_t k = 0; k < p.where.size(); k += 2) {
    EXPECT_LT(p.where[k], na);
    EXPECT_GE(p.where[k + 1], na);
    BoundingBox x = box(p.where[k]), y = box(p.where[k + 1]);
    for (int d = 0; d < 3; ++d) EXPECT_TRUE(x.min[d] <= y.max[d] && y.min[d] <= x.max[d]);
  }
  EXPECT_TRUE(contains(p.message, "), first: (" + std::to_string(p.where[0]) + "," +
                                      std::to_string(p.where[1]) + ")"))
      << p.message;
  EXPECT_EQ(r.report.problems.size(), 1u);

  ValidateOptions off;
  off.check_self_intersections = false;
  EXPECT_EQ(run(m, off).report.find(ErrorCode::kSelfIntersection), nullptr);
}

TEST(ValidateErrors, SmallCubeInsideBigCube) {
  AttributedMesh m = merge(cube(20), cube(5, {2, 1, 0}));
  auto r = run(m);
  const auto& p = expect_problem(r.report, ErrorCode::kNestedComponents);
  EXPECT_EQ(p.count, 1u);
  EXPECT_EQ(p.where, (std::vector<uint64_t>{1, 0}));
  EXPECT_TRUE(contains(p.message, "component 1 (12 faces from face 12) inside component 0"))
      << p.message;
  EXPECT_EQ(r.report.problems.size(), 1u);

  // As a cavity (inner shell inward) it is rejected the same way.
  AttributedMesh inner = cube(5, {2, 1, 0});
  flip_all(inner.mesh);
  EXPECT_EQ(run(merge(cube(20), inner)).report.first_error().code, ErrorCode::kNestedComponents);
  // The same cube beside the big one is fine.
  EXPECT_TRUE(run(merge(cube(20), cube(5, {20, 1, 0}))).report.ok());
}

TEST(ValidateErrors, InvalidOptions) {
  ValidateOptions opt;
  opt.max_labels = 0;
  EXPECT_EQ(run(cube(20), opt).report.first_error().code, ErrorCode::kInvalidOption);
  opt = {};
  opt.degenerate_area_rel = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(run(cube(20), opt).report.first_error().code, ErrorCode::kInvalidOption);
}

// ------------------------------------------------------- cancellation, speed

TEST(ValidateCancel, CancelledBeforeStart) {
  Context ctx;
  ctx.cancel();
  auto r = validate(fixtures::sphere_with_cap(), {}, ctx);
  ASSERT_EQ(r.report.problems.size(), 1u);
  EXPECT_EQ(r.report.problems[0].code, ErrorCode::kCancelled);
}

TEST(ValidateCancel, DeadlinePassed) {
  Context ctx;
  ctx.set_deadline(Context::Clock::now() - std::chrono::seconds(1));
  auto r = validate(fixtures::sphere_with_cap(), {}, ctx);
  ASSERT_EQ(r.report.problems.size(), 1u);
  EXPECT_EQ(r.report.problems[0].code, ErrorCode::kDeadlineExceeded);
}

TEST(ValidateCancel, CancelledMidway) {
  Context ctx;
  double last = -1;
  ctx.set_progress_callback([&](std::string_view stage, double f) {
    EXPECT_EQ(stage, "validate");
    EXPECT_GE(f, last);  // monotone
    last = f;
    if (f >= 0.1) ctx.cancel();
  });
  auto r = validate(fixtures::sphere_with_cap(25, 5), {}, ctx);
  ASSERT_EQ(r.report.problems.size(), 1u);
  EXPECT_EQ(r.report.problems[0].code, ErrorCode::kCancelled);
  EXPECT_LT(last, 0.3);  // stopped in the edge pass, right after the cancel
}

// A cancel arriving while CGAL runs the self-intersection test stops it: the
// progress step that follows that test is never reported. Sequential and TBB
// (where the stop travels through worker threads).
TEST(ValidateCancel, CancelledInsideSelfIntersectionTest) {
  const AttributedMesh big = fixtures::sphere_with_cap(25, 8);  // 1,310,720 faces
  for (bool parallel : {false, true}) {
    SCOPED_TRACE(parallel ? "parallel" : "sequential");
    Context ctx;
    std::atomic<double> last{0};
    std::chrono::steady_clock::time_point cancelled_at;
    ctx.set_progress_callback([&](std::string_view, double f) { last = f; });
    std::thread canceller([&] {
      // 0.35: the halfedge mesh is built and CGAL starts.
      while (last.load() < 0.35) std::this_thread::sleep_for(std::chrono::milliseconds(1));
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      cancelled_at = std::chrono::steady_clock::now();
      ctx.cancel();
    });
    ValidateOptions opt;
    opt.parallel = parallel;
    auto r = validate(big, opt, ctx);
    auto returned_at = std::chrono::steady_clock::now();
    canceller.join();
    std::printf("%s: returned %.3f s after the cancel\n", parallel ? "parallel" : "sequential",
                std::chrono::duration<double>(returned_at - cancelled_at).count());
    ASSERT_EQ(r.report.problems.size(), 1u);
    EXPECT_EQ(r.report.problems[0].code, ErrorCode::kCancelled);
    EXPECT_LT(last.load(), 0.85);
  }
}

TEST(ValidateSpeed, MillionFaceSphere) {
#ifndef NDEBUG
  GTEST_SKIP() << "timing is only meaningful in optimised builds (CGAL debug checks are O(F) each)";
#endif
  AttributedMesh m = fixtures::sphere_with_cap(25, 8);  // 1,310,720 faces
  auto start = std::chrono::steady_clock::now();
  auto r = run(std::move(m));
  double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(r.report.ok()) << r.report.first_error().to_string();
  EXPECT_EQ(r.report.components, 1u);
  std::printf("validate: %zu faces in %.2f s\n", r.mesh.mesh.num_faces(), seconds);
  RecordProperty("seconds", std::to_string(seconds));
  // Generous for a shared 2-core machine; a quadratic step would take minutes.
  EXPECT_LT(seconds, 30.0);
}

}  // namespace
}  // namespace volseg
