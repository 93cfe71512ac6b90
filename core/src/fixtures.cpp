#include "volseg/fixtures.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <utility>

namespace volseg::fixtures {
namespace {

constexpr double kPi = std::numbers::pi;

Vec3 normalized(Vec3 v, double radius) {
  double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  return {v[0] / n * radius, v[1] / n * radius, v[2] / n * radius};
}

Vec3 centroid(const TriMesh& m, size_t f) {
  const auto& t = m.triangles[f];
  Vec3 c{0, 0, 0};
  for (uint32_t v : t)
    for (int k = 0; k < 3; ++k) c[k] += m.positions[v][k] / 3.0;
  return c;
}

PaletteEntry entry(uint32_t label, const char* name, Rgba c) { return {label, name, c}; }

// Rings of vertices around z, one per profile point (r, z), closed by poles
// at the first and last profile points (which must have r == 0).
TriMesh revolve(const std::vector<std::pair<double, double>>& profile, int segments) {
  TriMesh m;
  const int n = static_cast<int>(profile.size());
  m.positions.push_back({0, 0, profile.front().second});
  for (int i = 1; i < n - 1; ++i) {
    for (int s = 0; s < segments; ++s) {
      double a = 2 * kPi * s / segments;
      m.positions.push_back({profile[i].first * std::cos(a), profile[i].first * std::sin(a),
                             profile[i].second});
    }
  }
  const uint32_t bottom = static_cast<uint32_t>(m.positions.size());
  m.positions.push_back({0, 0, profile.back().second});
  auto ring = [&](int i, int s) {
    return static_cast<uint32_t>(1 + (i - 1) * segments + ((s % segments) + segments) % segments);
  };
  // Profile runs from top (max z) to bottom: outward winding is (lower, upper) ordered so
  // that the normal points away from the axis.
  for (int s = 0; s < segments; ++s) m.triangles.push_back({0, ring(1, s), ring(1, s + 1)});
  for (int i = 1; i < n - 2; ++i) {
    for (int s = 0; s < segments; ++s) {
      uint32_t a = ring(i, s), b = ring(i, s + 1), c = ring(i + 1, s), d = ring(i + 1, s + 1);
      m.triangles.push_back({a, c, d});
      m.triangles.push_back({a, d, b});
    }
  }
  for (int s = 0; s < segments; ++s)
    m.triangles.push_back({bottom, ring(n - 2, s + 1), ring(n - 2, s)});
  m.face_labels.assign(m.triangles.size(), 0);
  return m;
}

}  // namespace

AttributedMesh sphere_with_cap(double radius, int subdivisions, double cap_z) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  TriMesh m;
  m.positions = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                 {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  m.triangles = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                 {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                 {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                 {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (auto& p : m.positions) p = normalized(p, radius);
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> mid;
    auto midpoint = [&](uint32_t a, uint32_t b) {
      std::pair<uint32_t, uint32_t> key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      const Vec3& pa = m.positions[a];
      const Vec3& pb = m.positions[b];
      m.positions.push_back(
          normalized({(pa[0] + pb[0]) / 2, (pa[1] + pb[1]) / 2, (pa[2] + pb[2]) / 2}, radius));
      uint32_t id = static_cast<uint32_t>(m.positions.size() - 1);
      mid.emplace(key, id);
      return id;
    };
    std::vector<Tri> next;
    next.reserve(m.triangles.size() * 4);
    for (const auto& tri : m.triangles) {
      uint32_t a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]),
               c = midpoint(tri[2], tri[0]);
      next.push_back({tri[0], a, c});
      next.push_back({tri[1], b, a});
      next.push_back({tri[2], c, b});
      next.push_back({a, b, c});
    }
    m.triangles = std::move(next);
  }
  m.face_labels.resize(m.triangles.size());
  for (size_t f = 0; f < m.triangles.size(); ++f) m.face_labels[f] = centroid(m, f)[2] > cap_z;
  AttributedMesh out{std::move(m), {}};
  out.palette.entries = {entry(0, "body", {230, 230, 230, 255}), entry(1, "cap", {220, 50, 47, 255})};
  return out;
}

AttributedMesh cube_six_colors(double size, int n) {
  TriMesh m;
  std::map<std::array<int, 3>, uint32_t> index;
  auto vertex = [&](std::array<int, 3> g) {
    auto it = index.find(g);
    if (it != index.end()) return it->second;
    m.positions.push_back({-size / 2 + size * g[0] / n, -size / 2 + size * g[1] / n,
                           -size / 2 + size * g[2] / n});
    uint32_t id = static_cast<uint32_t>(m.positions.size() - 1);
    index.emplace(g, id);
    return id;
  };
  for (int axis = 0; axis < 3; ++axis) {
    for (int side = 0; side < 2; ++side) {
      const uint32_t label = static_cast<uint32_t>(2 * axis + side);
      const int u = (axis + 1) % 3, v = (axis + 2) % 3;
      for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
          auto at = [&](int a, int b) {
            std::array<int, 3> g{};
            g[axis] = side ? n : 0;
            g[u] = a;
            g[v] = b;
            return vertex(g);
          };
          uint32_t p00 = at(i, j), p10 = at(i + 1, j), p11 = at(i + 1, j + 1), p01 = at(i, j + 1);
          // (u, v, axis) is right-handed: counter-clockwise in (u, v) faces +axis.
          if (side) {
            m.triangles.push_back({p00, p10, p11});
            m.triangles.push_back({p00, p11, p01});
          } else {
            m.triangles.push_back({p00, p11, p10});
            m.triangles.push_back({p00, p01, p11});
          }
          m.face_labels.push_back(label);
          m.face_labels.push_back(label);
        }
      }
    }
  }
  AttributedMesh out{std::move(m), {}};
  const char* names[] = {"-x", "+x", "-y", "+y", "-z", "+z"};
  for (uint32_t k = 0; k < 6; ++k) out.palette.entries.push_back({k, names[k], default_color(k + 1)});
  return out;
}

