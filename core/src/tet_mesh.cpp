#include "volseg/tet_mesh.h"

#include <algorithm>
#include <unordered_map>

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

void build_neighbors(TetMesh& mesh) {
  struct Key {
    uint32_t a, b, c;
    bool operator==(const Key&) const = default;
  };
  struct KeyHash {
    size_t operator()(const Key& k) const {
      return (static_cast<size_t>(k.a) * 73856093u) ^ (static_cast<size_t>(k.b) * 19349663u) ^
             (static_cast<size_t>(k.c) * 83492791u);
    }
  };
  mesh.neighbors.assign(mesh.tets.size(), {-1, -1, -1, -1});
  std::unordered_map<Key, uint64_t, KeyHash> open;
  open.reserve(mesh.tets.size() * 2);
  for (uint32_t t = 0; t < mesh.tets.size(); ++t) {
    for (int f = 0; f < 4; ++f) {
      std::array<uint32_t, 3> v{mesh.tets[t][kTetFace[f][0]], mesh.tets[t][kTetFace[f][1]],
                                mesh.tets[t][kTetFace[f][2]]};
      std::sort(v.begin(), v.end());
      Key k{v[0], v[1], v[2]};
      auto it = open.find(k);
      if (it == open.end()) {
        open.emplace(k, (static_cast<uint64_t>(t) << 2) | f);
      } else {
        uint32_t t2 = static_cast<uint32_t>(it->second >> 2);
        int f2 = static_cast<int>(it->second & 3);
        mesh.neighbors[t][f] = static_cast<int32_t>(t2);
        mesh.neighbors[t2][f2] = static_cast<int32_t>(t);
        open.erase(it);
      }
    }
  }
}

}  // namespace volseg
