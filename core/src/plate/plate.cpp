// plan_plates (plate.h): orient each part, turn its footprint, pack.
#include "volseg/plate.h"

#include <algorithm>
#include <cmath>

#include "detail/vec3_ops.h"
#include "plate/plate_steps.h"

namespace volseg {
namespace plate {

Mat3 multiply(const Mat3& a, const Mat3& b) {
  Mat3 r{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) r[3 * i + j] += a[3 * i + k] * b[3 * k + j];
  return r;
}

Vec3 apply(const Mat3& r, const Vec3& x) {
  return {r[0] * x[0] + r[1] * x[1] + r[2] * x[2], r[3] * x[0] + r[4] * x[1] + r[5] * x[2],
          r[6] * x[0] + r[7] * x[1] + r[8] * x[2]};
}

Mat3 rotation_taking_to_minus_z(const Vec3& down) {
  const Vec3 t{0, 0, -1};
  const Vec3 v = cross(down, t);
  const double c = dot(down, t);
  if (c > 1 - 1e-12) return {1, 0, 0, 0, 1, 0, 0, 0, 1};
  if (c < -1 + 1e-12) return {1, 0, 0, 0, -1, 0, 0, 0, -1};  // half a turn about x
  // Rodrigues: R = I + [v]x + [v]x² / (1 + c).
  const Mat3 vx{0, -v[2], v[1], v[2], 0, -v[0], -v[1], v[0], 0};
  const Mat3 vx2 = multiply(vx, vx);
  Mat3 r{1, 0, 0, 0, 1, 0, 0, 0, 1};
  for (int i = 0; i < 9; ++i) r[i] += vx[i] + vx2[i] / (1 + c);
  return r;
}

Mat3 rotation_about_z(double a) {
  const double c = std::cos(a), s = std::sin(a);
  return {c, -s, 0, s, c, 0, 0, 0, 1};
}

}  // namespace plate

namespace {

Status check_options(const PlateOptions& o) {
  auto positive = [](double v) { return v > 0 && std::isfinite(v); };
  if (!positive(o.bed_x_mm) || !positive(o.bed_y_mm))
    return make_error(ErrorCode::kInvalidOption, "plate: the bed size must be positive, got " +
                                                     std::to_string(o.bed_x_mm) + " x " +
                                                     std::to_string(o.bed_y_mm) + " mm");
  if (!(o.gap_mm >= 0) || !std::isfinite(o.gap_mm))
    return make_error(ErrorCode::kInvalidOption, "plate: the gap must be >= 0 mm");
  if (!(o.planar_min_fraction > 0 && o.planar_min_fraction <= 1) ||
      !(o.overhang_angle_deg > 0 && o.overhang_angle_deg < 90) ||
      !(o.plane_angle_deg >= 0 && o.plane_angle_deg < 90) || !(o.plane_tol_mm >= 0) ||
      !std::isfinite(o.plane_tol_mm))
    return make_error(ErrorCode::kInvalidOption, "plate: an orientation threshold is out of range");
  return {};
}

struct Extent {
  Vec3 min{INFINITY, INFINITY, INFINITY}, max{-INFINITY, -INFINITY, -INFINITY};
};
Extent extent(const TriMesh& m, const plate::Mat3& r) {
  Extent e;
  for (const Vec3& x : m.positions) {
    const Vec3 y = plate::apply(r, x);
    for (int k = 0; k < 3; ++k) e.min[k] = std::min(e.min[k], y[k]), e.max[k] = std::max(e.max[k], y[k]);
  }
  return e;
}

}  // namespace

Result<PlateLayout> plan_plates(const PartSet& set, const PlateOptions& o, Context& ctx) {
  if (auto st = check_options(o); !st) return st.error();
  PlateLayout layout;
  layout.options = o;
  std::vector<plate::Slot> slots;
  for (size_t i = 0; i < set.parts.size(); ++i) {
    if (auto st = ctx.check(); !st) return st.error();
    const Part& part = set.parts[i];
    const TriMesh& m = part.mesh;
    if (m.positions.empty() || part.face_neighbor.size() != m.triangles.size())
      return make_error(ErrorCode::kInvalidOption, "plate: part " + std::to_string(i) + " has no mesh");
    const double tol = o.plane_tol_mm;
    PartPlacement pl;
    pl.part = static_cast<uint32_t>(i);
    pl.original_overhang_area_mm2 = overhang_area(m, {0, 0, -1}, o.overhang_angle_deg, tol);
    plate::Orientation chosen{{0, 0, -1}, "as_placed", pl.original_overhang_area_mm2};
    if (o.orient) chosen = plate::choose_orientation(m, part.face_neighbor, o);
    pl.down = chosen.down;
    pl.criterion = chosen.criterion;
    pl.criterion_value = chosen.value;
    pl.overhang_area_mm2 = overhang_area(m, chosen.down, o.overhang_angle_deg, tol);
    plate::Mat3 r = plate::rotation_taking_to_minus_z(chosen.down);
    std::vector<Vec3> turned;
    turned.reserve(m.positions.size());
    for (const Vec3& x : m.positions) turned.push_back(plate::apply(r, x));
    pl.rotation = plate::multiply(plate::rotation_about_z(plate::footprint_turn(turned)), r);
    const Extent e = extent(m, pl.rotation);
    slots.push_back({e.max[0] - e.min[0], e.max[1] - e.min[1]});
    layout.parts.push_back(pl);
  }
  auto plates = plate::arrange(slots, o);
  if (!plates) return plates.error();
  layout.plates = plates.value();
  for (size_t i = 0; i < slots.size(); ++i) {
    PartPlacement& pl = layout.parts[i];
    if (slots[i].turned) pl.rotation = plate::multiply(plate::rotation_about_z(M_PI / 2), pl.rotation);
    const Extent e = extent(set.parts[i].mesh, pl.rotation);
    pl.plate = slots[i].plate;
    pl.translation = {slots[i].x - e.min[0], slots[i].y - e.min[1], -e.min[2]};
    pl.footprint_x_mm = e.max[0] - e.min[0];
    pl.footprint_y_mm = e.max[1] - e.min[1];
    pl.height_mm = e.max[2] - e.min[2];
  }
  return layout;
}

Vec3 place_point(const PartPlacement& pl, const Vec3& x) {
  return add(plate::apply(pl.rotation, x), pl.translation);
}

TriMesh place_mesh(const PartPlacement& pl, TriMesh mesh) {
  for (Vec3& x : mesh.positions) x = place_point(pl, x);
  return mesh;
}

}  // namespace volseg
