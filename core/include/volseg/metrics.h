// Surface quality measures used in report.json and the benchmarks.
#pragma once

#include <vector>

#include "volseg/mesh.h"

namespace volseg {

struct SurfaceMetrics {
  double area_mm2 = 0;
  // Mean |H| over the surface, ∫|H| dA / A, 1/mm: |H| at each interior
  // vertex from the cotangent Laplacian (|Δx| / 2, Δx = L x / A_v with A_v
  // the barycentric vertex area), averaged with the weights A_v, i.e.
  // Σ |L x|_v / 2 over Σ A_v. Area-weighted so that it is a mean over the
  // surface and not over its vertices: refining part of a surface without
  // changing its shape leaves it as it is (docs/method.md, "Interface
  // curvature"). 0 when there is no interior vertex. Vertices on the
  // surface's boundary (edges not used twice) are excluded.
  double mean_abs_curvature = 0;
  double interior_area_mm2 = 0;  // Σ A_v over the interior vertices: mean_abs_curvature's weight
  size_t interior_vertices = 0;
};

// triangles index into positions (which may hold many unused vertices).
SurfaceMetrics surface_metrics(const std::vector<Vec3>& positions, const std::vector<Tri>& triangles);

// Folds of an interface (issue 21): an interior edge folds when the normals
// of its two triangles differ by more than `fold_deg`. Fractions are
// area-weighted (an edge weighs the area of its two triangles); the rim is
// the edges with an end within `rim_mm` of the surface's boundary (the loop
// where the interface meets the outer surface), the rest is the interior.
struct FoldMetrics {
  double fold_fraction = 0;      // all interior edges
  double rim_fold_fraction = 0;  // edges near the boundary
  double interior_fold_fraction = 0;
  double flatness = 0;           // area / |vector area|: 1 for a flat disk, the ratio to a
                                 // spanning plane polygon of the same boundary
  double min_edge_mm = 0;        // shortest edge (0 without triangles)
};

FoldMetrics fold_metrics(const std::vector<Vec3>& positions, const std::vector<Tri>& triangles,
                         double fold_deg = 30, double rim_mm = 1);

// Mean |H| at a printer's scale (issue 21): the normal-cycle estimate of
// Cohen-Steiner and Morvan (2003) over balls of radius `radius_mm`, H(B) =
// Σ_e β_e |e ∩ B| / (2 π r²) with β_e the signed dihedral angle of interior
// edge e, centred on every triangle's centroid and averaged with the
// triangles' areas, 1/mm. Unlike the cotangent Laplacian it is bounded on
// needle triangles: a fold smaller than the ball (a dent of 1 µm, which no
// printer makes) cancels within it, while a tet staircase's steps at the
// ball's scale do not. A sphere of radius R gives about 1/R. Triangles must
// be consistently oriented; 0 without interior edges.
double mean_abs_curvature_at_scale(const std::vector<Vec3>& positions, const std::vector<Tri>& triangles,
                                   double radius_mm);

}  // namespace volseg
