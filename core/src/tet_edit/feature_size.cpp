#include "tet_edit/feature_size.h"

#include <algorithm>

namespace volseg::tet_edit {

int snap_end(const Vec3& a, const Vec3& b, double sa, double sb, const FeatureSize& f) {
  const double dx = b[0] - a[0], dy = b[1] - a[1], dz = b[2] - a[2];
  const double length = std::sqrt(dx * dx + dy * dy + dz * dz);
  const double reach = std::max(f.edge_rel * length, f.min_mm);  // ε along this edge
  const double lambda = sa / (sa - sb);                          // the cut point, from a
  const double from_a = lambda * length, from_b = (1 - lambda) * length;
  if (from_a >= reach && from_b >= reach) return -1;
  return from_a <= from_b ? 0 : 1;
}

}  // namespace volseg::tet_edit
