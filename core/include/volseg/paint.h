// Deterministic painters: label an unlabelled mesh (real models for tests and
// benchmarks carry no colours). Same input and options, same labels.
#pragma once

#include <cstdint>

#include "volseg/mesh.h"

namespace volseg {

enum class PaintMethod {
  kGeodesic,     // k patches grown from farthest-point seeds over the face graph
  kHeightBands,  // k bands of equal face count along an axis
};

struct PaintOptions {
  PaintMethod method = PaintMethod::kGeodesic;
  uint32_t labels = 4;  // number of labels (>= 1)
  int axis = 2;         // kHeightBands: 0 = x, 1 = y, 2 = z
};

// Geodesic: the first seed is the face with the highest centroid z (lowest
// index on ties); each next seed is the face farthest (Dijkstra over
// centroid-to-centroid distances across shared edges) from all earlier seeds;
// every face takes the label of its nearest seed, so each label is one
// edge-connected patch per connected component. Labels 0..k-1, palette
// "patch i" with default colours.
AttributedMesh paint(TriMesh mesh, const PaintOptions& options = {});

}  // namespace volseg
