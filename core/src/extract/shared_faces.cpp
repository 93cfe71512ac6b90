#include "extract/internal.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "extract/exact_tests.h"

namespace volseg::extract {

SharedFaces shared_faces(const PartSet& set, uint32_t part, const std::vector<char>& in_r) {
  SharedFaces out;
  const Part& p = set.parts[part];
  std::vector<Vec3> per(set.parts.size(), Vec3{0, 0, 0});
  std::vector<char> seen(set.parts.size(), 0);
  std::vector<std::pair<Vec3, std::array<Vec3, 3>>> faces;  // (unit n_out, corners)
  for (size_t f = 0; f < p.mesh.triangles.size(); ++f) {
    const int32_t nb = p.face_neighbor[f];
    if (nb < 0) continue;
    const Tri& t = p.mesh.triangles[f];
    const Vec3& a = set.positions[p.global_vertex[t[0]]];
    const Vec3& b = set.positions[p.global_vertex[t[1]]];
    const Vec3& c = set.positions[p.global_vertex[t[2]]];
    Vec3 n2 = cross(sub(b, a), sub(c, a));  // 2 · area · n_out
    out.all_interfaces = add(out.all_interfaces, n2);
    const auto r = static_cast<uint32_t>(nb);
    if (r >= in_r.size() || !in_r[r]) continue;
    if (out.faces++ == 0) out.first_face = static_cast<uint32_t>(f);
    per[r] = add(per[r], n2);
    seen[r] = 1;
    out.total = add(out.total, n2);
    if (normalize(n2)) faces.push_back({n2, {a, b, c}});
  }
  std::sort(faces.begin(), faces.end(),
            [](const auto& x, const auto& y) { return x.first < y.first; });
  for (auto& [n, corners] : faces) {
    if (out.normals.empty() || out.normals.back() != n) {
      out.normals.push_back(n);
      out.normal_faces.emplace_back();
    }
    out.normal_faces.back().push_back(corners);
  }
  for (uint32_t r = 0; r < set.parts.size(); ++r)
    if (seen[r]) out.per_neighbor.emplace_back(r, per[r]);
  return out;
}

double tet_face_clearance(const TetMesh& tets, uint32_t t, int f, const Vec3& d, double if_flat) {
  const auto& tt = tets.tets[t];
  const Vec3& a = tets.positions[tt[kTetFace[f][0]]];
  Vec3 n = cross(sub(tets.positions[tt[kTetFace[f][1]]], a), sub(tets.positions[tt[kTetFace[f][2]]], a));
  return normalize(n) ? -dot(d, n) : if_flat;
}

bool slides_on(const Vec3& a, const Vec3& b, const Vec3& c_, const Vec3& d, double c) {
  return std::abs(c) <= kSlideTol && exactly_parallel(a, b, c_, d);
}

double clearance(const SharedFaces& sf, const Vec3& d, bool* slides) {
  double c = 1;
  for (size_t i = 0; i < sf.normals.size(); ++i) {
    const double ci = -dot(d, sf.normals[i]);
    if (ci >= c) continue;
    if (std::all_of(sf.normal_faces[i].begin(), sf.normal_faces[i].end(),
                    [&](const auto& f) { return slides_on(f[0], f[1], f[2], d, ci); })) {
      if (slides) *slides = true;
      continue;  // sliding contact
    }
    c = ci;
  }
  return c;
}

Vec3 part_centroid(const PartSet& set, const Part& p) {
  Vec3 c{0, 0, 0};
  for (uint32_t g : p.global_vertex) c = add(c, set.positions[g]);
  return p.global_vertex.empty() ? c : scale(c, 1.0 / static_cast<double>(p.global_vertex.size()));
}

std::vector<std::pair<uint32_t, int>> shared_tet_faces(const TetMesh& tets, const PartSet& set,
                                                       uint32_t part,
                                                       const std::vector<char>& in_r_part) {
  std::vector<std::pair<uint32_t, int>> out;
  const Part& p = set.parts[part];
  for (size_t f = 0; f < p.mesh.triangles.size(); ++f) {
    const int32_t nb = p.face_neighbor[f];
    if (nb < 0 || static_cast<size_t>(nb) >= in_r_part.size() || !in_r_part[static_cast<size_t>(nb)])
      continue;
    const uint32_t t = p.face_tet[f];
    const Tri& lt = p.mesh.triangles[f];
    std::array<uint32_t, 3> g{p.global_vertex[lt[0]], p.global_vertex[lt[1]], p.global_vertex[lt[2]]};
    std::sort(g.begin(), g.end());
    for (int k = 0; k < 4; ++k) {
      std::array<uint32_t, 3> h{tets.tets[t][kTetFace[k][0]], tets.tets[t][kTetFace[k][1]],
                                tets.tets[t][kTetFace[k][2]]};
      std::sort(h.begin(), h.end());
      if (h == g) {
        out.emplace_back(t, k);
        break;
      }
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

SharedNormals shared_normals(const PartSet& set, uint32_t part, const std::vector<char>& in_r) {
  SharedNormals out;
  const Part& p = set.parts[part];
  for (size_t f = 0; f < p.mesh.triangles.size(); ++f) {
    const int32_t nb = p.face_neighbor[f];
    if (nb < 0 || !in_r[static_cast<size_t>(nb)]) continue;
    const Tri& t = p.mesh.triangles[f];
    const Vec3& a = set.positions[p.global_vertex[t[0]]];
    out.n2.push_back(cross(sub(set.positions[p.global_vertex[t[1]]], a),
                           sub(set.positions[p.global_vertex[t[2]]], a)));
    out.total = add(out.total, out.n2.back());
    out.len.push_back(norm(out.n2.back()));
    out.area += out.len.back();
  }
  return out;
}

}  // namespace volseg::extract
