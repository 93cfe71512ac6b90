#include "tetrahedralize/surface_features.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <utility>

#include "detail/vec3_ops.h"

namespace volseg::tetra {
namespace {

double length(const Vec3& a, const Vec3& b) {
  return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                   (a[2] - b[2]) * (a[2] - b[2]));
}

// The corner angle at a between the edges to b and c, in degrees, from the
// three edge lengths (law of cosines; robust enough for a shape statistic).
double corner_deg(double opposite, double side1, double side2) {
  if (side1 <= 0 || side2 <= 0) return 0;
  double c = (side1 * side1 + side2 * side2 - opposite * opposite) / (2 * side1 * side2);
  return std::acos(std::clamp(c, -1.0, 1.0)) * 180 / M_PI;
}

Vec3 unit_normal(const TriMesh& s, size_t f) {
  const auto& t = s.triangles[f];
  const Vec3& a = s.positions[t[0]];
  const Vec3 n = cross(sub(s.positions[t[1]], a), sub(s.positions[t[2]], a));
  const double l = norm(n);
  return l > 0 ? Vec3{n[0] / l, n[1] / l, n[2] / l} : Vec3{0, 0, 0};
}

bool coplanar(const Vec3& m, const Vec3& n) { return dot(m, n) > 0 && norm(cross(m, n)) < kCoplanarSine; }

// The faces whose flat patch (faces joined across edges between coplanar
// faces) is exactly two faces. Edges with other than two faces join nothing.
size_t count_split_quad_faces(const TriMesh& s) {
  const size_t nf = s.triangles.size();
  std::vector<std::pair<uint64_t, uint32_t>> edges;  // (sorted vertex pair, face)
  edges.reserve(3 * nf);
  for (size_t f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      const uint64_t a = s.triangles[f][k], b = s.triangles[f][(k + 1) % 3];
      edges.push_back({std::min(a, b) << 32 | std::max(a, b), static_cast<uint32_t>(f)});
    }
  std::sort(edges.begin(), edges.end());
  std::vector<Vec3> normals(nf);
  for (size_t f = 0; f < nf; ++f) normals[f] = unit_normal(s, f);
  std::vector<uint8_t> flat_neighbours(nf, 0);  // capped at 2
  std::vector<uint32_t> partner(nf, 0);
  for (size_t i = 0; i < edges.size();) {
    size_t j = i;
    while (j < edges.size() && edges[j].first == edges[i].first) ++j;
    if (j - i == 2) {
      const uint32_t f = edges[i].second, g = edges[i + 1].second;
      if (f != g && coplanar(normals[f], normals[g])) {
        for (auto [x, y] : {std::pair{f, g}, std::pair{g, f}}) {
          if (flat_neighbours[x] < 2) ++flat_neighbours[x];
          partner[x] = y;
        }
      }
    }
    i = j;
  }
  size_t n = 0;
  for (size_t f = 0; f < nf; ++f)
    n += flat_neighbours[f] == 1 && flat_neighbours[partner[f]] == 1;
  return n;
}

}  // namespace

SurfaceFeatures measure_surface(const TriMesh& s) {
  SurfaceFeatures f;
  f.faces = s.triangles.size();
  f.volume_mm3 = signed_volume(s);
  f.area_mm2 = surface_area(s);
  std::vector<double> edges;
  edges.reserve(3 * f.faces);
  std::vector<std::pair<double, double>> longest(f.faces);  // (edge, area)
  f.min_angle_deg = 180;
  for (size_t i = 0; i < f.faces; ++i) {
    const auto& t = s.triangles[i];
    const Vec3 &a = s.positions[t[0]], &b = s.positions[t[1]], &c = s.positions[t[2]];
    const double ab = length(a, b), bc = length(b, c), ca = length(c, a);
    edges.insert(edges.end(), {ab, bc, ca});
    const double angle = std::min({corner_deg(bc, ab, ca), corner_deg(ca, ab, bc),
                                   corner_deg(ab, bc, ca)});
    const double area = triangle_area(s, i);
    f.min_angle_deg = std::min(f.min_angle_deg, angle);
    if (angle < kSliverAngleDeg) {
      ++f.sliver_faces;
      f.sliver_area_mm2 += area;
    }
    longest[i] = {std::max({ab, bc, ca}), area};
  }
  if (f.faces == 0) return f;
  std::sort(longest.begin(), longest.end());
  f.face_edge_sorted.resize(f.faces);
  f.area_prefix.assign(f.faces + 1, 0);
  for (size_t i = 0; i < f.faces; ++i) {
    f.face_edge_sorted[i] = longest[i].first;
    f.area_prefix[i + 1] = f.area_prefix[i] + longest[i].second;
  }
  std::nth_element(edges.begin(), edges.begin() + edges.size() / 2, edges.end());
  f.edge_median_mm = edges[edges.size() / 2];
  auto [lo, hi] = std::minmax_element(edges.begin(), edges.end());
  f.edge_min_mm = *lo;
  f.edge_max_mm = *hi;
  f.thin_mm = f.area_mm2 > 0 ? 4 * f.volume_mm3 / f.area_mm2 : 0;
  f.split_quad_faces = count_split_quad_faces(s);
  return f;
}

double area_fraction_coarser_than(const SurfaceFeatures& f, double length_mm) {
  if (f.faces == 0 || f.area_prefix.back() <= 0) return 0;
  const size_t k = faces_finer_than(f, length_mm);
  return 1 - f.area_prefix[k] / f.area_prefix.back();
}

size_t faces_finer_than(const SurfaceFeatures& f, double length_mm) {
  return static_cast<size_t>(std::upper_bound(f.face_edge_sorted.begin(), f.face_edge_sorted.end(),
                                              length_mm) -
                             f.face_edge_sorted.begin());
}

}  // namespace volseg::tetra
