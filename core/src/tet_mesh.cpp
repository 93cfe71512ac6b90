#include "volseg/tet_mesh.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdint>
#include <span>

namespace volseg {

double tet_volume(const TetMesh& mesh, size_t tet) {
  const auto& t = mesh.tets[tet];
  const Vec3& a = mesh.positions[t[0]];
  const Vec3& b = mesh.positions[t[1]];
  const Vec3& c = mesh.positions[t[2]];
  const Vec3& d = mesh.positions[t[3]];
  double ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
  double vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
  double wx = d[0] - a[0], wy = d[1] - a[1], wz = d[2] - a[2];
  return (ux * (vy * wz - vz * wy) - uy * (vx * wz - vz * wx) + uz * (vx * wy - vy * wx)) / 6.0;
}

double total_volume(const TetMesh& mesh) {
  // Kahan summation: a million small terms.
  double sum = 0, comp = 0;
  for (size_t t = 0; t < mesh.tets.size(); ++t) {
    double y = tet_volume(mesh, t) - comp;
    double s = sum + y;
    comp = (s - sum) - y;
    sum = s;
  }
  return sum;
}

namespace {

using Face = std::array<uint32_t, 3>;

Face sorted_face(const std::array<uint32_t, 4>& t, int f) {
  Face v{t[kTetFace[f][0]], t[kTetFace[f][1]], t[kTetFace[f][2]]};
  if (v[0] > v[1]) std::swap(v[0], v[1]);
  if (v[1] > v[2]) std::swap(v[1], v[2]);
  if (v[0] > v[1]) std::swap(v[0], v[1]);
  return v;
}

// The tets at each vertex in tet order (a counting sort: offsets, then lists).
struct VertexTets {
  std::vector<uint32_t> offset, tets;
  std::span<const uint32_t> at(uint32_t v) const { return {tets.data() + offset[v], offset[v + 1] - offset[v]}; }
};

VertexTets vertex_tets(const TetMesh& mesh) {
  uint32_t nv = 0;
  for (const auto& t : mesh.tets) nv = std::max({nv, t[0] + 1, t[1] + 1, t[2] + 1, t[3] + 1});
  VertexTets s;
  s.offset.assign(static_cast<size_t>(nv) + 1, 0);
  auto each_corner = [&](const std::array<uint32_t, 4>& t, auto&& fn) {
    for (int k = 0; k < 4; ++k)  // a repeated corner counts once
      if (std::find(t.begin(), t.begin() + k, t[k]) == t.begin() + k) fn(t[k]);
  };
  for (const auto& t : mesh.tets) each_corner(t, [&](uint32_t v) { ++s.offset[v + 1]; });
  for (size_t v = 0; v < nv; ++v) s.offset[v + 1] += s.offset[v];
  s.tets.resize(s.offset[nv]);
  std::vector<uint32_t> fill(s.offset.begin(), s.offset.end() - 1);
  for (uint32_t t = 0; t < mesh.tets.size(); ++t) each_corner(mesh.tets[t], [&](uint32_t v) { s.tets[fill[v]++] = t; });
  return s;
}

// The faces whose smallest corner is v (every face of v's tets that has it
// so), as (other two corners, tet, local face) in that order: the tets with
// one face, in (tet, local face) order, are paired first with second, third
// with fourth (two in a valid mesh), as a single pass pairing open faces
// would pair them.
struct FaceUse {
  uint32_t b, c, tet, local;
  auto operator<=>(const FaceUse&) const = default;
};

void pair_faces_at(TetMesh& mesh, std::span<const uint32_t> star, uint32_t v, std::vector<FaceUse>& uses) {
  uses.clear();
  for (uint32_t t : star)
    for (uint32_t f = 0; f < 4; ++f) {
      const Face k = sorted_face(mesh.tets[t], static_cast<int>(f));
      if (k[0] == v) uses.push_back({k[1], k[2], t, f});
    }
  std::sort(uses.begin(), uses.end());
  for (size_t i = 0; i < uses.size();) {
    size_t j = i + 1;
    while (j < uses.size() && uses[j].b == uses[i].b && uses[j].c == uses[i].c) ++j;
    for (size_t k = i; k < j; ++k) {
      const size_t partner = (k - i) ^ 1;
      mesh.neighbors[uses[k].tet][uses[k].local] =
          i + partner < j ? static_cast<int32_t>(uses[i + partner].tet) : -1;
    }
    i = j;
  }
}

}  // namespace

void build_neighbors(TetMesh& mesh) {
  const VertexTets stars = vertex_tets(mesh);
  mesh.neighbors.resize(mesh.tets.size());
  const size_t nv = stars.offset.size() - 1;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nv, 1024), [&](const tbb::blocked_range<size_t>& r) {
    std::vector<FaceUse> uses;
    for (size_t v = r.begin(); v < r.end(); ++v)
      pair_faces_at(mesh, stars.at(static_cast<uint32_t>(v)), static_cast<uint32_t>(v), uses);
  });
}

}  // namespace volseg
