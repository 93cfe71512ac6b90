// The cells around one tet vertex and whether each part's boundary is a disk
// there (the manifold test of the cleanup), and the edges whose bisection
// splits a stuck vertex's star off the surface.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "partition/topology.h"

namespace volseg::detail {

// The cells around one vertex: its tets, plus one virtual "outside" cell
// adjacent to the tets' boundary faces through the vertex. Two cells are
// adjacent when they share a face containing the vertex.
struct VertexStar {
  std::vector<uint32_t> tets;                // star tets, ascending
  std::vector<std::array<int32_t, 3>> adj;   // per tet: the cells across its 3 faces through v
  std::vector<int32_t> outside_adj;          // tets adjacent to the outside cell
  bool has_outside = false;                  // the outside cell is index tets.size()
  uint32_t num_cells() const { return static_cast<uint32_t>(tets.size()) + (has_outside ? 1 : 0); }
};
void build_vertex_star(const TetMesh& mesh, const TetTopology& topo, uint32_t v, VertexStar& star);

// First region whose cells, or whose complement's cells, are not face-connected
// in the star of v (the part's boundary is then not a disk at v); kNoRegion if
// none. `cell_region` is scratch.
uint32_t star_violation(const VertexStar& star, const std::vector<uint32_t>& tet_region,
                        std::vector<uint32_t>& cell_region);

struct StarScratch {
  std::vector<uint32_t> cell_region;
  std::vector<int32_t> comp, stack, parent;
};

template <class F>
void for_cell_neighbors(const VertexStar& s, int32_t i, F&& f) {
  const int32_t n = static_cast<int32_t>(s.tets.size());
  if (i < n) {
    for (int32_t j : s.adj[i])
      if (j >= 0) f(j);
  } else {
    for (int32_t j : s.outside_adj) f(j);
  }
}

// Components of the cells in region r (n_in) and of the cells not in r (n_out).
void classify(const VertexStar& s, const std::vector<uint32_t>& cell_region, uint32_t r, std::vector<int32_t>& comp,
              std::vector<int32_t>& stack, int& n_in, int& n_out);
// cell_region[i] = region of star cell i (kOutside for the outside cell).
void fill_cell_regions(const VertexStar& s, const std::vector<uint32_t>& tet_region, std::vector<uint32_t>& cell_region);
// star_violation on filled cell regions.
uint32_t violation_in(const VertexStar& s, const std::vector<uint32_t>& cell_region, std::vector<int32_t>& comp,
                      std::vector<int32_t>& stack);

// Vertices where some part's boundary is not a disk, ascending.
std::vector<uint32_t> violating_vertices(const TetMesh& mesh, const TetTopology& topo,
                                         const std::vector<uint32_t>& tet_region);

// "vertex 12 at (x, y, z), interior, region 3's part; forced regions 1, 3 in its star".
std::string describe_vertex(const TetMesh& mesh, const TetTopology& topo, uint32_t v, uint32_t region);

// The edges whose bisection leaves the star of v touching the surface only
// where v itself does: every edge from v to a surface vertex that is not a
// surface edge, and, for v on the surface, every edge of v's link from a
// vertex off the surface to one on it. The tets around v then carry only the
// contacts of v's own surface neighbourhood, and their forced cells no
// longer meet across v's link (see docs/method-partition.md).
void star_split_edges(const TetMesh& mesh, const TetTopology& topo, uint32_t v,
                      std::vector<std::pair<uint32_t, uint32_t>>& out);

}  // namespace volseg::detail
