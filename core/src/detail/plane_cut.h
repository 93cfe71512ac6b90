// Paper §3.4 "Division plane generation": cutting one region of a tet mesh
// exactly along a plane, keeping the mesh conforming.
//
// Every tet edge of the region crossing the plane strictly is bisected at its
// intersection point, and with it every tet around that edge, whatever its
// region (conforming edge bisection, in one global edge order so shared faces
// are split the same way from both sides). Afterwards each tet of the region
// lies in one closed half-space; the cut surface is made of tet faces whose
// vertices are new intersection points or old vertices within the snap
// tolerance. No vertex moves, so outer faces stay on their input faces.
#pragma once

#include <cstdint>
#include <map>
#include <vector>

#include "volseg/context.h"
#include "volseg/mesh.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"

namespace volseg::detail {

struct Plane {
  Vec3 anchor{0, 0, 0};
  Vec3 normal{0, 0, 1};  // unit
};

struct PlaneCut {
  size_t split_edges = 0;    // region edges crossing the plane strictly (one new vertex each)
  size_t new_tets = 0;       // tets added, in the region and around it
  size_t snapped = 0;        // region vertices within the tolerance, taken as on the plane
  std::vector<double> side;  // #V after the cut: signed distance, 0 on the plane and at new vertices
};

// Cuts the tets of `region`. Children keep their parent's region and tet
// label; neighbours and boundary records follow (BoundaryFace entries are
// split along with their faces). Fails with kInternal if the result is not
// conforming (a face shared by more than two tets or a lost neighbour), and
// with kInvalidOption on a zero normal.
// Sets of tets and vertices as stamped arrays: a new use is a new stamp, so
// starting one costs nothing, and the arrays grow with the mesh. cut_region
// keeps its bookkeeping here instead of hash sets; a caller making many cuts
// passes one CutScratch to all of them.
struct StampSet {
  std::vector<uint32_t> mark;
  uint32_t stamp = 0;
  void begin(size_t n);  // empty, sized for indices below n
  bool has(size_t i) const { return i < mark.size() && mark[i] == stamp; }
  bool insert(size_t i);  // true if i was not in the set
};
struct CutScratch {
  StampSet side_known, counted, slotted;  // vertices
  StampSet in_star, split;                // tets
  std::vector<double> side;               // by vertex, where side_known (local mode)
  std::vector<uint32_t> slot;             // by vertex, where slotted
};

// boundary_index, when given, must index mesh.boundary; the cut keeps it up
// to date instead of scanning the records, so a caller making many cuts
// pays for the scan once.
// region_tets, when given, must list exactly the region's tets: the cut
// then touches only them and the tets around their cut edges (no pass over
// the whole mesh), and PlaneCut::side stays empty. scratch, when given, is
// reused (without it each call allocates marks the size of the mesh).
// The boundary records of each tet, as lists threaded through flat arrays
// (one pass over the records to build, no allocation per tet).
struct BoundaryIndex {
  static constexpr uint32_t kEnd = 0xFFFFFFFFu;
  std::vector<uint32_t> head;  // #T first record of each tet, kEnd if none
  std::vector<uint32_t> next;  // #records the tet's next record, kEnd at the last
  explicit BoundaryIndex(const TetMesh& mesh);
  template <class F>
  void for_each(uint32_t tet, F f) const {
    for (uint32_t r = tet < head.size() ? head[tet] : kEnd; r != kEnd; r = next[r]) f(r);
  }
  void assign(uint32_t tet, const std::vector<uint32_t>& records);  // replaces the tet's list
};

Result<PlaneCut> cut_region(TetMesh& mesh, std::vector<uint32_t>& tet_region, uint32_t region,
                            const Plane& plane, double snap_tolerance, Context& ctx,
                            const std::vector<uint32_t>* region_tets = nullptr,
                            BoundaryIndex* boundary_index = nullptr,
                            CutScratch* scratch = nullptr);

// +1 / -1: the side of the plane tet t lies on after the cut (from PlaneCut::side);
// 0 when all four vertices are on the plane (a flat tet).
int tet_side(const TetMesh& mesh, const std::vector<double>& side, size_t tet);

// The region's tets grouped into face-connected pieces on one side each.
struct Piece {
  int side = 0;
  std::vector<uint32_t> tets;
  double volume_mm3 = 0;
  double reach_mm = 0;  // largest distance of a vertex from the plane (a thickness proxy)
};
struct Pieces {
  std::vector<Piece> pieces;            // largest volume first
  std::vector<uint32_t> piece_of_tet;   // #T, kNoPiece outside the region
  // shared[i][j]: tet faces between pieces i and j (sparse: a jagged part
  // can fall into many small components)
  std::vector<std::map<uint32_t, size_t>> shared;
};
inline constexpr uint32_t kNoPiece = 0xFFFFFFFFu;
Pieces pieces_by_side(const TetMesh& mesh, const std::vector<uint32_t>& tet_region,
                      uint32_t region, const std::vector<double>& side);

// The tets of one region as a mesh of their own (positions of the used
// vertices, neighbours rebuilt, no boundary records): a scratch copy to try a
// plane on before cutting the real mesh. origin (if given) receives the
// mesh's tet index of each scratch tet (same vertex order, so same local faces).
TetMesh region_submesh(const TetMesh& mesh, const std::vector<uint32_t>& tet_region,
                       uint32_t region, std::vector<uint32_t>* origin = nullptr);

}  // namespace volseg::detail
