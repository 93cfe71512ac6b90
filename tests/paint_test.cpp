#include "volseg/paint.h"

#include <gtest/gtest.h>

#include <queue>
#include <unordered_map>

#include "test_support.h"
#include "volseg/fixtures.h"
#include "volseg/io.h"

namespace volseg {
namespace {

// Number of edge-connected patches of faces with the given label.
size_t patches(const TriMesh& m, uint32_t label) {
  std::unordered_map<uint64_t, std::vector<uint32_t>> by_edge;
  for (uint32_t f = 0; f < m.triangles.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      uint32_t a = m.triangles[f][k], b = m.triangles[f][(k + 1) % 3];
      by_edge[(uint64_t(std::min(a, b)) << 32) | std::max(a, b)].push_back(f);
    }
  std::vector<char> seen(m.triangles.size(), 0);
  size_t count = 0;
  for (uint32_t s = 0; s < m.triangles.size(); ++s) {
    if (seen[s] || m.face_labels[s] != label) continue;
    ++count;
    std::queue<uint32_t> q;
    q.push(s);
    seen[s] = 1;
    while (!q.empty()) {
      uint32_t f = q.front();
      q.pop();
      for (int k = 0; k < 3; ++k) {
        uint32_t a = m.triangles[f][k], b = m.triangles[f][(k + 1) % 3];
        for (uint32_t g : by_edge[(uint64_t(std::min(a, b)) << 32) | std::max(a, b)])
          if (!seen[g] && m.face_labels[g] == label) seen[g] = 1, q.push(g);
      }
    }
  }
  return count;
}

TEST(Paint, GeodesicGivesOneConnectedPatchPerLabel) {
  auto read = read_mesh(test::real_mesh_path("elephant.off"));
  ASSERT_TRUE(read.ok()) << read.error().to_string();
  AttributedMesh painted = paint(read->mesh, {PaintMethod::kGeodesic, 5});
  ASSERT_EQ(painted.mesh.face_labels.size(), painted.mesh.triangles.size());
  ASSERT_EQ(used_labels(painted.mesh).size(), 5u);
  for (uint32_t l = 0; l < 5; ++l) {
    EXPECT_EQ(patches(painted.mesh, l), 1u) << "label " << l;
    EXPECT_NE(painted.palette.find(l), nullptr);
  }
}

TEST(Paint, Deterministic) {
  auto m = fixtures::sphere_with_cap().mesh;
  auto a = paint(m, {PaintMethod::kGeodesic, 4});
  auto b = paint(m, {PaintMethod::kGeodesic, 4});
  EXPECT_EQ(a.mesh.face_labels, b.mesh.face_labels);
}

TEST(Paint, HeightBandsAreOrderedAndBalanced) {
  auto m = fixtures::sphere_with_cap().mesh;
  auto p = paint(m, {PaintMethod::kHeightBands, 4, 2});
  std::vector<size_t> count(4, 0);
  std::vector<double> zmin(4, 1e9), zmax(4, -1e9);
  for (size_t f = 0; f < p.mesh.num_faces(); ++f) {
    uint32_t l = p.mesh.face_labels[f];
    ASSERT_LT(l, 4u);
    count[l]++;
    double z = 0;
    for (uint32_t v : p.mesh.triangles[f]) z += p.mesh.positions[v][2] / 3;
    zmin[l] = std::min(zmin[l], z);
    zmax[l] = std::max(zmax[l], z);
  }
  for (int l = 0; l < 4; ++l) EXPECT_EQ(count[l], p.mesh.num_faces() / 4);
  for (int l = 0; l + 1 < 4; ++l) EXPECT_LE(zmax[l], zmin[l + 1]);
}

}  // namespace
}  // namespace volseg
