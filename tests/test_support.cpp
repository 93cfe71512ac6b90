#include "test_support.h"

#include "volseg/fixtures.h"
#include "tetrahedralize/surface_features.h"
#include "tetrahedralize/tetgen_plan.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <set>
#include <sstream>

namespace volseg::test {

std::filesystem::path real_mesh_path(const std::string& name) {
  std::filesystem::path p = std::filesystem::path(VOLSEG_TESTDATA_DIR) / name;
  EXPECT_TRUE(std::filesystem::exists(p))
      << p << " is missing: install libcgal-demo (scripts/install-deps.sh) and re-run cmake";
  return p;
}

std::filesystem::path temp_dir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = info ? std::string(info->test_suite_name()) + "." + info->name() : "volseg";
  for (char& c : name)
    if (c == '/') c = '_';
  auto dir = std::filesystem::temp_directory_path() / "volseg-tests" / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

Topology topology(const TriMesh& mesh) {
  std::map<std::pair<uint32_t, uint32_t>, std::pair<int, int>> edges;  // (a<b) -> (a->b count, b->a)
  for (const auto& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) {
      uint32_t a = t[k], b = t[(k + 1) % 3];
      if (a < b) edges[{a, b}].first++;
      else edges[{b, a}].second++;
    }
  Topology topo;
  for (const auto& [e, c] : edges) {
    int n = c.first + c.second;
    if (n == 1) topo.boundary_edges++;
    else if (n > 2) topo.nonmanifold_edges++;
    else if (c.first != 1) topo.misoriented_edges++;
  }
  return topo;
}

namespace {
Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double len(const Vec3& a) { return std::sqrt(dot(a, a)); }
}  // namespace

double point_triangle_distance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = sub(b, a), ac = sub(c, a), ap = sub(p, a);
  auto at = [&](double v, double w) {
    Vec3 q{a[0] + ab[0] * v + ac[0] * w, a[1] + ab[1] * v + ac[1] * w, a[2] + ab[2] * v + ac[2] * w};
    return len(sub(p, q));
  };
  const double d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return len(ap);
  const Vec3 bp = sub(p, b);
  const double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return len(bp);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return at(d1 / (d1 - d3), 0);
  const Vec3 cp = sub(p, c);
  const double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return len(cp);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return at(0, d2 / (d2 - d6));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return at(1 - w, w);
  }
  const double denom = 1 / (va + vb + vc);
  return at(vb * denom, vc * denom);
}

double surface_distance(const TriMesh& s, const Vec3& p) {
  double best = std::numeric_limits<double>::infinity();
  for (const Tri& t : s.triangles)
    best = std::min(best, point_triangle_distance(p, s.positions[t[0]], s.positions[t[1]], s.positions[t[2]]));
  return best;
}

std::string run_command(const std::string& command) {
  std::string out;
  FILE* p = popen((command + " 2>&1").c_str(), "r");
  if (!p) return "popen failed";
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  const int rc = pclose(p);
  if (rc != 0) out = "exit " + std::to_string(rc) + ": " + out;
  return out;
}

AttributedMesh three_band_sphere() {
  AttributedMesh m = fixtures::sphere_with_cap(25, 4, 10);
  for (size_t f = 0; f < m.mesh.num_faces(); ++f) {
    double z = 0;
    for (uint32_t v : m.mesh.triangles[f]) z += m.mesh.positions[v][2] / 3;
    if (z < -10) m.mesh.face_labels[f] = 2;
  }
  m.palette.ensure(2).name = "base";
  return m;
}

DiscretizeOptions collar_steiner_on_edge() {
  // max_edge_mm asks TetGen for the tets a max volume of 1.703986 mm^3 is
  // predicted to give (tetgen_plan.h), with no rerun.
  using namespace tetra;  // NOLINT: the sizing model
  const SurfaceFeatures f = measure_surface(fixtures::dumbbell_with_collar().mesh);
  const double wanted = predicted_tets(Boundary::kRefine, f, 1.703986, 1.6);
  DiscretizeOptions o;
  o.boundary = TetgenBoundary::kRefine;
  o.timeout_s = -1;
  o.max_edge_mm = std::cbrt(f.volume_mm3 * 6 * std::sqrt(2.0) / wanted);
  return o;
}

std::set<std::string> prusa_flagged(const std::vector<std::filesystem::path>& stls) {
  std::string cmd = "prusa-slicer --loglevel 1 --info";
  for (const auto& p : stls) cmd += " '" + p.string() + "'";
  cmd += " 2>&1";
  std::set<std::string> flagged;
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return {"[?] cannot run prusa-slicer"};
  std::string text;
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof buf, pipe)) text.append(buf, n);
  if (pclose(pipe) != 0) return {"[?] prusa-slicer failed: " + text};
  std::istringstream in(text);
  std::string line, file;
  size_t sections = 0;
  while (std::getline(in, line)) {
    if (line.size() > 2 && line.front() == '[' && line.back() == ']') {
      file = line.substr(1, line.size() - 2);
      ++sections;
    }
    for (const char* key : {"manifold = no", "degenerate_facets", "open_edges", "edges_fixed",
                            "facets_removed", "facets_added", "facets_reversed",
                            "backwards_edges", "normals_fixed"})
      if (line.find(key) != std::string::npos) flagged.insert(file);
  }
  if (sections != stls.size()) flagged.insert("[?] " + std::to_string(sections) + " of " +
                                              std::to_string(stls.size()) + " files reported");
  return flagged;
}

void expect_same_tet_mesh(const TetMesh& a, const TetMesh& b) {
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(a.tets, b.tets);
  EXPECT_EQ(a.neighbors, b.neighbors);
  EXPECT_EQ(a.tet_labels, b.tet_labels);
  ASSERT_EQ(a.boundary.size(), b.boundary.size());
  for (size_t i = 0; i < a.boundary.size(); ++i) {
    EXPECT_EQ(a.boundary[i].tet, b.boundary[i].tet) << i;
    EXPECT_EQ(a.boundary[i].local, b.boundary[i].local) << i;
    EXPECT_EQ(a.boundary[i].input_face, b.boundary[i].input_face) << i;
  }
}

}  // namespace volseg::test
