// What the choice of TetGen's switches and size reads from the input surface
// (docs/method.md §3.1, "Size" and "-q or -Y"): volume, area, edge lengths,
// triangle shapes and the thinnest features, measured once per job.
#pragma once

#include <cstddef>
#include <vector>

#include "volseg/mesh.h"

namespace volseg::tetra {

struct SurfaceFeatures {
  double volume_mm3 = 0;
  double area_mm2 = 0;
  size_t faces = 0;
  double edge_median_mm = 0;   // over the faces' edges (each edge counted once per face)
  double edge_min_mm = 0;
  double edge_max_mm = 0;
  double min_angle_deg = 0;    // the smallest corner angle of any face
  size_t sliver_faces = 0;     // faces with a corner below kSliverAngleDeg
  double sliver_area_mm2 = 0;  // their area
  // Each face's longest edge and area, sorted by the edge, so that the area
  // of faces coarser than a given length is one binary search.
  std::vector<double> face_edge_sorted;
  std::vector<double> area_prefix;  // area of the faces before position i in that order
  double thin_mm = 0;  // an estimate of the thinnest wall: 4 V / S for a slab-like part
                       // (2 t for a plate of thickness t), the minimum of that and
                       // the median edge for a fine surface
};

constexpr double kSliverAngleDeg = 5;

SurfaceFeatures measure_surface(const TriMesh& surface);

// Fraction of the surface's area in faces whose longest edge exceeds length_mm.
double area_fraction_coarser_than(const SurfaceFeatures& f, double length_mm);

// Number of faces whose longest edge is at most length_mm.
size_t faces_finer_than(const SurfaceFeatures& f, double length_mm);

}  // namespace volseg::tetra
