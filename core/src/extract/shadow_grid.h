// The faces of some parts as the collision test's rays see them (vertex_rays.cpp).
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

#include "extract/collision_internal.h"

namespace volseg::extract {

// The faces of some parts as rays along d (or -d) see them: each face's
// shadow box across d and the depth along d it reaches, grown by a margin
// and rounded outward to floats, in a uniform grid over the window where
// rays can meet them. Each cell lists, in face order, the faces whose box
// meets it. A ray can meet a face only if the face's box holds the ray's
// start, its depth reaches ahead of it and its shadow triangle (grown by the
// margin) holds the start, and then the face is listed in the start's cell:
// a conservative filter, and the exact test on what passes decides. A ray
// looks at one cell's list, where a walk down an AABB tree visited every
// box along its way; those boxes are aligned with the axes, not with d, and
// a ray that grazes the surface it starts on crosses many. Built for each
// test in two passes over the faces, which costs less than a tree and needs
// no cache. The shadow triangle is worked out when a face gets that far (a
// copy for every face made tests that cast few rays slower).
class ShadowGrid {
 public:
  // ahead: rays run along +d and can meet only faces reaching depth
  // z_limit or more; else along -d, faces reaching z_limit or less. window:
  // (lo e1, lo e2, hi e1, hi e2), where the rays start. `xyz` holds the
  // coordinates of every vertex of `parts` in `frame`; `parts` and `xyz`
  // must outlive the grid.
  // facing: only the faces a ray can enter through (kFront: `faces` -ray
  // within facing_tol), or only the others (kBack).
  ShadowGrid(const std::vector<const PartFaces*>& parts, const Frame& frame, const Projected& xyz,
             const double window[4], bool ahead, double z_limit, double margin, Facing facing,
             double facing_tol);

  // f(global corners) for each face the grid lists.
  template <class F>
  void each_face(F&& f) const {
    uint32_t slot = 0;
    for (const Face& face : faces_) {  // in ref order
      while (face.ref >= offset_[slot + 1]) ++slot;
      f((*parts_)[slot]->verts[face.ref - offset_[slot]]);
    }
  }

  // visit(slot, tri) for each face a ray from the point at coordinates c can
  // meet, in face order, until it returns true; whether one did.
  template <class Visit>
  bool visit(const double c[3], Visit&& v) const {
    if (faces_.empty()) return false;
    const size_t cell = bins_.cell_of(c);
    const Bins* bins = &bins_;
    size_t at = cell;
    if (sub_of_[cell] >= 0) {
      Sub& sub = *subs_[static_cast<size_t>(sub_of_[cell])];
      std::call_once(sub.once, [&] { fill_sub(sub.bins, cell); });
      bins = &sub.bins;
      at = sub.bins.cell_of(c);
    }
    const uint32_t* first = bins->items.data() + bins->start[at];
    const uint32_t* last = bins->items.data() + bins->start[at + 1];
    for (const uint32_t* it = first; it != last; ++it) {
      const Face& f = faces_[*it];
      if (ahead_ ? c[2] > f.z : c[2] < f.z) continue;
      if (c[0] < f.lo[0] || c[0] > f.hi[0] || c[1] < f.lo[1] || c[1] > f.hi[1]) continue;
      const uint32_t slot = slot_of(f.ref);
      {
        const Tri& t = (*parts_)[slot]->verts[f.ref - offset_[slot]];
        std::array<double, 6> q;
        for (int k = 0; k < 3; ++k) {
          const double* p = xyz_->of(t[k]);
          q[2 * k] = p[0], q[2 * k + 1] = p[1];
        }
        if (!in_shadow(q, c)) continue;
      }
      if (v(slot, f.ref - offset_[slot])) return true;
    }
    return false;
  }

