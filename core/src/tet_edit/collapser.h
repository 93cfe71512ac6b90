// The collapse step's pass over a tet mesh (tet_edit/collapse.h), shared by
// collapse.cpp (short edges, faces flat in float32) and collapse_angles.cpp
// (part faces with a small angle). Internal to the editing layer.
#pragma once

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <functional>
#include <iterator>
#include <numbers>
#include <queue>
#include <unordered_map>
#include <vector>

#include "detail/vec3_ops.h"
#include "tet_edit/collapse.h"

namespace volseg::tet_edit::detail {

using Key = std::array<uint32_t, 3>;  // a link's simplex: sorted, padded with kPad
constexpr uint32_t kPad = 0xFFFFFFFFu;
constexpr uint32_t kOmega = 0xFFFFFFFEu;  // the vertex at infinity closing the outer surface
constexpr int kEdge[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};

// How far off the plane of its opposite face each corner of a changed tet
// must stay, as a fraction of the tet's longest edge (a tet that was flatter
// may stay so, no flatter; collapse_flatness.cpp, and the flips' floor).
// 1e-6 is far above double rounding (1e-16) and refuses few collapses; on
// the fine elephant 1e-4 left 456 part edges below 1 µm, 1e-6 105, and no
// floor 70 but with 457 tets below 1e-9 mm.
constexpr double kFlatFraction = 1e-6;

inline Key key(uint32_t a, uint32_t b = kPad, uint32_t c = kPad) {
  Key k{a, b, c};
  std::sort(k.begin(), k.end());
  return k;
}

inline std::array<uint32_t, 2> edge_key(uint32_t a, uint32_t b) {
  return a < b ? std::array<uint32_t, 2>{a, b} : std::array<uint32_t, 2>{b, a};
}

// The sorted intersection of two sorted vectors.
template <class T>
std::vector<T> meet(const std::vector<T>& x, const std::vector<T>& y) {
  std::vector<T> out;
  std::set_intersection(x.begin(), x.end(), y.begin(), y.end(), std::back_inserter(out));
  return out;
}

// Whole-mesh scans run on every core in slices of the tets, each slice's
// findings in its own list (merged in slice order, so in tet order).
inline size_t slices_of(size_t n) { return std::max<size_t>(1, std::min<size_t>(64, n / 4096)); }

// fn(begin, end, s) for each slice s, [begin, end) = [n s / slices, n (s + 1) / slices),
// side by side (collapse.cpp).
void for_slices(size_t n, size_t slices, const std::function<void(size_t, size_t, size_t)>& fn);

inline bool has(const std::array<uint32_t, 4>& t, uint32_t v) {
  return t[0] == v || t[1] == v || t[2] == v || t[3] == v;
}

// (x, y, z) with (apex, x, y, z) an even permutation of tt: as positive.
inline std::array<uint32_t, 3> opposite_face(const std::array<uint32_t, 4>& tt, uint32_t apex) {
  if (tt[0] == apex) return {tt[1], tt[2], tt[3]};
  if (tt[1] == apex) return {tt[0], tt[3], tt[2]};
  if (tt[2] == apex) return {tt[3], tt[0], tt[1]};
  return {tt[2], tt[1], tt[0]};
}

// An outer face while the pass runs: its corners (in the tet's order) and record.
struct Outer {
  std::array<uint32_t, 3> v;
  BoundaryFace record;
  uint32_t region = 0;  // of the tet it bounds: whichever tet has it, this one's
  bool alive = true;
};

struct ShortEdge {
  double length;
  uint32_t a, b;
  bool operator>(const ShortEdge& o) const {
    return length != o.length ? length > o.length : (a != o.a ? a > o.a : b > o.b);
  }
};

// The short edges to try, least first (ShortEdge's order, total but for
// identical entries), each once while it waits: those of the first scan
// sorted once, those queued later in a heap; each pop takes the least of the
// two heads, so entries come out in the order one ordered set of them all
// would give. An entry pushed while an identical one waits is dropped: the
// two would come out one after the other, the second finding its edge gone
// or as refused as the first (a refused try changes no tet). On
// scaling-elephant-800k the first scan listed 575k entries for 120k edges,
// and the edits pushed 2.7 M for 70 k tries: the heap's pops were a third of
// the collapse step.
class EdgeQueue {
 public:
  void start(std::vector<ShortEdge> sorted) {
    sorted.erase(std::unique(sorted.begin(), sorted.end(), same), sorted.end());
    sorted_ = std::move(sorted), next_ = 0;
    waiting_.assign(std::bit_ceil(std::max<size_t>(64, 4 * sorted_.size())), ShortEdge{0, kFree, kFree});
    count_ = 0;
    for (const ShortEdge& e : sorted_) insert(e);
  }
  void push(const ShortEdge& e) {
    if (insert(e)) heap_.push(e);
  }
  bool empty() const { return next_ == sorted_.size() && heap_.empty(); }
  ShortEdge pop() {
    const bool from_sorted = next_ < sorted_.size() && (heap_.empty() || heap_.top() > sorted_[next_]);
    ShortEdge e;
    if (from_sorted) {
      e = sorted_[next_++];
    } else {
      e = heap_.top();
      heap_.pop();
    }
    erase(e);
    return e;
  }

