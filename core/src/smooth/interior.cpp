// SmoothOptions::relax_interior: a plain Laplacian of the tet vertices off
// every part surface between iterations, to spread the tets the interfaces squeezed.
#include <algorithm>
#include <utility>

#include "smooth/smoother.h"

namespace volseg::smooth {

void Smoother::build_interior() {
  const size_t n = pos_.size();
  std::vector<uint32_t> index(n, kNone);
  for (uint32_t v = 0; v < n; ++v)
    if (role_[v] == kInterior) index[v] = static_cast<uint32_t>(interior_.size()), interior_.push_back(v);
  std::vector<std::pair<uint32_t, uint32_t>> e;
  for (const auto& q : tets_.tets)
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b)
        if (a != b && index[q[a]] != kNone) e.emplace_back(index[q[a]], q[b]);
  std::sort(e.begin(), e.end());
  e.erase(std::unique(e.begin(), e.end()), e.end());
  in_off_.assign(interior_.size() + 1, 0);
  for (const auto& [u, v] : e) in_off_[u + 1]++;
  for (size_t v = 0; v < interior_.size(); ++v) in_off_[v + 1] += in_off_[v];
  in_adj_.resize(e.size());
  for (size_t k = 0; k < e.size(); ++k) in_adj_[k] = e[k].second;
  stats_.interior_vertices = interior_.size();
}

std::vector<Move> Smoother::interior_moves() const {
  // Plain Laplacian of the tet vertices off every part surface: spreads the
  // tets the interface squeezed, so the next iteration has room to move.
  std::vector<Move> out;
  for (size_t k = 0; k < interior_.size(); ++k) {
    const uint32_t v = interior_[k];
    const uint32_t b = in_off_[k], e = in_off_[k + 1];
    if (b == e) continue;
    Vec3 c{0, 0, 0};
    for (uint32_t j = b; j < e; ++j) c = add(c, pos_[in_adj_[j]]);
    const Vec3 to = add(pos_[v], scale(sub(scale(c, 1.0 / (e - b)), pos_[v]), 0.5));
    if (to != pos_[v]) out.push_back({v, to});
  }
  return out;
}

}  // namespace volseg::smooth
