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
  // Faces that, with exactly one neighbour, make a flat patch of their own:
  // a planar quad split along a diagonal on a curved surface (a grid on a
  // torus or a body of revolution), whose diagonal TetGen keeps as a segment
  // between two coplanar facets (each input face is a facet of its own).
  // A large flat region (a cube's side) does not count.
  size_t split_quad_faces = 0;
};

constexpr double kSliverAngleDeg = 5;
// Two faces are coplanar when the sine of the angle between their normals is
// below this: rounding only (the torus fixture's split quads: about 1e-15; a
// remeshed smooth surface bends by 1e-2 across an edge).
constexpr double kCoplanarSine = 1e-9;

SurfaceFeatures measure_surface(const TriMesh& surface);

// Fraction of the surface's area in faces whose longest edge exceeds length_mm.
double area_fraction_coarser_than(const SurfaceFeatures& f, double length_mm);

// Number of faces whose longest edge is at most length_mm.
size_t faces_finer_than(const SurfaceFeatures& f, double length_mm);

}  // namespace volseg::tetra