 private:
  // The waiting entries: an open-addressing set, linear probing, erased by
  // shifting the run after a slot back (no tombstones), at most half full.
  static constexpr uint32_t kFree = 0xFFFFFFFFu;
  static bool same(const ShortEdge& x, const ShortEdge& y) {
    return x.a == y.a && x.b == y.b && x.length == y.length;
  }
  size_t home(const ShortEdge& e) const {
    return static_cast<size_t>(((uint64_t{e.a} << 32 | e.b) * 0x9E3779B97F4A7C15ull) >> 20) & (waiting_.size() - 1);
  }
  size_t next(size_t i) const { return (i + 1) & (waiting_.size() - 1); }
  bool insert(const ShortEdge& e) {
    if (2 * (count_ + 1) > waiting_.size()) grow();
    size_t i = home(e);
    for (; waiting_[i].a != kFree; i = next(i))
      if (same(waiting_[i], e)) return false;
    waiting_[i] = e, ++count_;
    return true;
  }
  void erase(const ShortEdge& e) {
    size_t i = home(e);
    for (; waiting_[i].a != kFree; i = next(i))
      if (same(waiting_[i], e)) break;
    if (waiting_[i].a == kFree) return;
    --count_;
    for (size_t j = next(i);; j = next(j)) {  // the entries after i that may move back into it
      if (waiting_[j].a == kFree) break;
      const size_t h = home(waiting_[j]);
      // j's entry stays when its home lies cyclically in (i, j].
      if (i <= j ? (i < h && h <= j) : (i < h || h <= j)) continue;
      waiting_[i] = waiting_[j], i = j;
    }
    waiting_[i].a = kFree;
  }
  void grow() {
    std::vector<ShortEdge> old(2 * waiting_.size(), ShortEdge{0, kFree, kFree});
    old.swap(waiting_);
    count_ = 0;
    for (const ShortEdge& e : old)
      if (e.a != kFree) insert(e);
  }
  std::vector<ShortEdge> sorted_;
  size_t next_ = 0;
  std::priority_queue<ShortEdge, std::vector<ShortEdge>, std::greater<>> heap_;
  std::vector<ShortEdge> waiting_ = std::vector<ShortEdge>(64, ShortEdge{0, kFree, kFree});
  size_t count_ = 0;
};

class Collapser {
 public:
  Collapser(TetMesh& m, std::vector<uint32_t>& region, const CollapseOptions& o,
            const InterfaceFaceCheck& interface_ok);
  Status run(Context& ctx);
  Status drain(Context& ctx);  // the short edges queued
  Status collapse_flat_faces(Context& ctx);
  Status remove_small_angles(Context& ctx);  // collapse_angles.cpp
  Status collapse_ends_elsewhere(Context& ctx);  // collapse_ends.cpp
  Status finish();  // compacts the tets, updates neighbours and boundary records (collapse_finish.cpp)
  // Flips inside one region (tet_edit/flips.h): true when made.
  bool flip_23(uint32_t t, uint32_t apex);  // flips.cpp: t's face opposite apex
  bool remove_edge(uint32_t a, uint32_t b);  // edge_removal.cpp
  CollapseResult result;
  // Tests: the whole-mesh scans for part faces (flat in float32, poor) read
  // every tet face instead of only those whose corners are all on a part's
  // surface; the same faces either way (collapse_flips_test).
  bool scan_every_face = false;

