// Setup's distances to the outer surface (Algorithm 1's F_o) of the movable
// surface vertices: one exact query per cell of min_thickness_mm, and from it
// (distance is 1-Lipschitz) a lower bound for the cell's other vertices,
// measured exactly only where that bound is below the minimum. The guards
// decide the same on a lower bound at or above the minimum as on the exact
// distance (thickness_ok), so this changes which queries run, not a result.
#include <algorithm>
#include <cmath>
#include <utility>

#include "smooth/smoother.h"

namespace volseg::smooth {
namespace {

// The cell of p: 21 bits per axis. Cells that wrap onto one key only share a
// seed, whose bound for the far vertices is then weak but still a bound.
uint64_t cell_key(const Vec3& p, double size) {
  uint64_t key = 0;
  for (int a = 0; a < 3; ++a) {
    const double c = std::floor(p[a] / size);
    const int64_t i = std::isfinite(c) && std::fabs(c) < 1e15 ? static_cast<int64_t>(c) : 0;
    key = (key << 21) | (static_cast<uint64_t>(i) & 0x1FFFFFu);
  }
  return key;
}

}  // namespace

void Smoother::initial_distances() {
  std::vector<std::pair<uint64_t, uint32_t>> cells;  // (cell, vertex), sorted: each cell's seed first
  for (uint32_t v = 0; v < pos_.size(); ++v)
    if (role_[v] == kFree || role_[v] == kJunctionCurve) cells.emplace_back(0, v);
  const double size = o_.min_thickness_mm;
  for_each(cells.size(), [&](size_t k) { cells[k].first = cell_key(pos_[cells[k].second], size); });
  std::sort(cells.begin(), cells.end());
  std::vector<uint32_t> seed(cells.size());  // index into cells of each entry's seed
  for (size_t k = 0; k < cells.size(); ++k)
    seed[k] = k > 0 && cells[k].first == cells[k - 1].first ? seed[k - 1] : static_cast<uint32_t>(k);
  for_each(cells.size(), [&](size_t k) {
    if (seed[k] == k) dist_[cells[k].second] = distance_(pos_[cells[k].second]);
  });
  for_each(cells.size(), [&](size_t k) {
    if (seed[k] == k) return;
    const uint32_t v = cells[k].second, s = cells[seed[k]].second;
    const double bound = dist_[s] - norm(sub(pos_[v], pos_[s]));
    if (bound >= o_.min_thickness_mm) {
      dist_[v] = bound;
      exact_[v] = 0;
    } else {
      dist_[v] = distance_(pos_[v]);
    }
  });
}

}  // namespace volseg::smooth
