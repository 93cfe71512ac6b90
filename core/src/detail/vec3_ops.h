// Vec3 (std::array<double, 3>) arithmetic shared by the core's sources. In
// namespace volseg itself, so the sources use it unqualified; an internal
// header only (not installed).
#pragma once

#include <cmath>

#include "volseg/mesh.h"

namespace volseg {

inline Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
inline Vec3 add(const Vec3& a, const Vec3& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
inline Vec3 scale(const Vec3& a, double s) { return {a[0] * s, a[1] * s, a[2] * s}; }
inline double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
inline double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }
// To unit length in place; false (a unchanged) for a zero or non-finite vector.
inline bool normalize(Vec3& a) {
  const double l = norm(a);
  if (!(l > 1e-300) || !std::isfinite(l)) return false;
  a = scale(a, 1 / l);
  return true;
}

}  // namespace volseg