 private:
  double length(uint32_t a, uint32_t b) const { return norm(sub(m_.positions[a], m_.positions[b])); }
  int short_edges_of(uint32_t t, ShortEdge* out) const;
  void push_short_edges_of(uint32_t t);
  size_t short_edges_left() const;
  bool edge_exists(uint32_t a, uint32_t b) const;
  bool regions_stay(uint32_t a, uint32_t b) const;
  bool outer_stays(uint32_t a, uint32_t b) const;
  void find_input_corners();  // collapse_planes.cpp
  size_t input_slot(uint32_t input) const;
  bool one_input_plane(uint32_t i, uint32_t j) const;
  bool planes_allow(uint32_t a, const std::vector<uint32_t>& inputs, const std::vector<uint32_t>& across) const;
  bool keeps_input_covered(uint32_t a, uint32_t b) const;
  int32_t outer_face(uint32_t v, uint32_t x, uint32_t y) const;
  int32_t tet_across(uint32_t t, uint32_t v, uint32_t x, uint32_t y) const;
  bool outer_owners_stay(uint32_t a, uint32_t b) const;
  // collapse_links.cpp: the link condition.
  struct LinkStar;
  LinkStar link_star(uint32_t v) const;
  bool link_condition(const LinkStar& sa, const LinkStar& sb, uint32_t b, uint32_t region) const;
  bool links_stay(uint32_t a, uint32_t b) const;
  bool stays_positive(uint32_t a, uint32_t b) const;
  static double min_height(const std::array<Vec3, 4>& x);
  static double longest_edge(const std::array<Vec3, 4>& x);
  static double floor_of(const std::array<Vec3, 4>& x);
  static bool flat_enough(const std::array<Vec3, 4>& before, const std::array<Vec3, 4>& after);
  bool interfaces_accepted(uint32_t a, uint32_t b) const;
  bool try_collapse(uint32_t a, uint32_t b);
  bool flat_in_float32(const std::array<uint32_t, 3>& v) const;
  bool collapse_flat(std::array<uint32_t, 3> v);
  std::vector<std::array<uint32_t, 3>> flat_part_faces() const;
  enum : char { kOnOuter = 1, kOnInterface = 2 };
  std::vector<char> surface_vertices() const;
  static bool all_on(const std::vector<char>& on, char bits, uint32_t x, uint32_t y, uint32_t z) {
    return (on[x] & bits) && (on[y] & bits) && (on[z] & bits);
  }
  void apply(uint32_t a, uint32_t b);
  bool is_queued_edge(const ShortEdge& e) const;
  bool moved_ok(uint32_t t, uint32_t a, uint32_t b) const;

  // collapse_finish.cpp: the neighbours and boundary records after the pass.
  std::vector<uint32_t> compact_tets();
  bool update_neighbors(const std::vector<uint32_t>& new_index, std::vector<std::array<int32_t, 4>>& out) const;
  Status rebuild_boundary(const std::vector<uint32_t>& new_index);

  // collapse_journal.cpp: undo, and queueing once an edit is kept.
  struct Journal;
  Journal save(const std::vector<uint32_t>& verts) const;
  void extend(Journal& j, const std::vector<uint32_t>& verts) const;
  void capture(const std::vector<uint32_t>& verts);
  void capture_flip(const std::vector<uint32_t>& verts, const std::vector<uint32_t>& old);
  void restore(Journal& j);
  void changed_at(uint32_t v);
  void commit();

  // flips.cpp, edge_removal.cpp: flips inside one region.
  double quality(const std::array<uint32_t, 4>& tt) const;
  bool one_cluster(const std::vector<uint32_t>& old, double& worst) const;
  bool replace_tets(const std::vector<uint32_t>& old, const std::vector<std::array<uint32_t, 4>>& fresh);
  bool face_exists(uint32_t x, uint32_t y, uint32_t z) const;
  bool edge_ring(uint32_t a, uint32_t b, std::vector<uint32_t>& ring, std::vector<uint32_t>& tets) const;

  // collapse_unblock.cpp: a refused collapse made after flips.
  std::vector<uint32_t> blockers(uint32_t a, uint32_t b) const;
  bool fewer_blockers(uint32_t a, uint32_t b, size_t count) const;
  uint64_t last_change_at(uint32_t a) const;
  bool flip_a_blocker(uint32_t a, uint32_t b, size_t count);
  bool try_unblocked(uint32_t a, uint32_t b);
  bool collapse_edge(uint32_t a, uint32_t b);

