// What the collision test's files share (collision.h is the interface):
// one part's faces as the test reads them (part_faces.cpp), the caches'
// and the tester's state, the frame of one direction, and the two halves of
// one test, the vertex rays (vertex_rays.cpp) and the edge sweep
// (edge_sweep.cpp), which SweepTester::run (collision.cpp) calls.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "detail/vec3_ops.h"
#include "extract/collision.h"

namespace volseg::extract {

using Edge = std::array<uint32_t, 2>;

inline Vec3 axpy(const Vec3& x, double s, const Vec3& d) {
  return {x[0] + s * d[0], x[1] + s * d[1], x[2] + s * d[2]};
}
inline bool incident(const Tri& t, uint32_t v) { return t[0] == v || t[1] == v || t[2] == v; }

// One part's faces with their global vertices and local index (part_faces.cpp).
struct PartFaces {
  uint32_t part = 0;
  // What it was built from, to tell whether it is stale.
  std::vector<Tri> local_tris;
  std::vector<uint32_t> global_vertex;
  std::vector<Vec3> positions;  // of global_vertex
  // The faces the rays are cast against, their corners (global) and local
  // index: all but the zero-area ones (CGAL's ray test needs proper
  // triangles). The exact tests read the corners from the part set.
  std::vector<Tri> verts;
  std::vector<uint32_t> face;
  size_t degenerate = 0;    // zero-area faces left out
  // The edges the sweep needs, sorted and unique: every edge but those whose
  // two faces meet flat or reflex (exact predicate). Where P first touches R
  // with neither a vertex nor a face, it touches at an edge of each, and
  // there the solid is strictly convex: at a flat edge the two faces form one
  // plane (any first contact with it is at a vertex or at its border), and at
  // a reflex edge the faces beside the contact point rise ahead of it. On a
  // fine, smooth surface about half the edges are convex, so this quarters
  // the pairs to test.
  std::vector<Edge> edges;
  // Per edge, its two faces (local; kNoFace for a non-manifold edge). A
  // first contact at an edge of P can only push into R if P's wedge there
  // is not carried into itself by a small step along d, that is if one of
  // its faces faces d (n·d > 0); likewise R's wedge must have a face facing
  // -d. SweepTester keeps the edges that pass (`faces`).
  static constexpr uint32_t kNoFace = 0xFFFFFFFFu;
  std::vector<std::array<uint32_t, 2>> edge_faces;
  // Per local face, its unit outward normal, or zero where the face is too
  // thin for it to be trusted (within 1e-5 of a line).
  std::vector<Vec3> normals;
  // Per face of verts, a ball holding it: its corners' mean and the
  // largest distance to a corner, rounded up. A shadow grid rejects most
  // faces from the ball's projection alone, which reads no corner.
  struct Ball {
    Vec3 c;
    double r;
  };
  std::vector<Ball> balls;
  const Vec3& normal_of(uint32_t f) const {
    static const Vec3 kNone{0, 0, 0};
    return f == kNoFace ? kNone : normals[f];
  }

  PartFaces(const PartSet& set, uint32_t p);
  PartFaces(const PartFaces&) = delete;
  PartFaces& operator=(const PartFaces&) = delete;
  // Whether part p of `set` is still exactly what this was built from.
  bool matches(const PartSet& set, uint32_t p) const;
  // The faces at global vertex g (global corners, zero-area ones too) that
  // also have global vertex `also` (kNoVertex: any), appended to `out`. The
  // index is built on first use, since only a ray that meets a face on its
  // border needs it (vertex_rays.cpp); thread-safe.
  static constexpr uint32_t kNoVertex = 0xFFFFFFFFu;
  void faces_at(uint32_t g, uint32_t also, std::vector<Tri>& out) const;

