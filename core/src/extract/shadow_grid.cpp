// The shadow grids of the collision test's rays (shadow_grid.h).
#include "extract/shadow_grid.h"

#include <cmath>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace volseg::extract {
namespace {

float float_down(double v) {
  const float f = static_cast<float>(v);
  return static_cast<double>(f) > v ? std::nextafter(f, -std::numeric_limits<float>::infinity()) : f;
}
float float_up(double v) {
  const float f = static_cast<float>(v);
  return static_cast<double>(f) < v ? std::nextafter(f, std::numeric_limits<float>::infinity()) : f;
}

}  // namespace

// Where the rays start and which way they look, and a face's box as they see it.
struct ShadowGrid::Reach {
  const Frame& frame;
  const Projected& xyz;
  const double* window;
  bool ahead;
  double z_limit;
  double margin;
  // The corners across d and the box grown by the margin (lo, hi: e1, e2, d).
  void project(const Tri& t, double lo[3], double hi[3]) const {
    for (int k = 0; k < 3; ++k) {
      const double* c = xyz.of(t[k]);
      for (int a = 0; a < 3; ++a) {
        lo[a] = k == 0 ? c[a] : std::min(lo[a], c[a]);
        hi[a] = k == 0 ? c[a] : std::max(hi[a], c[a]);
      }
    }
    for (int a = 0; a < 3; ++a) lo[a] -= margin, hi[a] += margin;
  }
  // Whether a face's box (lo, hi) can hold a ray's start and reach its depth.
  bool can_meet(const double lo[3], const double hi[3]) const {
    return !(hi[0] < window[0] || lo[0] > window[2] || hi[1] < window[1] || lo[1] > window[3] ||
             (ahead ? hi[2] < z_limit : lo[2] > z_limit));
  }
};

ShadowGrid::ShadowGrid(const std::vector<const PartFaces*>& parts, const Frame& frame,
                       const Projected& xyz, const double window[4], bool ahead, double z_limit,
                       double margin, Facing facing, double facing_tol)
    : ahead_(ahead) {
  offset_.push_back(0);
  for (const PartFaces* pf : parts)
    offset_.push_back(offset_.back() + static_cast<uint32_t>(pf->verts.size()));
  margin_ = margin;
  xyz_ = &xyz;
  parts_ = &parts;
  const Reach reach{frame, xyz, window, ahead, z_limit, margin};
  const std::vector<uint32_t> kept = meetable(reach, facing, facing_tol);
  if (kept.empty()) return;
  make_boxes(kept, reach);
  make_bins(window);
}

// Which faces can be met at all (a pass over every face; make_boxes then
// passes over the kept ones). The pass asks the facing first, then the
// face's ball, and only then its corners: a ball's projection holds the
// corners' (whose rounding is far below the margin), so a box grown from it
// by one more margin holds the face's box, and a face whose ball's box
// misses cannot be met.
std::vector<uint32_t> ShadowGrid::meetable(const Reach& reach, Facing facing,
                                           double facing_tol) const {
  const Vec3& d = reach.frame.d;
  const Vec3 against = reach.ahead ? Vec3{-d[0], -d[1], -d[2]} : d;  // -ray
  const std::vector<const PartFaces*>& parts = *parts_;
  const uint32_t n_all = offset_.back();
  const double margin = reach.margin;
  std::vector<char> keep(n_all, 0);
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, n_all, 4096), [&](const tbb::blocked_range<uint32_t>& r) {
    uint32_t slot = slot_of(r.begin());
    for (uint32_t ref = r.begin(); ref != r.end(); ++ref) {
      while (ref >= offset_[slot + 1]) ++slot;
      const PartFaces& pf = *parts[slot];
      const uint32_t i = ref - offset_[slot];
      if (faces(pf.normals[pf.face[i]], against, facing_tol) != (facing == Facing::kFront)) continue;
      const PartFaces::Ball& ball = pf.balls[i];
      double lo[3], hi[3];
      reach.frame.of(ball.c, lo);
      for (int a = 0; a < 3; ++a) hi[a] = lo[a] + ball.r + 2 * margin, lo[a] -= ball.r + 2 * margin;
      if (!reach.can_meet(lo, hi)) continue;
      reach.project(pf.verts[i], lo, hi);
      keep[ref] = reach.can_meet(lo, hi);
    }
  });
  std::vector<uint32_t> kept;
  for (uint32_t ref = 0; ref < n_all; ++ref)
    if (keep[ref]) kept.push_back(ref);
  return kept;
}