  // collapse_ends.cpp: short edges left, an end collapsed onto another neighbour.
  std::vector<std::pair<uint32_t, uint32_t>> edges_below_min() const;
  bool collapse_away(uint32_t a, uint32_t b);
  bool clear_way(uint32_t a, uint32_t b);  // collapse_ends.cpp

  // collapse_angles.cpp: part faces with an angle below min_angle_deg.
  bool part_face(uint32_t t, uint32_t x, uint32_t y, uint32_t z) const;
  struct Poor {
    size_t count = 0;
    double poorness = 0;
  };
  double poorness(uint32_t x, uint32_t y, uint32_t z) const;
  Poor poor_faces_at(const std::vector<uint32_t>& verts) const;
  std::vector<Key> poor_part_faces(uint32_t since, const std::vector<Key>& before) const;
  bool face_alive(const std::array<uint32_t, 3>& v) const;
  uint32_t split_edge(uint32_t a, uint32_t b, const Vec3& p);
  template <class Op>
  bool improving(const std::vector<uint32_t>& verts, Op op);
  bool fix_cap(const std::array<uint32_t, 3>& v, int corner);
  std::vector<std::pair<uint32_t, uint32_t>> collapse_candidates(const std::array<uint32_t, 3>& v) const;
  bool fix_poor_face(const std::array<uint32_t, 3>& v);
  bool contract_at_midpoint(uint32_t p, uint32_t q);

  TetMesh& m_;
  std::vector<uint32_t>& region_;
  const CollapseOptions& o_;
  // min_angle_deg in radians, with its sine and tangent: poorness reads them
  // for every face of the mesh.
  const double angle_limit_ = o_.min_angle_deg * std::numbers::pi / 180;
  const double sin_limit_ = std::sin(angle_limit_), tan_limit_ = std::tan(angle_limit_);
  const InterfaceFaceCheck& interface_ok_;
  std::vector<std::vector<uint32_t>> star_;    // alive tets at each vertex
  std::vector<std::vector<uint32_t>> outers_;  // alive outer faces at each vertex
  std::vector<Outer> outer_;
  // Each input triangle's corners and label, as the pass starts (collapse_planes.cpp).
  struct InputCorners {
    std::array<uint32_t, 3> v{};
    int n = 0;
    uint32_t label = 0;
  };
  // By slot: the input triangles of the outer faces, sorted (input_slot).
  std::vector<uint32_t> inputs_;
  std::vector<InputCorners> input_corners_;
  std::vector<char> input_corner_;  // at each vertex: on three or more input triangles as the pass starts
  std::vector<std::vector<uint32_t>> faces_of_input_;  // outer faces by record's slot, dead ones too
  std::vector<char> dead_;
  // The tets as the pass found them, when the mesh came with its neighbours:
  // finish() re-pairs only the faces at vertices whose tets changed.
  std::vector<std::array<uint32_t, 4>> original_tets_;
  std::vector<uint32_t> edited_;  // at each vertex: the last small-angle round that changed a tet there
  uint32_t edit_round_ = 0;
  EdgeQueue queue_;
  std::vector<Journal*> open_;     // the edits that may still be undone, outermost first
  std::vector<uint32_t> pending_;  // vertices whose short edges wait for commit()
  int defer_ = 0;                  // collapses after flips under way (collapse_unblock.cpp)
  // Each vertex's count of changes when a tet at it last changed, and each
  // collapse after flips that failed with the count then: it is not tried
  // again until a tet at its vertex changes.
  uint64_t changes_ = 0;
  std::vector<uint64_t> stamp_;
  std::unordered_map<uint64_t, uint64_t> unblock_failed_;
};

// What an edit may overwrite, saved before it (Collapser::save,
// collapse_journal.cpp): the tets and outer faces at the vertices it touches,
// those vertices' lists, and the arrays' sizes (a split or a flip appends).
struct Collapser::Journal {
  size_t positions = 0, tets = 0, labels = 0, outer = 0, pending = 0;
  CollapseResult result;
  std::vector<std::pair<uint32_t, std::array<uint32_t, 4>>> tet;
  std::vector<std::pair<uint32_t, char>> dead;
  std::vector<std::pair<uint32_t, Outer>> outer_face;
  std::vector<std::pair<uint32_t, std::vector<uint32_t>>> star, outers;
};

}  // namespace volseg::tet_edit::detail
