// Print-ready plates (docs/plate.md): every part turned into a printable
// orientation, resting on the bed (z min = 0), and the parts' footprints
// packed without overlap on one or more beds of a given size.
//
// Orientation: the part's largest planar interface face-down where it has one
// (interface faces within plane_angle_deg and plane_tol_mm of one plane, refitted, at least
// planar_min_fraction of the part's area, and the whole part on one side of
// that plane, so the part rests on it); else the down direction, among the
// part's convex hull facet normals and the six axes, with the least overhang
// area (faces steeper than overhang_angle_deg from the vertical, facing down,
// not on the bed). Then a turn about z makes the footprint's minimum-area
// bounding rectangle axis-aligned, its long side along x.
// Arrangement: those rectangles, gap_mm apart, on shelves (tallest first),
// a new plate when a bed is full; each plate's layout is centred on its bed.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "volseg/context.h"
#include "volseg/mesh.h"
#include "volseg/parts.h"
#include "volseg/result.h"

namespace volseg {

struct PlateOptions {
  double bed_x_mm = 250, bed_y_mm = 210;  // the bed, from (0, 0) to (bed_x, bed_y)
  double gap_mm = 5;                      // between footprints' bounding rectangles
  double planar_min_fraction = 0.05;      // a planar interface must have this × the part's area
  double plane_angle_deg = 5;             // faces this close to the plane's normal belong to it
  double plane_tol_mm = 0.05;             // and corners this close to it; also "on the bed"
  double overhang_angle_deg = 45;         // faces steeper than this from vertical, facing down
  int hull_directions = 64;               // largest hull facet directions tried (plus 6 axes)
  bool orient = true;                     // false: keep each part's orientation (only drop and arrange)
};

// One part's placement: placed = rotation · x + translation (millimetres).
struct PartPlacement {
  uint32_t part = 0;
  uint32_t plate = 0;                     // 0-based bed index
  std::array<double, 9> rotation{1, 0, 0, 0, 1, 0, 0, 0, 1};  // row-major 3×3, proper
  Vec3 translation{0, 0, 0};
  Vec3 down{0, 0, -1};                    // the part's own direction that now points down
  std::string criterion;                  // "planar_interface", "least_overhang" or "as_placed"
  double criterion_value = 0;             // planar interface area or overhang area, mm²
  double overhang_area_mm2 = 0;           // overhang area as placed on the bed
  double original_overhang_area_mm2 = 0;  // the same in the part's original orientation
  double footprint_x_mm = 0, footprint_y_mm = 0;  // bounding rectangle on the bed
  double height_mm = 0;
};

struct PlateLayout {
  std::vector<PartPlacement> parts;  // by part index
  uint32_t plates = 0;
  PlateOptions options;
  std::vector<std::string> files;  // by plate: the file export wrote (plate.3mf, plate-2.3mf, ...)
};

// Orients and arranges the parts. kInvalidOption for a bed or gap out of
// range and for a part whose footprint fits the bed in no turn (naming the
// part and both sizes). Checks ctx for cancellation.
// Each part's mesh and face_neighbor (interfaces: >= 0) are read; nothing else.
Result<PlateLayout> plan_plates(const PartSet& parts, const PlateOptions& options, Context& ctx);

// A point of a part moved by its placement.
Vec3 place_point(const PartPlacement& placement, const Vec3& x);
// A part's mesh moved by its placement.
TriMesh place_mesh(const PartPlacement& placement, TriMesh mesh);

// Overhang area of a mesh resting on its lowest point along `down` (unit):
// faces whose outward normal is within 90° − overhang_angle_deg of `down`,
// except those on the bed (every corner within bed_tol of the lowest point).
double overhang_area(const TriMesh& mesh, const Vec3& down, double overhang_angle_deg,
                     double bed_tol);

}  // namespace volseg