void ShadowGrid::make_boxes(const std::vector<uint32_t>& kept, const Reach& reach) {
  const std::vector<const PartFaces*>& parts = *parts_;
  faces_.resize(kept.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, kept.size(), 4096), [&](const tbb::blocked_range<size_t>& r) {
    uint32_t slot = slot_of(kept[r.begin()]);
    for (size_t i = r.begin(); i != r.end(); ++i) {
      while (kept[i] >= offset_[slot + 1]) ++slot;
      double lo[3], hi[3];
      reach.project(parts[slot]->verts[kept[i] - offset_[slot]], lo, hi);
      faces_[i] = Face{{float_down(lo[0]), float_down(lo[1])},
                       {float_up(hi[0]), float_up(hi[1])},
                       reach.ahead ? float_up(hi[2]) : float_down(lo[2]),
                       kept[i]};
    }
  });
}

void ShadowGrid::make_bins(const double window[4]) {
  // About one cell per face over the window, fewer when big faces would
  // be listed in too many cells.
  bins_.x0 = window[0], bins_.y0 = window[1];
  bins_.w = std::max(0.0, window[2] - window[0]), bins_.h = std::max(0.0, window[3] - window[1]);
  const double wx = bins_.w, wy = bins_.h;
  const auto n = static_cast<double>(faces_.size());
  const double h = wx * wy > 0 ? std::sqrt(wx * wy / n) : std::max(wx, wy) / n;
  constexpr double kMaxSide = 4096;
  auto side = [&](double w) { return h > 0 && w > 0 ? std::clamp(std::ceil(w / h), 1.0, kMaxSide) : 1.0; };
  bins_.shape(static_cast<uint32_t>(side(wx)), static_cast<uint32_t>(side(wy)));
  for (;;) {
    size_t items = 0;
    for (const Face& f : faces_) {
      const auto [x_lo, x_hi, y_lo, y_hi] = bins_.cells_of(f);
      items += size_t{x_hi - x_lo + 1} * (y_hi - y_lo + 1);
    }
    if (items <= 16 * faces_.size() + 4096 || (bins_.nx == 1 && bins_.ny == 1)) break;
    bins_.shape(std::max(1u, bins_.nx / 2), std::max(1u, bins_.ny / 2));
  }
  bins_.fill(faces_, faces_.size(), [](size_t k) { return static_cast<uint32_t>(k); });
  // Faces are not spread evenly: fine interfaces pile many small faces
  // into a cell sized for the average. A crowded cell gets a grid of its
  // own over its extent, made when a ray first reads the cell (a test that
  // gives up after a few hits reads few cells). Faces stacked along d at
  // one place stay together in any grid; the depth and shadow tests sort those.
  sub_of_.assign(size_t{bins_.nx} * bins_.ny, -1);
  for (size_t cell = 0; cell < sub_of_.size(); ++cell)
    if (bins_.start[cell + 1] - bins_.start[cell] > kCrowded) {
      sub_of_[cell] = static_cast<int32_t>(subs_.size());
      subs_.push_back(std::make_unique<Sub>());
    }
}

void ShadowGrid::fill_sub(Bins& sub, size_t cell) const {
  const uint32_t b = bins_.start[cell], e = bins_.start[cell + 1];
  const auto side = static_cast<uint32_t>(std::clamp(std::ceil(std::sqrt((e - b) / 4.0)), 2.0, 64.0));
  sub.w = bins_.w / bins_.nx, sub.h = bins_.h / bins_.ny;
  sub.x0 = bins_.x0 + static_cast<double>(cell % bins_.nx) * sub.w;
  sub.y0 = bins_.y0 + static_cast<double>(cell / bins_.nx) * sub.h;
  sub.shape(sub.w > 0 ? side : 1, sub.h > 0 ? side : 1);
  sub.fill(faces_, e - b, [&](size_t k) { return bins_.items[b + k]; });
}

}  // namespace volseg::extract