AttributedMesh torus_two_bands(double R, double r, int nu, int nv, double band) {
  TriMesh m;
  for (int i = 0; i < nu; ++i) {
    double u = 2 * kPi * i / nu;
    for (int j = 0; j < nv; ++j) {
      double v = 2 * kPi * j / nv;
      m.positions.push_back({(R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u),
                             r * std::sin(v)});
    }
  }
  auto id = [&](int i, int j) { return static_cast<uint32_t>((i % nu) * nv + (j % nv)); };
  for (int i = 0; i < nu; ++i) {
    double uc = 2 * kPi * (i + 0.5) / nu;
    uint32_t label = 0;
    if (uc < band) label = 1;
    if (uc >= kPi && uc < kPi + band) label = 2;
    for (int j = 0; j < nv; ++j) {
      uint32_t a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
      m.triangles.push_back({a, b, c});
      m.triangles.push_back({a, c, d});
      m.face_labels.push_back(label);
      m.face_labels.push_back(label);
    }
  }
  AttributedMesh out{std::move(m), {}};
  out.palette.entries = {entry(0, "body", {230, 230, 230, 255}), entry(1, "band A", {38, 139, 210, 255}),
                         entry(2, "band B", {133, 153, 0, 255})};
  return out;
}

AttributedMesh dumbbell_with_ring(double ball, double bar, double half_length,
                                  double ring_half_width, int segments, int rings) {
  // Profile from the top pole to the bottom pole: top ball arc, bar, bottom ball arc.
  const double theta_join = kPi - std::asin(bar / ball);  // from the top pole of the top ball
  const double z_join = half_length + ball * std::cos(theta_join);
  const double arc = ball * theta_join, straight = 2 * z_join;
  const double total = 2 * arc + straight;
  std::vector<std::pair<double, double>> profile;
  for (int k = 0; k <= rings; ++k) {
    double s = total * k / rings;
    if (s <= arc) {
      double th = s / ball;
      profile.push_back({ball * std::sin(th), half_length + ball * std::cos(th)});
    } else if (s <= arc + straight) {
      profile.push_back({bar, z_join - (s - arc)});
    } else {
      double th = theta_join - (s - arc - straight) / ball;
      profile.push_back({ball * std::sin(th), -half_length - ball * std::cos(th)});
    }
  }
  profile.front().first = 0;
  profile.back().first = 0;
  TriMesh m = revolve(profile, segments);
  for (size_t f = 0; f < m.triangles.size(); ++f)
    m.face_labels[f] = std::fabs(centroid(m, f)[2]) < ring_half_width ? 1 : 0;
  AttributedMesh out{std::move(m), {}};
  out.palette.entries = {entry(0, "body", {230, 230, 230, 255}), entry(1, "ring", {203, 75, 22, 255})};
  return out;
}

AttributedMesh dumbbell_with_collar(double ball, double bar, double half_length, double collar,
                                    double collar_half_width, double key_degrees, int segments,
                                    double step) {
  const double w = collar_half_width;
  const double theta_join = kPi - std::asin(bar / ball);  // from the top pole of the top ball
  const double z_join = half_length + ball * std::cos(theta_join);
  // Profile (r, z) from the top pole down, piece by piece, about `step` apart.
  std::vector<std::pair<double, double>> profile{{0, half_length + ball}};
  auto line_to = [&](double r, double z) {
    const auto [r0, z0] = profile.back();
    const int n = std::max(1, static_cast<int>(std::ceil(std::hypot(r - r0, z - z0) / step)));
    for (int k = 1; k <= n; ++k)
      profile.push_back({r0 + (r - r0) * k / n, z0 + (z - z0) * k / n});
  };
  auto arc = [&](double centre_z, double th0, double th1) {  // polar angle from +z
    const int n = std::max(1, static_cast<int>(std::ceil(ball * std::fabs(th1 - th0) / step)));
    for (int k = 1; k <= n; ++k) {
      const double th = th0 + (th1 - th0) * k / n;
      profile.push_back({ball * std::sin(th), centre_z + ball * std::cos(th)});
    }
  };
  arc(half_length, 0, theta_join);
  line_to(bar, w);
  line_to(collar, w);
  line_to(collar, -w);
  line_to(bar, -w);
  line_to(bar, -z_join);
  arc(-half_length, kPi - theta_join, kPi);
  profile.back().first = 0;
  TriMesh m = revolve(profile, segments);
  // The collar's outer cylinder and both of its flanks (|z| <= w) are
  // painted, except a sector around +x (a key) that joins the two ends'
  // surfaces into one body region: the body is one part reaching through the
  // collar, and the ring wraps it on all but the key.
  const double eps = 1e-9 * (half_length + ball);
  for (size_t f = 0; f < m.triangles.size(); ++f) {
    const Vec3 c = centroid(m, f);
    const bool key = std::fabs(std::atan2(c[1], c[0])) < 0.5 * key_degrees * kPi / 180;
    m.face_labels[f] = std::fabs(c[2]) <= w + eps && !key ? 1 : 0;
  }
  AttributedMesh out{std::move(m), {}};
  out.palette.entries = {entry(0, "body", {230, 230, 230, 255}), entry(1, "ring", {203, 75, 22, 255})};
  return out;
}

}  // namespace volseg::fixtures
