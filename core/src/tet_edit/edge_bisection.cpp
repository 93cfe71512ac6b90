#include "tet_edit/edge_bisection.h"

#include <algorithm>
#include <span>

#include "detail/huge_pages.h"

namespace volseg::tet_edit {

void EdgeSplitter::TetsAround::build(const std::vector<std::array<uint32_t, 4>>& tets, size_t num_vertices) {
  size_.assign(num_vertices, 0);
  for (const auto& t : tets)
    for (uint32_t v : t) ++size_[v];
  // Room for a few splits at each vertex before its list moves.
  room_.resize(num_vertices);
  begin_.resize(num_vertices);
  size_t total = 0;
  for (size_t v = 0; v < num_vertices; ++v) {
    room_[v] = size_[v] + size_[v] / 2 + 4;
    begin_[v] = total;
    total += room_[v];
    size_[v] = 0;
  }
  pool_.clear();
  detail::reserve_huge(pool_, total + total / 4);
  pool_.resize(total);
  for (uint32_t t = 0; t < tets.size(); ++t)
    for (uint32_t v : tets[t]) pool_[begin_[v] + size_[v]++] = t;
}

uint32_t* EdgeSplitter::TetsAround::grow(uint32_t v, size_t room) {
  const size_t at = pool_.size();
  pool_.resize(at + room);
  std::copy_n(pool_.begin() + static_cast<std::ptrdiff_t>(begin_[v]), size_[v],
              pool_.begin() + static_cast<std::ptrdiff_t>(at));
  begin_[v] = at;
  room_[v] = static_cast<uint32_t>(room);
  return pool_.data() + at;
}

void EdgeSplitter::TetsAround::push_back(uint32_t v, uint32_t t) {
  uint32_t* list = size_[v] < room_[v] ? pool_.data() + begin_[v] : grow(v, 2 * size_t{room_[v]} + 4);
  list[size_[v]++] = t;
}

void EdgeSplitter::TetsAround::erase(uint32_t v, uint32_t t) {
  uint32_t* b = pool_.data() + begin_[v];
  uint32_t* e = b + size_[v];
  uint32_t* it = std::lower_bound(b, e, t);
  std::copy(it + 1, e, it);
  --size_[v];
}

void EdgeSplitter::TetsAround::add_vertex(std::span<const uint32_t> first, uint32_t children_from,
                                          uint32_t children) {
  const uint32_t v = static_cast<uint32_t>(size_.size());
  const size_t n = first.size() + children;
  size_.push_back(0);
  room_.push_back(0);
  begin_.push_back(0);
  uint32_t* list = grow(v, n + n / 2 + 4);
  std::copy(first.begin(), first.end(), list);
  for (uint32_t i = 0; i < children; ++i) list[first.size() + i] = children_from + i;
  size_[v] = static_cast<uint32_t>(n);
}

EdgeSplitter::EdgeSplitter(TetMesh& m, std::vector<uint32_t>* reg) : m_(m), reg_(reg) {
  detail::reserve_huge(bface_, m.tets.capacity());
  bface_.assign(m.tets.size(), {-1, -1, -1, -1});
  for (size_t i = 0; i < m.boundary.size(); ++i)
    bface_[m.boundary[i].tet][m.boundary[i].local] = static_cast<int32_t>(i);
  records_ = m.boundary;
  around_.build(m.tets, m.positions.size());
}

void EdgeSplitter::tets_of_edge(uint32_t p, uint32_t q, std::vector<uint32_t>& out) const {
  out.clear();
  if (p >= around_.vertices()) return;
  for (uint32_t u : around_.of(p)) {
    const auto& t = m_.tets[u];
    if (std::find(t.begin(), t.end(), q) != t.end()) out.push_back(u);
  }
}

// One round's state. The tets around each vertex are those of the round's
// start (around_ is updated at its end); a tet changed by an earlier split of
// this round matters to edge (p, q) only if it held q.
struct EdgeSplitter::Round {
  struct Done {
    uint32_t p, mid, first_child;
    size_t ring_begin, ring_size;
  };
  std::vector<int32_t>& original_of;              // -1 for every tet between rounds
  std::vector<std::array<uint32_t, 4>> original;  // tets as they were, only for touched ones
  std::vector<Done> splits;
  std::vector<uint32_t> rings, ring, child;

