// Packing footprints on beds (plate.h): shelves, tallest first, first fit
// over the plates opened so far; each plate's layout centred on its bed.
#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include "plate/plate_steps.h"

namespace volseg::plate {
namespace {

struct Bed {
  double shelf_y = 0, shelf_h = 0, cursor_x = 0;
  bool empty = true;
};

std::string mm(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", v);
  return buf;
}

// Places a w × h rectangle on the bed's current shelf or a new one above it.
bool place_on(Bed& bed, double w, double h, const PlateOptions& o, double& x, double& y) {
  if (bed.empty) {
    x = 0, y = 0;
    bed = {0, h, w + o.gap_mm, false};
    return true;
  }
  if (bed.cursor_x + w <= o.bed_x_mm && bed.shelf_y + h <= o.bed_y_mm) {
    x = bed.cursor_x, y = bed.shelf_y;
    bed.cursor_x += w + o.gap_mm;
    bed.shelf_h = std::max(bed.shelf_h, h);
    return true;
  }
  const double above = bed.shelf_y + bed.shelf_h + o.gap_mm;
  if (w > o.bed_x_mm || above + h > o.bed_y_mm) return false;
  x = 0, y = above;
  bed = {above, h, w + o.gap_mm, false};
  return true;
}

}  // namespace

Result<uint32_t> arrange(std::vector<Slot>& slots, const PlateOptions& o) {
  for (size_t i = 0; i < slots.size(); ++i) {
    Slot& s = slots[i];
    const bool fits = s.w <= o.bed_x_mm && s.h <= o.bed_y_mm;
    const bool fits_turned = s.h <= o.bed_x_mm && s.w <= o.bed_y_mm;
    if (!fits && !fits_turned)
      return make_error(ErrorCode::kInvalidOption,
                        "plate: part " + std::to_string(i) + " needs " + mm(s.w) + " x " + mm(s.h) +
                            " mm on the bed, which is " + mm(o.bed_x_mm) + " x " + mm(o.bed_y_mm) +
                            " mm (--bed-size)");
    s.turned = !fits;
  }
  auto size_of = [&](const Slot& s) {
    return s.turned ? std::pair{s.h, s.w} : std::pair{s.w, s.h};
  };
  std::vector<size_t> order(slots.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return size_of(slots[a]).second > size_of(slots[b]).second;
  });
  std::vector<Bed> beds;
  for (size_t i : order) {
    const auto [w, h] = size_of(slots[i]);
    Slot& s = slots[i];
    bool placed = false;
    for (uint32_t p = 0; p < beds.size() && !placed; ++p)
      if (place_on(beds[p], w, h, o, s.x, s.y)) s.plate = p, placed = true;
    if (!placed) {
      beds.emplace_back();
      s.plate = static_cast<uint32_t>(beds.size() - 1);
      place_on(beds.back(), w, h, o, s.x, s.y);
    }
  }
  for (uint32_t p = 0; p < beds.size(); ++p) {  // centre each plate's layout
    double x1 = 0, y1 = 0;
    for (const Slot& s : slots)
      if (s.plate == p) {
        const auto [w, h] = size_of(s);
        x1 = std::max(x1, s.x + w), y1 = std::max(y1, s.y + h);
      }
    const double dx = (o.bed_x_mm - x1) / 2, dy = (o.bed_y_mm - y1) / 2;
    for (Slot& s : slots)
      if (s.plate == p) s.x += dx, s.y += dy;
  }
  return static_cast<uint32_t>(beds.size());
}

}  // namespace volseg::plate
