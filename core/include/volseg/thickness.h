// Wall thickness of parts near their region boundaries (paper Fig. 20).
//
// For each part, contour lines are taken on its outer surface (the faces on the
// input surface) at geodesic distances k * spacing_mm (k = 1..contours) from
// the part's boundary loops (where its outer faces meet its interface faces).
// Each face a contour crosses gives one sample, at the midpoint of the
// contour's segment in that face. The thickness at a sample is the distance
// along the face's inward normal to the part's own surface (nearest crossing
// of the ray; the sample's face and faces the ray only grazes are ignored).
// measure_thickness casts the same ray against the input surface (the outer
// faces of all parts) too: where that is shorter than the minimum, the model
// itself is too thin there, and the sample is thin_input.
//
// Geodesic distances: a fast-marching style update on the outer faces
// (planar wavefront through each triangle, Dijkstra edge updates where the
// wavefront's foot falls outside the triangle); exact for straight loops on flat
// faces, an overestimate bounded by the edge-path length elsewhere.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include "volseg/context.h"
#include "volseg/mesh.h"
#include "volseg/parts.h"
#include "volseg/result.h"

namespace volseg {

struct ThicknessOptions {
  double spacing_mm = 1.0;        // s: contour k lies at geodesic distance k * s from the loops
  uint32_t contours = 5;          // K: number of contour lines (>= 1)
  double min_thickness_mm = 1.0;  // threshold for ThicknessStats::fraction_ok
};

struct ThicknessSample {
  Vec3 position{0, 0, 0};  // on an outer face of the part
  Vec3 inward{0, 0, 0};    // unit ray direction: the face's inward normal
  uint32_t face = 0;       // part-local face index the sample lies on
  uint32_t contour = 0;    // k
  double distance_mm = 0;  // geodesic distance from the boundary loops (k * spacing)
  double thickness_mm = 0; // ray length to the part's surface; +inf if the ray hit nothing
  // The same ray's length to the input surface (all parts' outer faces): the
  // most any partition could give the wall there. Set by measure_thickness;
  // +inf from part_thickness alone, or when the ray left the input nowhere.
  double input_mm = std::numeric_limits<double>::infinity();
};

struct ThicknessStats {
  uint32_t part = 0;                     // Part::index
  std::vector<ThicknessSample> samples;  // by contour, then by face
  size_t misses = 0;                     // samples whose ray hit nothing (left out of the stats)
  double min_mm = 0, median_mm = 0;      // over the samples that hit (0 when none)
  double fraction_ok = 0;                // of those, the fraction with thickness >= min_thickness_mm
  // Samples that hit where the input itself is thinner than min_thickness_mm
  // (input_mm below it): thin whatever the partition does, the wall thinner
  // than the minimum because the model is (measure_thickness only).
  size_t thin_input = 0;
  // fraction_ok over the samples that are not thin_input: the share of the
  // attainable samples the partition met (1 when none is attainable).
  double fraction_ok_attainable = 1;
};

// One part: its mesh as stored in the Part (local positions). A part without
// outer faces or without loops has no samples.
Result<ThicknessStats> part_thickness(const Part& part, const ThicknessOptions& options,
                                      Context& ctx);

// Every part of the set, in part order, each sample also measured against the
// input surface (input_mm, thin_input, fraction_ok_attainable).
Result<std::vector<ThicknessStats>> measure_thickness(const PartSet& parts,
                                                      const ThicknessOptions& options,
                                                      Context& ctx);

}  // namespace volseg