 private:
  struct Face {
    float lo[2], hi[2];
    float z;       // the depth it reaches: its far end (rays along d) or its near end
    uint32_t ref;  // into the parts' faces, one after the other
  };
  // Whether the point (c[0], c[1]) can be in the face's shadow, the triangle
  // of its corners across d grown by the margin: against each edge whose
  // third corner lies clearly off its line, the point must not be more than
  // the margin beyond the line on the other side. The coordinates are within
  // 4e-16 × (the largest coordinate + the scene's extent) of the exact ones,
  // at most 1/2000 of the margin, so a face that fails cannot be met: an edge
  // shorter than 1/1000 of the face's longest (where that error, seen from
  // the far corner, would grow past the margin) does not count, nor does an
  // edge with its third corner within the margin of its line (a face seen
  // edge-on).
  bool in_shadow(const std::array<double, 6>& q, const double c[3]) const {
    double ex[3], ey[3], len[3], longest = 0;
    for (int j = 0; j < 3; ++j) {
      const int n = (j + 1) % 3;
      ex[j] = q[2 * n] - q[2 * j], ey[j] = q[2 * n + 1] - q[2 * j + 1];
      len[j] = std::sqrt(ex[j] * ex[j] + ey[j] * ey[j]);
      longest = std::max(longest, len[j]);
    }
    for (int j = 0; j < 3; ++j) {
      if (!(len[j] >= 1e-3 * longest) || !(len[j] > 0)) continue;
      const double ax = q[2 * j], ay = q[2 * j + 1];
      const int o = (j + 2) % 3;
      const double third = (ex[j] * (q[2 * o + 1] - ay) - ey[j] * (q[2 * o] - ax)) / len[j];
      if (!(std::fabs(third) > margin_)) continue;
      const double point = (ex[j] * (c[1] - ay) - ey[j] * (c[0] - ax)) / len[j];
      if ((third > 0 ? point : -point) < -margin_) return false;
    }
    return true;
  }
  // A uniform grid over a rectangle, each cell listing faces (indices into
  // faces_) whose box meets it. Cell indices are monotonic in the coordinate
  // (a rounded subtraction and product, then clamped), so a point in a
  // face's box is in one of the face's cells.
  struct Bins {
    double x0 = 0, y0 = 0, w = 0, h = 0;  // the rectangle
    double inv_x = 0, inv_y = 0;
    uint32_t nx = 1, ny = 1;
    std::vector<uint32_t> start, items;  // per cell: its range of items

    void shape(uint32_t cells_x, uint32_t cells_y) {
      nx = cells_x, ny = cells_y;
      inv_x = w > 0 ? nx / w : 0, inv_y = h > 0 ? ny / h : 0;
    }
    static uint32_t clamp_cell(double t, uint32_t n) {
      if (!(t > 0)) return 0;
      if (t >= n) return n - 1;
      return static_cast<uint32_t>(t);
    }
    size_t cell_of(const double c[3]) const {
      return size_t{clamp_cell((c[1] - y0) * inv_y, ny)} * nx + clamp_cell((c[0] - x0) * inv_x, nx);
    }
    std::array<uint32_t, 4> cells_of(const Face& f) const {
      return {clamp_cell((f.lo[0] - x0) * inv_x, nx), clamp_cell((f.hi[0] - x0) * inv_x, nx),
              clamp_cell((f.lo[1] - y0) * inv_y, ny), clamp_cell((f.hi[1] - y0) * inv_y, ny)};
    }
    // Lists faces[index(k)] for k < n in the cells their boxes meet, in that order.
    template <class Index>
    void fill(const std::vector<Face>& faces, size_t n, Index index) {
      start.assign(size_t{nx} * ny + 1, 0);
      for (size_t k = 0; k < n; ++k) {
        const auto [x_lo, x_hi, y_lo, y_hi] = cells_of(faces[index(k)]);
        for (uint32_t y = y_lo; y <= y_hi; ++y)
          for (uint32_t x = x_lo; x <= x_hi; ++x) ++start[size_t{y} * nx + x + 1];
      }
      for (size_t i = 1; i < start.size(); ++i) start[i] += start[i - 1];
      items.resize(start.back());
      std::vector<uint32_t> at(start.begin(), start.end() - 1);
      for (size_t k = 0; k < n; ++k) {
        const uint32_t i = index(k);
        const auto [x_lo, x_hi, y_lo, y_hi] = cells_of(faces[i]);
        for (uint32_t y = y_lo; y <= y_hi; ++y)
          for (uint32_t x = x_lo; x <= x_hi; ++x) items[at[size_t{y} * nx + x]++] = i;
      }
    }
  };

  // A crowded cell's own grid over the cell's extent.
  struct Sub {
    std::once_flag once;
    Bins bins;
  };
  static constexpr uint32_t kCrowded = 32;  // faces in a cell above which it gets its own grid

  // About four faces a sub-cell, up to 64 × 64.
  void fill_sub(Bins& sub, size_t cell) const;
  // The part slot of a face reference.
  uint32_t slot_of(uint32_t ref) const {
    return static_cast<uint32_t>(std::upper_bound(offset_.begin(), offset_.end(), ref) -
                                 offset_.begin() - 1);
  }
  // The construction's steps (shadow_grid.cpp): which faces can be met,
  // their boxes, the grid's shape.
  struct Reach;
  std::vector<uint32_t> meetable(const Reach& reach, Facing facing, double facing_tol) const;
  void make_boxes(const std::vector<uint32_t>& kept, const Reach& reach);
  void make_bins(const double window[4]);

  bool ahead_;
  Bins bins_;                    // over the window
  std::vector<int32_t> sub_of_;  // per cell of bins_: its Sub, or -1
  std::vector<std::unique_ptr<Sub>> subs_;  // filled on first use (call_once)
  std::vector<uint32_t> offset_;  // per part: its first face's ref
  std::vector<Face> faces_;       // those that can be met, in ref order
  const Projected* xyz_ = nullptr;
  const std::vector<const PartFaces*>* parts_ = nullptr;
  double margin_ = 0;
};

}  // namespace volseg::extract
