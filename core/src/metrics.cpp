#include "volseg/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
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

FoldMetrics fold_metrics(const std::vector<Vec3>& positions, const std::vector<Tri>& triangles, double fold_deg,
                         double rim_mm) {
  FoldMetrics out;
  if (triangles.empty()) return out;
  std::vector<Vec3> normal(triangles.size());
  std::vector<double> area(triangles.size());
  Vec3 vector_area{0, 0, 0};
  double total_area = 0, min_edge = std::numeric_limits<double>::infinity();
  std::unordered_map<uint64_t, std::vector<uint32_t>> faces_of_edge;
  for (uint32_t f = 0; f < triangles.size(); ++f) {
    const Tri& t = triangles[f];
    const Vec3 n = cross(sub(positions[t[1]], positions[t[0]]), sub(positions[t[2]], positions[t[0]]));
    area[f] = 0.5 * norm(n);
    total_area += area[f];
    vector_area = add(vector_area, scale(n, 0.5));
    normal[f] = n;
    normalize(normal[f]);
    for (int k = 0; k < 3; ++k) {
      const uint32_t u = t[k], w = t[(k + 1) % 3];
      min_edge = std::min(min_edge, norm(sub(positions[u], positions[w])));
      faces_of_edge[(static_cast<uint64_t>(std::min(u, w)) << 32) | std::max(u, w)].push_back(f);
    }
  }
  std::vector<Vec3> loop;
  for (const auto& [key, fs] : faces_of_edge)
    if (fs.size() == 1) loop.push_back(positions[key >> 32]), loop.push_back(positions[key & 0xFFFFFFFFu]);
  auto near_loop = [&](const Vec3& p) {
    for (const Vec3& q : loop)
      if (norm(sub(p, q)) <= rim_mm) return true;
    return false;
  };
  const double cos_fold = std::cos(fold_deg * 3.14159265358979323846 / 180);
  double all[2] = {0, 0}, rim[2] = {0, 0}, inner[2] = {0, 0};  // {folding weight, weight}
  for (const auto& [key, fs] : faces_of_edge) {
    if (fs.size() != 2) continue;
    const double w = area[fs[0]] + area[fs[1]];
    const bool folds = dot(normal[fs[0]], normal[fs[1]]) < cos_fold;
    const bool at_rim = near_loop(positions[key >> 32]) || near_loop(positions[key & 0xFFFFFFFFu]);
    for (double* acc : {all, at_rim ? rim : inner}) acc[0] += folds ? w : 0, acc[1] += w;
  }
  auto ratio = [](const double* a) { return a[1] > 0 ? a[0] / a[1] : 0.0; };
  out.fold_fraction = ratio(all);
  out.rim_fold_fraction = ratio(rim);
  out.interior_fold_fraction = ratio(inner);
  const double va = norm(vector_area);
  out.flatness = va > 0 ? total_area / va : 0;
  out.min_edge_mm = min_edge;
  return out;
}

}  // namespace volseg
