// Paper §3.4 "Division plane generation": cutting one region of a tet mesh
// exactly along a plane, keeping the mesh conforming.
//
// Every tet edge of the region crossing the plane strictly is bisected at its
// intersection point, and with it every tet around that edge, whatever its
// region (conforming edge bisection, in one global edge order so shared faces
// are split the same way from both sides). Afterwards each tet of the region
// lies in one closed half-space; the cut surface is made of tet faces whose
// vertices are new intersection points or old vertices within the plane
// tolerance, or within the minimum feature size of a crossing edge's cut
// point (tet_edit/feature_size.h: the cut goes through that end instead, so
// the surface leaves the plane by at most ε there). No vertex moves, so outer
// faces stay on their input faces.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <vector>

#include "volseg/context.h"
#include "volseg/mesh.h"
#include "volseg/result.h"
#include "volseg/tet_mesh.h"
#include "tet_edit/feature_size.h"

namespace volseg::tet_edit {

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
// split along with their faces). Neighbours are linked locally at each
// bisection (the face opposite the kept vertex moves to the child, the faces
// through the edge are halved with the ring's tets), and every link the cut
// made or moved is checked afterwards to be mutual and across a shared face.
// Fails with kInternal if not (an inconsistent input mesh), and with
// kInvalidOption on a zero normal.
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
// An undo log of the cuts made since begin(): what they overwrote in the
// mesh's existing entries, and its sizes then (cuts only append otherwise).
// restore() puts the mesh back as it was at begin(), keeping the buffers'
// capacity; a carving attempt that is not kept undoes its cuts this way
// instead of copying the whole mesh before it. tet_region is the caller's.
struct MeshJournal {
  bool active = false;
  size_t positions = 0, tets = 0, tet_labels = 0, boundary = 0;  // sizes at begin()
  std::vector<std::pair<uint32_t, std::array<uint32_t, 4>>> tets_before;
  std::vector<std::pair<uint32_t, std::array<int32_t, 4>>> neighbors_before;
  std::vector<std::pair<uint32_t, uint32_t>> record_tet_before;  // BoundaryFace::tet
  void begin(const TetMesh& mesh);
  void restore(TetMesh& mesh);  // and ends the log
  void end();                   // keeps the cuts; the log is emptied
  // Called by cut_region before it overwrites an entry.
  void tet(const TetMesh& m, uint32_t t) {
    if (active && t < tets) tets_before.emplace_back(t, m.tets[t]);
  }
  void neighbors(const TetMesh& m, uint32_t t) {
    if (active && t < tets) neighbors_before.emplace_back(t, m.neighbors[t]);
  }
  void record(const TetMesh& m, uint32_t r) {
    if (active && r < boundary) record_tet_before.emplace_back(r, m.boundary[r].tet);
  }
};

struct CutScratch {
  StampSet side_known, counted, slotted;  // vertices
  StampSet in_star, split;                // tets
  std::vector<double> side;               // by vertex, where side_known (local mode)
  std::vector<uint32_t> slot;             // by vertex, where slotted
  MeshJournal journal;                    // logs the cuts while active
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
  BoundaryIndex() = default;
  explicit BoundaryIndex(const TetMesh& mesh) { reset(mesh); }
  void reset(const TetMesh& mesh);  // indexes the mesh's records now (keeps the buffers)
  template <class F>
  void for_each(uint32_t tet, F f) const {
    for (uint32_t r = tet < head.size() ? head[tet] : kEnd; r != kEnd; r = next[r]) f(r);
  }
  void assign(uint32_t tet, const std::vector<uint32_t>& records);  // replaces the tet's list
};

Result<PlaneCut> cut_region(TetMesh& mesh, std::vector<uint32_t>& tet_region, uint32_t region,
                            const Plane& plane, const FeatureSize& feature, Context& ctx,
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

// The pieces cut_region and then pieces_by_side would leave, worked out on
// the uncut mesh, at a fraction of the cost (no new tets): a tet with
// corners strictly on both sides (after snapping, as cut_region does) has
// material in a piece on each side. Two tets' materials on one side join
// when their shared face has area on that side, which for a valid
// (manifold) region is when they share a corner strictly on that side. Volumes are the clipped
// tets' volumes; `shared` counts the tets crossing between two pieces and
// the faces lying in the plane between them. The split's plane trials use
// it to rank the planes; the plane chosen is still cut and checked.
struct PiecesAcross {
  Pieces pieces;               // tets: those with material in the piece; piece_of_tet is empty
  std::vector<uint32_t> plus;  // #T: the piece holding the tet's material on the + side, or kNoPiece
  std::vector<uint32_t> minus;
  std::vector<double> side;    // #V: snapped signed distance
  bool flat = false;           // a tet of the region lies in the plane: nothing is worked out
};
// volumes, when given, holds tet_volume of every tet (a caller trying many
// planes on one mesh computes them once).
PiecesAcross pieces_across(const TetMesh& mesh, const std::vector<uint32_t>& tet_region,
                           uint32_t region, const Plane& plane,
                           const FeatureSize& feature,
                           const std::vector<double>* volumes = nullptr);

// The fraction of a simplex's measure (a triangle's area, a tet's volume) on
// the + side of a plane, from its corners' signed distances (`n` of 3 or 4).
double fraction_above(const double* side, int n);

// The area of a tet's section by the plane, from its corners and their
// signed distances (0 unless corners lie strictly on both sides).
double section_area(const std::array<Vec3, 4>& corners, const double* side);

// The tets of one region as a mesh of their own (positions of the used
// vertices, neighbours rebuilt, no boundary records): a scratch copy to try a
// plane on before cutting the real mesh. origin (if given) receives the
// mesh's tet index of each scratch tet (same vertex order, so same local faces).
TetMesh region_submesh(const TetMesh& mesh, const std::vector<uint32_t>& tet_region,
                       uint32_t region, std::vector<uint32_t>* origin = nullptr);

}  // namespace volseg::tet_edit
