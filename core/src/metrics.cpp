#include "volseg/metrics.h"

#include <cmath>
#include <unordered_map>

#include "detail/vec3_ops.h"

namespace volseg {
namespace {

}  // namespace

SurfaceMetrics surface_metrics(const std::vector<Vec3>& positions,
                               const std::vector<Tri>& triangles) {
  SurfaceMetrics m;
  // Local index of each used vertex.
  std::unordered_map<uint32_t, uint32_t> local;
  for (const auto& t : triangles)
    for (uint32_t v : t) local.emplace(v, static_cast<uint32_t>(local.size()));
  const size_t n = local.size();
  std::vector<Vec3> lap(n, Vec3{0, 0, 0});
  std::vector<double> area(n, 0);
  // Edge use counts to find boundary vertices (edges used once).
  std::unordered_map<uint64_t, int> edge_count;
  edge_count.reserve(triangles.size() * 2);
  for (const auto& t : triangles) {
    const Vec3* p[3] = {&positions[t[0]], &positions[t[1]], &positions[t[2]]};
    uint32_t id[3] = {local[t[0]], local[t[1]], local[t[2]]};
    double a = 0.5 * norm(cross(sub(*p[1], *p[0]), sub(*p[2], *p[0])));
    m.area_mm2 += a;
    for (int k = 0; k < 3; ++k) {
      area[id[k]] += a / 3;
      uint32_t u = t[k], w = t[(k + 1) % 3];
      uint64_t key = (static_cast<uint64_t>(std::min(u, w)) << 32) | std::max(u, w);
      edge_count[key]++;
    }
    if (a <= 0) continue;
    // Cotangent weights: the angle at corner k weighs the opposite edge.
    for (int k = 0; k < 3; ++k) {
      int i = (k + 1) % 3, j = (k + 2) % 3;
      Vec3 ei = sub(*p[i], *p[k]), ej = sub(*p[j], *p[k]);
      double cot = dot(ei, ej) / norm(cross(ei, ej));
      Vec3 d = sub(*p[j], *p[i]);
      for (int c = 0; c < 3; ++c) {
        lap[id[i]][c] += 0.5 * cot * d[c];
        lap[id[j]][c] -= 0.5 * cot * d[c];
      }
    }
  }
  std::vector<char> boundary(n, 0);
  for (const auto& t : triangles)
    for (int k = 0; k < 3; ++k) {
      uint32_t u = t[k], w = t[(k + 1) % 3];
      uint64_t key = (static_cast<uint64_t>(std::min(u, w)) << 32) | std::max(u, w);
      if (edge_count[key] != 2) boundary[local[u]] = boundary[local[w]] = 1;
    }
  double sum = 0;
  for (size_t v = 0; v < n; ++v) {
    if (boundary[v] || area[v] <= 0) continue;
    // Δx = 2 H n: |H| = |Δx| / 2 with Δx = lap / area.
    sum += norm(lap[v]) / area[v] / 2.0;
    m.interior_vertices++;
  }
  if (m.interior_vertices) m.mean_abs_curvature = sum / m.interior_vertices;
  return m;
}

}  // namespace volseg
