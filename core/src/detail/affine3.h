// Internal: 3MF transforms as 3x4 affine maps (rows; column 3 is the translation).
#pragma once

#include <array>

namespace volseg::detail {

using Affine = std::array<std::array<double, 4>, 3>;

inline Affine identity_affine() { return {{{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}}}; }

inline Affine compose(const Affine& a, const Affine& b) {  // a ∘ b
  Affine c{};
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 4; ++k) {
      double s = 0;
      for (int j = 0; j < 3; ++j) s += a[r][j] * b[j][k];
      c[r][k] = s + (k == 3 ? a[r][3] : 0);
    }
  }
  return c;
}

inline double determinant(const Affine& a) {
  return a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
         a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
         a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
}

inline std::array<double, 3> apply(const Affine& t, double scale, const std::array<double, 3>& p) {
  std::array<double, 3> out{};
  for (int r = 0; r < 3; ++r)
    out[r] = scale * (t[r][0] * p[0] + t[r][1] * p[1] + t[r][2] * p[2] + t[r][3]);
  return out;
}

}  // namespace volseg::detail
