// Surface quality measures used in report.json and the benchmarks.
#pragma once

#include <vector>

#include "volseg/mesh.h"

namespace volseg {

struct SurfaceMetrics {
  double area_mm2 = 0;
  // Mean over interior vertices of |H|, H from the cotangent Laplacian
  // (|Δx| / 2 with the barycentric vertex area); 1/mm. 0 when there is no
  // interior vertex. Vertices on the surface's boundary are excluded.
  double mean_abs_curvature = 0;
  size_t interior_vertices = 0;
};

// triangles index into positions (which may hold many unused vertices).
SurfaceMetrics surface_metrics(const std::vector<Vec3>& positions, const std::vector<Tri>& triangles);

}  // namespace volseg
