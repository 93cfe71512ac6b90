// The labelled tetrahedral mesh handed between pipeline stages.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "volseg/mesh.h"

namespace volseg {

inline constexpr uint32_t kNoLabel = 0xFFFFFFFFu;

// Local face f of a tet is opposite vertex f; its vertices in this order are
// counter-clockwise seen from outside the tet (for a positively oriented tet,
// i.e. det(v1-v0, v2-v0, v3-v0) > 0).
inline constexpr int kTetFace[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};

struct BoundaryFace {
  uint32_t tet = 0;         // tet owning the face
  uint8_t local = 0;        // local face index in that tet (kTetFace)
  uint32_t input_face = 0;  // index of the input triangle the face lies on
  uint32_t label = 0;       // that input triangle's label
};

// #V positions (the input's vertices come first, in input order),
// #T tets positively oriented, neighbours per local face (-1: boundary).
struct TetMesh {
  std::vector<Vec3> positions;
  std::vector<std::array<uint32_t, 4>> tets;
  std::vector<std::array<int32_t, 4>> neighbors;
  std::vector<uint32_t> tet_labels;      // kNoLabel where undetermined
  std::vector<BoundaryFace> boundary;    // every face on the outer surface

  size_t num_tets() const { return tets.size(); }
};

double tet_volume(const TetMesh& mesh, size_t tet);  // signed
double total_volume(const TetMesh& mesh);
// Recomputes neighbors from tets (faces shared by two tets).
void build_neighbors(TetMesh& mesh);

}  // namespace volseg