  bool had(const TetMesh& m, uint32_t u, uint32_t v) const {
    const auto& t = original_of[u] >= 0 ? original[original_of[u]] : m.tets[u];
    return std::find(t.begin(), t.end(), v) != t.end();
  }
};

size_t EdgeSplitter::split(const std::vector<EdgeCut>& list, std::vector<EdgeCut>* done_cuts) {
  const uint32_t nv0 = static_cast<uint32_t>(around_.vertices());
  original_of_.resize(m_.tets.size(), -1);
  Round r{original_of_, {}, {}, {}, {}, {}};
  reserve_round(list);
  if (done_cuts) done_cuts->clear();
  for (const EdgeCut& cut : list) {
    if (cut.p == cut.q || cut.p >= nv0 || cut.q >= nv0 || !collect_ring(cut, r)) continue;
    if (done_cuts) done_cuts->push_back(cut);
    split_ring(cut, r);
    link_children(cut.p, r);
  }
  end_round(r);
  changed_ |= !r.splits.empty();
  return r.splits.size();
}

// Room for every child the round can make (one per tet around each p).
void EdgeSplitter::reserve_round(const std::vector<EdgeCut>& list) {
  const size_t nv0 = around_.vertices();
  size_t most = m_.tets.size();
  for (const EdgeCut& cut : list) most += cut.p < nv0 ? around_.of(cut.p).size() : 0;
  auto room = [&](auto& v) {
    if (v.capacity() < most) v.reserve(std::max(most, v.capacity() + v.capacity() / 2));
  };
  room(m_.tets);
  room(m_.neighbors);
  room(bface_);
  if (reg_) room(*reg_);
}

// r.ring: the tets of edge (p, q); false when there are none, or when one of
// them was split this round (its children hold (p, q) in ways around_ does
// not know yet).
bool EdgeSplitter::collect_ring(const EdgeCut& cut, Round& r) const {
  r.ring.clear();
  for (uint32_t u : around_.of(cut.p)) {
    if (!r.had(m_, u, cut.q)) continue;
    if (r.original_of[u] >= 0) return false;
    r.ring.push_back(u);
  }
  return !r.ring.empty();
}

// The new vertex at the cut, and each ring tet split in two at it.
void EdgeSplitter::split_ring(const EdgeCut& cut, Round& r) {
  TetMesh& m = m_;
  const uint32_t p = cut.p, q = cut.q;
  const Vec3& a = m.positions[p];
  const Vec3& b = m.positions[q];
  const uint32_t mid = static_cast<uint32_t>(m.positions.size());
  const double at = cut.t, s = 1 - cut.t;  // at = 0.5: exactly the midpoint 0.5 * (a + b)
  m.positions.push_back({s * a[0] + at * b[0], s * a[1] + at * b[1], s * a[2] + at * b[2]});
  r.child.assign(r.ring.size(), 0);
  const size_t first_child = m.tets.size();
  r.splits.push_back({p, mid, static_cast<uint32_t>(first_child), r.rings.size(), r.ring.size()});
  r.rings.insert(r.rings.end(), r.ring.begin(), r.ring.end());
  for (size_t i = 0; i < r.ring.size(); ++i) {
    const uint32_t u = r.ring[i];
    r.original_of[u] = static_cast<int32_t>(r.original.size());
    r.original.push_back(m.tets[u]);
    r.child[i] = static_cast<uint32_t>(first_child + i);
    auto keep_p = m.tets[u];
    auto fp = bface_[u];
    const int ip = static_cast<int>(std::find(keep_p.begin(), keep_p.end(), p) - keep_p.begin());
    const int iq = static_cast<int>(std::find(keep_p.begin(), keep_p.end(), q) - keep_p.begin());
    // Moving a vertex to a point of its edge keeps the orientation. The
    // child keeping q stays at u (p -> mid, keeps the face opposite p); the
    // child keeping p is appended (q -> mid, keeps the face opposite q).
    keep_p[iq] = mid;
    fp[ip] = -1;  // the new face {mid, s1, s2} between the children
    m.tets[u][ip] = mid;
    bface_[u][iq] = -1;
    m.tets.push_back(keep_p);
    if (reg_) reg_->push_back((*reg_)[u]);
    bface_.push_back(fp);
    m.neighbors.push_back({-1, -1, -1, -1});
  }
}

// Neighbours: across the new face the two children; the face opposite q
// moves to the appended child; the halves of the faces through (p, q) pair
// with the matching children of the ring tets across them.
void EdgeSplitter::link_children(uint32_t p, const Round& r) {
  TetMesh& m = m_;
  const uint32_t mid = r.splits.back().mid;
  for (size_t i = 0; i < r.ring.size(); ++i) {
    const uint32_t u = r.ring[i], w = r.child[i];
    const auto nbs = m.neighbors[u];
    const auto& t = m.tets[w];
    const int ip = static_cast<int>(std::find(t.begin(), t.end(), p) - t.begin());
    const int iq = static_cast<int>(std::find(t.begin(), t.end(), mid) - t.begin());
    for (int f = 0; f < 4; ++f) {
      if (f == ip) {
        m.neighbors[w][f] = static_cast<int32_t>(u);
      } else if (f == iq) {
        m.neighbors[u][f] = static_cast<int32_t>(w);
        m.neighbors[w][f] = nbs[f];
        if (nbs[f] >= 0) {
          for (int32_t& back : m.neighbors[nbs[f]])
            if (back == static_cast<int32_t>(u)) back = static_cast<int32_t>(w);
        }
      } else if (nbs[f] >= 0) {
        const auto it = std::find(r.ring.begin(), r.ring.end(), static_cast<uint32_t>(nbs[f]));
        m.neighbors[w][f] = it == r.ring.end() ? -1 : static_cast<int32_t>(r.child[it - r.ring.begin()]);
      }
    }
  }
}

// The round's end: each ring tet u now holds mid instead of p, its child w
// holds p, mid and u's other two corners. Children are appended in order,
// so pushing them keeps every list ascending.
void EdgeSplitter::end_round(Round& r) {
  for (uint32_t u : r.rings) r.original_of[u] = -1;
  for (const Round::Done& d : r.splits) {
    const std::span<const uint32_t> ring_of(r.rings.data() + d.ring_begin, d.ring_size);
    around_.add_vertex(ring_of, d.first_child, static_cast<uint32_t>(d.ring_size));  // d.mid, the next vertex
    for (size_t i = 0; i < d.ring_size; ++i) {
      const uint32_t u = ring_of[i], w = d.first_child + static_cast<uint32_t>(i);
      around_.erase(d.p, u);
      for (uint32_t x : m_.tets[w])
        if (x != d.mid) around_.push_back(x, w);
    }
  }
}

void EdgeSplitter::finish() {
  if (!changed_) return;
  changed_ = false;
  m_.boundary.clear();
  m_.tet_labels.assign(m_.tets.size(), kNoLabel);
  for (uint32_t t = 0; t < m_.tets.size(); ++t) {
    for (uint8_t f = 0; f < 4; ++f) {
      if (bface_[t][f] < 0) continue;
      BoundaryFace b = records_[bface_[t][f]];
      b.tet = t;
      b.local = f;
      m_.boundary.push_back(b);
      m_.tet_labels[t] = b.label;
    }
  }
  // Later rounds index records_ by the faces' new places.
  records_ = m_.boundary;
  for (size_t i = 0; i < m_.boundary.size(); ++i)
    bface_[m_.boundary[i].tet][m_.boundary[i].local] = static_cast<int32_t>(i);
}

size_t split_edges(TetMesh& m, const std::vector<EdgeCut>& list, std::vector<uint32_t>* reg,
                   std::vector<EdgeCut>* done_cuts) {
  EdgeSplitter s(m, reg);
  return s.split(list, done_cuts);
}

size_t bisect_edges(TetMesh& m, const std::vector<std::pair<uint32_t, uint32_t>>& list, std::vector<uint32_t>* reg) {
  std::vector<EdgeCut> cuts;
  cuts.reserve(list.size());
  for (auto [p, q] : list) cuts.push_back({p, q, 0.5});
  return split_edges(m, cuts, reg, nullptr);
}

size_t bisect_all(TetMesh& m, const std::vector<std::pair<uint32_t, uint32_t>>& list, std::vector<uint32_t>* reg) {
  std::vector<EdgeCut> cuts;
  cuts.reserve(list.size());
  for (auto [p, q] : list) cuts.push_back({p, q, 0.5});
  EdgeSplitter s(m, reg);
  size_t total = 0;
  // Each pass splits at least one listed edge that is still there; a split
  // edge is gone, so at most list.size() passes.
  for (size_t pass = 0; pass <= list.size(); ++pass) {
    const size_t done = s.split(cuts);
    if (done == 0) break;
    total += done;
  }
  return total;
}

}  // namespace volseg::tet_edit
