// Tet-mesh editing layer: conforming edge bisection. Every tet around the
// edge is split at the same new point, so neighbours stay conforming, every
// child stays positive (a corner moves to a point strictly inside its edge)
// and boundary faces through the edge are halved on their own input face.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <span>
#include <utility>
#include <vector>

#include "volseg/tet_mesh.h"

namespace volseg::tet_edit {

// A cut of edge (p, q) at p + t (q - p), 0 < t < 1.
struct EdgeCut {
  uint32_t p = 0, q = 0;
  double t = 0.5;
};

// Rounds of conforming edge splits on one mesh, each with split_edges'
// semantics, keeping what split_edges builds per call (the tets around each
// vertex, the boundary record of each tet face) from round to round, so a
// round costs the tets it splits, not a pass over the mesh (issue 21: the
// level-set cut makes 10-20 rounds). The mesh's tets, positions and
// neighbours are updated by every round; its boundary records and tet labels
// only by finish() (the destructor calls it), which writes them as
// split_edges would have after the last round.
class EdgeSplitter {
 public:
  // tet_region, if given, grows with the mesh (children take their parent's).
  explicit EdgeSplitter(TetMesh& mesh, std::vector<uint32_t>* tet_region = nullptr);
  ~EdgeSplitter() { finish(); }
  EdgeSplitter(const EdgeSplitter&) = delete;
  EdgeSplitter& operator=(const EdgeSplitter&) = delete;

  // One round: as split_edges (edges whose tets this round already changed
  // are skipped, as are edges no longer in the mesh; the new vertex of the
  // k-th edge done is appended k-th, `done` receives the edges done).
  size_t split(const std::vector<EdgeCut>& cuts, std::vector<EdgeCut>* done = nullptr);
  // The tets holding both p and q now, ascending (empty if (p, q) is no edge).
  void tets_of_edge(uint32_t p, uint32_t q, std::vector<uint32_t>& out) const;
  // Writes the boundary records and tet labels (once, if any round split).
  void finish();

 private:
  // The tets at each vertex, ascending: one list per vertex in one shared
  // pool (a list that outgrows its room moves to the pool's end), not one
  // allocation per vertex.
  class TetsAround {
   public:
    void build(const std::vector<std::array<uint32_t, 4>>& tets, size_t num_vertices);
    size_t vertices() const { return size_.size(); }
    std::span<const uint32_t> of(uint32_t v) const { return {pool_.data() + begin_[v], size_[v]}; }
    void push_back(uint32_t v, uint32_t t);
    void erase(uint32_t v, uint32_t t);  // t must be in v's list
    void add_vertex(std::span<const uint32_t> first, uint32_t children_from, uint32_t children);

   private:
    uint32_t* grow(uint32_t v, size_t room);  // moves v's list to room at the pool's end
    std::vector<uint32_t> pool_;
    std::vector<size_t> begin_;
    std::vector<uint32_t> size_, room_;
  };

  struct Round;  // one call of split(): the tets it split, as they were, and its new vertices
  void reserve_round(const std::vector<EdgeCut>& cuts);
  bool collect_ring(const EdgeCut& cut, Round& r) const;
  void split_ring(const EdgeCut& cut, Round& r);
  void link_children(uint32_t p, const Round& r);
  void end_round(Round& r);

  TetMesh& m_;
  std::vector<uint32_t>* reg_;
  std::vector<std::array<int32_t, 4>> bface_;  // boundary record per local face
  std::vector<BoundaryFace> records_;
  TetsAround around_;
  std::vector<int32_t> original_of_;           // per tet: its place in a round's copies of the tets it split, or -1
  bool changed_ = false;
};

// Conforming split of each edge at its cut point with every tet around it
// (the child keeping q replaces the tet, the one keeping p is appended): each
// child keeps the parent's orientation and the fraction t or 1 - t of its
// volume. The new vertex of the k-th edge done is appended k-th, and `done`,
// if given, receives the edges done in that order. Otherwise as bisect_edges.
size_t split_edges(TetMesh& mesh, const std::vector<EdgeCut>& cuts, std::vector<uint32_t>* tet_region = nullptr,
                   std::vector<EdgeCut>* done = nullptr);

// Conforming bisection of each edge (p, q) at its midpoint with every tet
// around it (the child keeping q replaces the tet, the one keeping p is appended); boundary
// faces through the edge are halved and both halves keep their input face.
// Edges whose tets another bisection in the same call already changed are
// skipped, as are edges no longer in the mesh. Rebuilds neighbours, boundary
// records and tet labels; `tet_region`, if given, grows with the mesh (children
// take their parent's region). Returns the number of edges bisected.
size_t bisect_edges(TetMesh& mesh, const std::vector<std::pair<uint32_t, uint32_t>>& edges,
                    std::vector<uint32_t>* tet_region = nullptr);

// Bisects the listed edges until each is gone (several passes: bisect_edges
// skips edges next to one it just split). Returns the number bisected.
size_t bisect_all(TetMesh& mesh, const std::vector<std::pair<uint32_t, uint32_t>>& edges,
                  std::vector<uint32_t>* tet_region = nullptr);

}  // namespace volseg::tet_edit
