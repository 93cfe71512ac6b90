#include "volseg/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

#include "detail/vec3_ops.h"

namespace volseg {
namespace {

uint64_t edge_key(uint32_t u, uint32_t w) {
  return (static_cast<uint64_t>(std::min(u, w)) << 32) | std::max(u, w);
}

// Each edge's triangles (edge_key), and each triangle's unit normal: what
// fold_metrics and the dihedral angles read.
struct EdgeFaces {
  std::unordered_map<uint64_t, std::vector<uint32_t>> faces_of_edge;
  std::vector<Vec3> normal;
};

EdgeFaces edge_faces(const std::vector<Vec3>& positions, const std::vector<Tri>& triangles) {
  EdgeFaces out;
  out.normal.resize(triangles.size());
  for (uint32_t f = 0; f < triangles.size(); ++f) {
    const Tri& t = triangles[f];
    out.normal[f] = cross(sub(positions[t[1]], positions[t[0]]), sub(positions[t[2]], positions[t[0]]));
    normalize(out.normal[f]);
    for (int k = 0; k < 3; ++k) out.faces_of_edge[edge_key(t[k], t[(k + 1) % 3])].push_back(f);
  }
  return out;
}

// The length of segment pq inside the ball (c, r).
double length_in_ball(const Vec3& p, const Vec3& q, const Vec3& c, double r) {
  const Vec3 d = sub(q, p), f = sub(p, c);
  const double a = dot(d, d), b = 2 * dot(f, d), k = dot(f, f) - r * r;
  const double disc = b * b - 4 * a * k;
  if (a <= 0 || disc <= 0) return 0;
  const double root = std::sqrt(disc);
  const double t0 = std::max(0.0, (-b - root) / (2 * a)), t1 = std::min(1.0, (-b + root) / (2 * a));
  return t1 > t0 ? (t1 - t0) * std::sqrt(a) : 0;
}

// An interior edge: its ends and signed dihedral angle.
struct DihedralEdge {
  Vec3 p, q;
  double beta;
};

// The interior edges of a surface with their signed dihedral angles
// (positive where the surface turns towards its back, for the first
// triangle's orientation).
std::vector<DihedralEdge> dihedral_edges(const std::vector<Vec3>& positions, const std::vector<Tri>& triangles) {
  const EdgeFaces ef = edge_faces(positions, triangles);
  std::vector<DihedralEdge> out;
  for (const auto& [key, fs] : ef.faces_of_edge) {
    if (fs.size() != 2) continue;
    const uint32_t u = static_cast<uint32_t>(key >> 32), w = static_cast<uint32_t>(key & 0xFFFFFFFFu);
    const Tri& t0 = triangles[fs[0]];
    int k = 0;
    while (t0[k] != u) ++k;
    Vec3 e = sub(positions[w], positions[u]);  // along the first triangle's orientation
    if (t0[(k + 1) % 3] != w) e = scale(e, -1.0);
    if (!normalize(e)) continue;
    const Vec3 &n0 = ef.normal[fs[0]], &n1 = ef.normal[fs[1]];
    out.push_back({positions[u], positions[w], std::atan2(dot(cross(n0, n1), e), dot(n0, n1))});
  }
  return out;
}

}  // namespace

double mean_abs_curvature_at_scale(const std::vector<Vec3>& positions, const std::vector<Tri>& triangles,
                                   double radius_mm) {
  const std::vector<DihedralEdge> edges = dihedral_edges(positions, triangles);
  if (edges.empty() || !(radius_mm > 0)) return 0;
  // A grid of cells radius_mm wide, each listing the edges whose box meets it.
  auto cell = [&](double x) { return static_cast<int64_t>(std::floor(x / radius_mm)); };
  auto cell_key = [](int64_t i, int64_t j, int64_t k) {
    return (static_cast<uint64_t>(i & 0x1FFFFF) << 42) | (static_cast<uint64_t>(j & 0x1FFFFF) << 21) |
           static_cast<uint64_t>(k & 0x1FFFFF);
  };
  std::unordered_map<uint64_t, std::vector<uint32_t>> grid;
  for (uint32_t e = 0; e < edges.size(); ++e) {
    const Vec3 &p = edges[e].p, &q = edges[e].q;
    for (int64_t i = cell(std::min(p[0], q[0])); i <= cell(std::max(p[0], q[0])); ++i)
      for (int64_t j = cell(std::min(p[1], q[1])); j <= cell(std::max(p[1], q[1])); ++j)
        for (int64_t k = cell(std::min(p[2], q[2])); k <= cell(std::max(p[2], q[2])); ++k)
          grid[cell_key(i, j, k)].push_back(e);
  }
  const double disk = 3.14159265358979323846 * radius_mm * radius_mm;
  double weighted = 0, total_area = 0;
  std::vector<uint32_t> seen;
  for (const Tri& t : triangles) {
    const Vec3 &a = positions[t[0]], &b = positions[t[1]], &c = positions[t[2]];
    const double area = 0.5 * norm(cross(sub(b, a), sub(c, a)));
    const Vec3 centre = scale(add(add(a, b), c), 1.0 / 3);
    seen.clear();
    for (int64_t i = cell(centre[0] - radius_mm); i <= cell(centre[0] + radius_mm); ++i)
      for (int64_t j = cell(centre[1] - radius_mm); j <= cell(centre[1] + radius_mm); ++j)
        for (int64_t k = cell(centre[2] - radius_mm); k <= cell(centre[2] + radius_mm); ++k)
          if (auto it = grid.find(cell_key(i, j, k)); it != grid.end())
            seen.insert(seen.end(), it->second.begin(), it->second.end());
    std::sort(seen.begin(), seen.end());
    seen.erase(std::unique(seen.begin(), seen.end()), seen.end());
    double h = 0;
    for (uint32_t e : seen) h += edges[e].beta * length_in_ball(edges[e].p, edges[e].q, centre, radius_mm);
    weighted += area * std::fabs(h) / (2 * disk);
    total_area += area;
  }
  return total_area > 0 ? weighted / total_area : 0;
}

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
      edge_count[edge_key(u, w)]++;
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
      if (edge_count[edge_key(u, w)] != 2) boundary[local[u]] = boundary[local[w]] = 1;
    }
  double sum = 0;
  for (size_t v = 0; v < n; ++v) {
    if (boundary[v] || area[v] <= 0) continue;
    // Δx = 2 H n with Δx = lap / area: |H| A_v = |lap| / 2.
    sum += norm(lap[v]) / 2.0;
    m.interior_area_mm2 += area[v];
    m.interior_vertices++;
  }
  if (m.interior_area_mm2 > 0) m.mean_abs_curvature = sum / m.interior_area_mm2;
  return m;
}

FoldMetrics fold_metrics(const std::vector<Vec3>& positions, const std::vector<Tri>& triangles, double fold_deg,
                         double rim_mm) {
  FoldMetrics out;
  if (triangles.empty()) return out;
  const EdgeFaces ef = edge_faces(positions, triangles);
  const auto& faces_of_edge = ef.faces_of_edge;
  const auto& normal = ef.normal;
  std::vector<double> area(triangles.size());
  Vec3 vector_area{0, 0, 0};
  double total_area = 0, min_edge = std::numeric_limits<double>::infinity();
  for (uint32_t f = 0; f < triangles.size(); ++f) {
    const Tri& t = triangles[f];
    const Vec3 n = cross(sub(positions[t[1]], positions[t[0]]), sub(positions[t[2]], positions[t[0]]));
    area[f] = 0.5 * norm(n);
    total_area += area[f];
    vector_area = add(vector_area, scale(n, 0.5));
    for (int k = 0; k < 3; ++k) min_edge = std::min(min_edge, norm(sub(positions[t[k]], positions[t[(k + 1) % 3]])));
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
