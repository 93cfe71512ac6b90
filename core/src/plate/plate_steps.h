// The steps of plan_plates (plate.h): orientation (orient.cpp) and packing
// (arrange.cpp); plate.cpp drives them. Internal header.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "volseg/mesh.h"
#include "volseg/plate.h"
#include "volseg/result.h"

namespace volseg::plate {

using Mat3 = std::array<double, 9>;  // row-major

Mat3 multiply(const Mat3& a, const Mat3& b);
Vec3 apply(const Mat3& r, const Vec3& x);
// The proper rotation taking unit `down` to (0, 0, -1) by the shortest turn.
Mat3 rotation_taking_to_minus_z(const Vec3& down);
// The turn about z by angle (radians).
Mat3 rotation_about_z(double angle);

struct Orientation {
  Vec3 down{0, 0, -1};  // the part's own direction to put down
  std::string criterion;
  double value = 0;     // planar area or overhang area, mm²
};
// The printable orientation of one part (plate.h).
Orientation choose_orientation(const TriMesh& mesh, const std::vector<int32_t>& face_neighbor,
                               const PlateOptions& options);

// The turn about z that makes the minimum-area bounding rectangle of the
// points' xy projection axis-aligned with its long side along x.
double footprint_turn(const std::vector<Vec3>& points);

// A footprint to place: its size and, out, its lower-left corner and plate.
struct Slot {
  double w = 0, h = 0;  // size (mm) as given
  bool turned = false;  // out: placed turned by 90° (w and h swapped)
  double x = 0, y = 0;  // out: lower-left corner on the bed
  uint32_t plate = 0;   // out
};
// Shelf packing of the slots on beds of the options' size, gap apart, each
// plate's layout centred on its bed. Returns the number of plates;
// kInvalidOption names a slot that fits no bed.
Result<uint32_t> arrange(std::vector<Slot>& slots, const PlateOptions& options);

}  // namespace volseg::plate
