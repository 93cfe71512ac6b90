#include "test_support.h"

#include "volseg/fixtures.h"

#include <gtest/gtest.h>

#include <map>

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

}  // namespace volseg::test