 private:
  void collect_faces(const PartSet& set);
  void find_convex_edges(const PartSet& set);
  mutable std::once_flag at_once_;
  mutable std::vector<std::pair<uint32_t, uint32_t>> at_;  // (global vertex, local face), sorted
};

struct PartFacesCache::Impl {
  std::mutex mutex;
  std::vector<std::shared_ptr<const PartFaces>> entries;  // by part index
  // A passing full test: what it ran on (weak: a replaced entry expires or
  // differs, and the verdict no longer applies) and its counts.
  struct Verdict {
    uint32_t part = 0;
    std::vector<char> in_r;
    Vec3 d{0, 0, 0};
    std::weak_ptr<const PartFaces> p_faces;
    std::vector<std::weak_ptr<const PartFaces>> r_faces;
    SweepHits hits;
  };
  std::vector<Verdict> verdicts;  // the latest few, oldest first
  size_t reused = 0;
};

struct PartScene::Impl {
  std::vector<std::shared_ptr<const PartFaces>> by_part;  // null: not in the scene
};

struct SweepTester::Impl {
  const PartSet* set = nullptr;
  uint32_t part = 0;
  PartFacesCache* cache = nullptr;
  std::vector<char> in_r;  // by part index
  std::shared_ptr<const PartScene> scene;
  std::shared_ptr<const PartFaces> p_faces;
  std::vector<const PartFaces*> r_faces;  // the scene's parts that are in R
  std::vector<std::weak_ptr<const PartFaces>> r_owned;  // the same, for the verdicts
  std::vector<uint32_t> p_vertices, r_vertices;
  // P's and R's vertices numbered densely (Projected): global of each slot,
  // slot of each global vertex (kNoSlot elsewhere).
  static constexpr uint32_t kNoSlot = 0xFFFFFFFFu;
  std::vector<uint32_t> slot_vertex, slot_of;
  double far = 0;  // the largest coordinate of those vertices, for the rounding of the differences
  size_t r_degenerate = 0;
  std::string error;
};

// Coordinates across d (e1, e2) and along it, from an origin on the parts,
// so that their size is the model's and not its distance from zero.
struct Frame {
  Vec3 o{0, 0, 0}, e1{1, 0, 0}, e2{0, 1, 0}, d{0, 0, 1};
  void of(const Vec3& x, double c[3]) const {
    const Vec3 y{x[0] - o[0], x[1] - o[1], x[2] - o[2]};
    c[0] = dot(y, e1), c[1] = dot(y, e2), c[2] = dot(y, d);
  }
};

// The vertices' coordinates in a frame, worked out once per direction: by
// slot, a dense numbering of the vertices of P and R (SweepTester::Impl).
struct Projected {
  const std::vector<uint32_t>* slot_of = nullptr;  // by global vertex
  std::vector<std::array<double, 3>> at;           // by slot
  const double* of(uint32_t g) const { return at[(*slot_of)[g]].data(); }
};

// A box in frame coordinates.
struct Range {
  double lo[3] = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
                  std::numeric_limits<double>::infinity()};
  double hi[3] = {-std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
                  -std::numeric_limits<double>::infinity()};
  void add(const double c[3]) {
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], c[k]), hi[k] = std::max(hi[k], c[k]);
  }
  void add(const Range& r) {
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], r.lo[k]), hi[k] = std::max(hi[k], r.hi[k]);
  }
  bool covers2(const double c[3], double tol) const {
    return c[0] >= lo[0] - tol && c[0] <= hi[0] + tol && c[1] >= lo[1] - tol &&
           c[1] <= hi[1] + tol;
  }
};

// Whether a face with unit normal n (PartFaces::normals) faces along v:
// n·v > 0, or within `tol` of square to it; a face without a trusted
// normal always does. Both facing filters of the test ask this: a ray along
// r can enter a solid through a face that faces -r (and a ray that enters
// a closed solid anywhere but at its own start meets such a face, even where
// it enters at an edge or a vertex), and an edge's wedge can push along v
// only if one of its faces faces v.
inline bool faces(const Vec3& n, const Vec3& v, double tol) { return dot(n, v) > -tol; }

// Which of the faces a shadow grid lists: those a ray can enter through, or the others.
enum class Facing { kFront, kBack };

// One direction's test as SweepTester::run sets it up: the frame, every
// vertex of P and R in it, the extents of P (pr) and R (rr), and the
// tolerances derived from their size.
struct SweepSetup {
  const PartSet& set;
  const SweepTester::Impl& m;
  Vec3 d;  // unit
  Frame frame;
  Projected xyz;
  Range pr, rr;
  double far = 0;     // SweepTester::Impl::far
  double scale = 1;   // the extent of P and R together, at least 1
  double tol = 0;     // 1e-9 × scale
  double margin = 0;  // what the shadow grids grow the faces' boxes by
};

// The rays from P's vertices along d against R, then from R's along -d
// against P (vertex_rays.cpp), counted in `out`; true when more than
// give_up_after of them hit (the test stops there).
bool cast_vertex_rays(const SweepSetup& s, size_t give_up_after, SweepHits& out);

// P's edges swept along d against R's edges (edge_sweep.cpp), counted in `out`.
void sweep_edges(const SweepSetup& s, SweepHits& out);

// body(b) for b < blocks, side by side (TBB, in part_faces.cpp).
void parallel_blocks(size_t blocks, const std::function<void(size_t)>& body);

// The i < n with keep(i), in increasing order, as item(i): blocks side by
// side, joined in order.
template <class T, class Keep, class Item>
std::vector<T> filter_in_order(size_t n, Keep keep, Item item) {
  constexpr size_t kBlock = 16384;
  const size_t blocks = (n + kBlock - 1) / kBlock;
  std::vector<std::vector<T>> kept(blocks);
  parallel_blocks(blocks, [&](size_t b) {
    for (size_t i = b * kBlock, end = std::min(n, i + kBlock); i < end; ++i)
      if (keep(i)) kept[b].push_back(item(i));
  });
  std::vector<T> out;
  size_t total = 0;
  for (const auto& k : kept) total += k.size();
  out.reserve(total);
  for (const auto& k : kept) out.insert(out.end(), k.begin(), k.end());
  return out;
}

}  // namespace volseg::extract
