// Tet-mesh editing layer: stage 1's split of boundary tets whose boundary
// faces carry different labels (paper Fig. 4), by conforming edge bisection.
#pragma once

#include <cstdint>
#include <vector>

#include "volseg/context.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"

namespace volseg::tet_edit {

struct MultilabelSplit {
  uint64_t rounds = 0;  // rounds of bisections (each as one bisect_edges call)
  uint64_t edges = 0;   // edges bisected
};

// A tet whose boundary faces carry different labels would put a sawtooth on
// the label boundary. Its two faces a, b share an edge; the opposite edge
// (v_a, v_b) is bisected at its midpoint, together with every tet around it,
// so faces a and b end up in different tets; repeated until no tet is left.
// face_labels: the label of each input face (BoundaryFace::input_face).
// Fails with kInternal after `max_rounds` rounds, kCancelled/kDeadlineExceeded.
Result<MultilabelSplit> split_multilabel(TetMesh& mesh, const std::vector<uint32_t>& face_labels, Context& ctx,
                                         int max_rounds = 64);

}  // namespace volseg::tet_edit
