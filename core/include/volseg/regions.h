// Surface regions (paper §3.2): the edge-connected patches of input faces
// with one label. Each region becomes one solid part, so two separate patches
// of one colour are two regions and two parts.
#pragma once

#include <cstdint>
#include <vector>

#include "volseg/mesh.h"
#include "volseg/result.h"

namespace volseg {

struct Region {
  uint32_t id = 0;              // index in Regions::regions
  uint32_t label = 0;           // the face label shared by all its faces
  std::vector<uint32_t> faces;  // input face indices, ascending
  double area = 0;              // total face area, mm²
  // Closed boundary cycles of input vertex indices (first vertex not repeated).
  // Each consecutive pair (a, b) is a directed edge of one of the region's
  // faces, so the region lies on the left of the loop seen from outside. Where
  // several loops pass through one vertex (the region touches itself there, or
  // two of its holes touch), each loop keeps following the same neighbouring
  // patch, so it matches that patch's own loop reversed.
  // Empty for a region covering a whole closed component.
  std::vector<std::vector<uint32_t>> loops;
};

struct Regions {
  std::vector<Region> regions;        // ordered by their smallest face index
  std::vector<uint32_t> face_region;  // #F region id of each input face
};

// mesh should have passed validate() (closed, manifold, oriented). Fails with
// kNoFaces on an empty mesh, kIndexOutOfRange / kParseError on inconsistent
// arrays and kNonManifoldEdge when a boundary loop cannot be chained.
Result<Regions> find_regions(const TriMesh& mesh);

}  // namespace volseg
