#include "tet_edit/multilabel_split.h"

#include <array>
#include <cmath>
#include <optional>
#include <string>
#include <utility>

#include "detail/huge_pages.h"
#include "tet_edit/edge_bisection.h"

namespace volseg::tet_edit {

Result<MultilabelSplit> split_multilabel(TetMesh& mesh, const std::vector<uint32_t>& face_labels, Context& ctx,
                                         int max_rounds) {
  MultilabelSplit result;
  std::vector<std::array<int32_t, 4>> bface;
  detail::reserve_huge(bface, mesh.tets.capacity());
  std::vector<EdgeCut> edges;
  // One splitter for all rounds: its tets around each vertex are built once,
  // not once per round (each round as bisect_edges; finish() writes the
  // boundary records the next round reads).
  std::optional<EdgeSplitter> splitter;
  for (int round = 0;; ++round) {
    if (Status c = ctx.check(); !c.ok()) return c.error();
    bface.assign(mesh.tets.size(), {-1, -1, -1, -1});  // input face per local face
    for (const BoundaryFace& b : mesh.boundary) bface[b.tet][b.local] = static_cast<int32_t>(b.input_face);
    // Per offending tet, the first pair of local faces with different labels:
    // the edge between the vertices opposite them.
    edges.clear();
    uint32_t first = 0;
    for (uint32_t t = 0; t < mesh.tets.size(); ++t) {
      bool found = false;
      for (int i = 0; i < 4 && !found; ++i) {
        if (bface[t][i] < 0) continue;
        for (int j = i + 1; j < 4 && !found; ++j) {
          if (bface[t][j] < 0 || face_labels[bface[t][i]] == face_labels[bface[t][j]]) continue;
          if (edges.empty()) first = t;
          edges.push_back({mesh.tets[t][i], mesh.tets[t][j], 0.5});
          found = true;
        }
      }
    }
    if (edges.empty()) break;
    if (round == max_rounds)
      return make_error(ErrorCode::kInternal, std::to_string(edges.size()) +
                                                  " tets still have differently labelled boundary faces after " +
                                                  std::to_string(round) + " split rounds, first: tet " +
                                                  std::to_string(first));
    ++result.rounds;
    if (!splitter) splitter.emplace(mesh);
    result.edges += splitter->split(edges);
    splitter->finish();
    ctx.progress("split", 1 - std::pow(0.5, round + 1));
  }
  ctx.progress("split", 1);
  return result;
}

}  // namespace volseg::tet_edit
