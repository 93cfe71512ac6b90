#include "tet_edit/collapse.h"

#include <algorithm>
#include <cmath>
#include <array>
#include <functional>
#include <limits>
#include <queue>
#include <string>

#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_sort.h>

#include "detail/vec3_ops.h"

#include "tet_edit/collapser.h"

namespace volseg::tet_edit {
namespace detail {

void for_slices(size_t n, size_t slices, const std::function<void(size_t, size_t, size_t)>& fn) {
  tbb::parallel_for(size_t{0}, slices, [&](size_t s) { fn(n * s / slices, n * (s + 1) / slices, s); });
}

Collapser::Collapser(TetMesh& m, std::vector<uint32_t>& region, const CollapseOptions& o,
                     const InterfaceFaceCheck& interface_ok)
    : m_(m), region_(region), o_(o), interface_ok_(interface_ok) {
  star_.resize(m.positions.size());
  outers_.resize(m.positions.size());
  edited_.assign(m.positions.size(), 0);
  stamp_.assign(m.positions.size(), 0);
  dead_.assign(m.tets.size(), 0);
  // The vertex stars on one core, the outer faces and the copy of the tets
  // on the other: they read the mesh only, and fill separate members.
  tbb::parallel_invoke(
      [&] {
        std::vector<uint32_t> degree(m.positions.size(), 0);  // reserved: no regrowth
        for (const auto& t : m.tets)
          for (uint32_t v : t) ++degree[v];
        for (size_t v = 0; v < degree.size(); ++v) star_[v].reserve(degree[v]);
        for (uint32_t t = 0; t < m.tets.size(); ++t)
          for (uint32_t v : m.tets[t]) star_[v].push_back(t);
      },
      [&] {
        if (m.neighbors.size() == m.tets.size()) original_tets_ = m.tets;  // finish() updates the neighbours
        for (const BoundaryFace& bf : m.boundary) {
          Outer f;
          for (int k = 0; k < 3; ++k) f.v[k] = m.tets[bf.tet][kTetFace[bf.local][k]];
          f.record = bf;
          f.region = region[bf.tet];
          for (uint32_t v : f.v) outers_[v].push_back(static_cast<uint32_t>(outer_.size()));
          outer_.push_back(f);
        }
        find_input_corners();
      });
  // Every tet's short edges, found and sorted on every core (EdgeQueue).
  std::vector<std::vector<ShortEdge>> found(slices_of(m.tets.size()));
  for_slices(m.tets.size(), found.size(), [&](size_t begin, size_t end, size_t s) {
    ShortEdge e[6];
    for (size_t t = begin; t < end; ++t) found[s].insert(found[s].end(), e, e + short_edges_of(static_cast<uint32_t>(t), e));
  });
  std::vector<ShortEdge> all;
  for (const auto& f : found) all.insert(all.end(), f.begin(), f.end());
  tbb::parallel_sort(all.begin(), all.end(), [](const ShortEdge& x, const ShortEdge& y) { return y > x; });
  queue_.start(std::move(all));
}

// The tet's edges below the threshold (min_edge_mm, or min_edge_rel × its
// longest edge) into out, their count returned.
int Collapser::short_edges_of(uint32_t t, ShortEdge* out) const {
  const auto& tt = m_.tets[t];
  double len[6], longest = 0;
  for (int e = 0; e < 6; ++e) longest = std::max(longest, len[e] = length(tt[kEdge[e][0]], tt[kEdge[e][1]]));
  const double limit = std::max(o_.min_edge_mm, o_.min_edge_rel * longest);
  int n = 0;
  for (int e = 0; e < 6; ++e)
    if (len[e] < limit) {
      const uint32_t a = std::min(tt[kEdge[e][0]], tt[kEdge[e][1]]);
      const uint32_t b = std::max(tt[kEdge[e][0]], tt[kEdge[e][1]]);
      out[n++] = {len[e], a, b};
    }
  return n;
}

void Collapser::push_short_edges_of(uint32_t t) {
  ShortEdge e[6];
  for (int k = 0, n = short_edges_of(t, e); k < n; ++k) queue_.push(e[k]);
}

// The queue's entry e names the edge it was queued for. No vertex moves
// here, so an edge keeps its length; an entry whose ends are now that far
// apart is stale: its edge gone, and a later split reused a vertex id (an
// edit the small-angle pass undid queued it). The entry's edge is tried even
// if the tets around it changed since (the threshold relative to their
// longest edge is not re-read): those retries are what left no face below 1°
// in TetEditCollapseAngles.
bool Collapser::is_queued_edge(const ShortEdge& e) const {
  return length(e.a, e.b) == e.length && edge_exists(e.a, e.b);
}

bool Collapser::edge_exists(uint32_t a, uint32_t b) const {
  for (uint32_t t : star_[a])
    if (has(m_.tets[t], b)) return true;
  return false;
}

// The regions around a are those around the edge: a stays on its interface
// (or curve of interfaces), or inside its region.
bool Collapser::regions_stay(uint32_t a, uint32_t b) const {
  std::vector<uint32_t> at_a, at_ab;
  for (uint32_t t : star_[a]) {
    at_a.push_back(region_[t]);
    if (has(m_.tets[t], b)) at_ab.push_back(region_[t]);
  }
  for (auto* v : {&at_a, &at_ab}) {
    std::sort(v->begin(), v->end());
    v->erase(std::unique(v->begin(), v->end()), v->end());
  }
  return at_a == at_ab;
}

// An outer vertex moves only along an outer edge, inside its one input
// triangle or along the edge between its two; or, off the input's corners,
// by planes: anywhere in the one plane (of one label) of its input
// triangles, along the crease between two (collapse_planes.cpp; see the header).
bool Collapser::outer_stays(uint32_t a, uint32_t b) const {
  if (outers_[a].empty()) return true;
  std::vector<uint32_t> inputs, across;  // input triangles at a; those of the faces at ab
  for (uint32_t f : outers_[a]) {
    const Outer& of = outer_[f];
    inputs.push_back(of.record.input_face);
    if (of.v[0] == b || of.v[1] == b || of.v[2] == b) across.push_back(of.record.input_face);
  }
  std::sort(inputs.begin(), inputs.end());
  inputs.erase(std::unique(inputs.begin(), inputs.end()), inputs.end());
  if (across.size() != 2) return false;  // ab is not an outer edge (or not a manifold one)
  if (inputs.size() == 1) return keeps_input_covered(a, b);
  const bool edge = inputs.size() == 2 && across[0] != across[1];
  return (edge || planes_allow(a, inputs, across)) && keeps_input_covered(a, b);
}

// The alive outer face (v, x, y), as an index into outer_, or -1.
int32_t Collapser::outer_face(uint32_t v, uint32_t x, uint32_t y) const {
  for (uint32_t f : outers_[v]) {
    const auto& w = outer_[f].v;
    if ((w[0] == x || w[1] == x || w[2] == x) && (w[0] == y || w[1] == y || w[2] == y))
      return static_cast<int32_t>(f);
  }
  return -1;
}

// The tet other than t with face (v, x, y), or -1.
int32_t Collapser::tet_across(uint32_t t, uint32_t v, uint32_t x, uint32_t y) const {
  for (uint32_t u : star_[v])
    if (u != t && has(m_.tets[u], x) && has(m_.tets[u], y)) return static_cast<int32_t>(u);
  return -1;
}

// A tet (a, b, y, z) the collapse removes joins its faces (a, y, z) and
// (b, y, z) into one. When one of them is outer, the tet across the other
// bounds the outer face afterwards: it must be of the face's region. Else an
// outer face lands on a part of another label, though the surface, the
// regions at a and every tet pass the other rules (a on the loop where two
// regions meet the outer surface, the removed tet and the one across of two
// regions: fandisk at 4 patches with the small-angle pass; the test
// TetEditCollapseOuter). Both outer: the link condition refuses.
bool Collapser::outer_owners_stay(uint32_t a, uint32_t b) const {
  for (uint32_t t : star_[a]) {
    const auto& tt = m_.tets[t];
    if (!has(tt, b)) continue;
    std::array<uint32_t, 2> o{};
    int n = 0;
    for (uint32_t w : tt)
      if (w != a && w != b) o[n++] = w;
    const int32_t fa = outer_face(a, o[0], o[1]), fb = outer_face(b, o[0], o[1]);
    if ((fa < 0) == (fb < 0)) continue;
    const int32_t heir = fa >= 0 ? tet_across(t, b, o[0], o[1]) : tet_across(t, a, o[0], o[1]);
    const uint32_t region = outer_[static_cast<size_t>(fa >= 0 ? fa : fb)].region;
    if (heir < 0 || region_[static_cast<size_t>(heir)] != region) return false;
  }
  return true;
}

namespace {

// A tet face through one vertex, for pairing with the face across.
struct SideFace {
  Key k;
  uint32_t region;
  Vec3 n;  // 2 · area · n_out
  bool moved;
  bool operator<(const SideFace& o) const { return k < o.k; }
};

// An interface face as its inside region sees it: n_out unit.
struct InterfaceFace {
  uint32_t inside, outside;
  Vec3 n;
  bool moved;
};

// The tet faces given (each listed from both sides), paired by corners:
// those between two regions, once each.
std::vector<InterfaceFace> interface_faces(std::vector<SideFace>& faces) {
  std::stable_sort(faces.begin(), faces.end());
  std::vector<InterfaceFace> out;
  for (size_t i = 0; i + 1 < faces.size(); ++i) {
    const SideFace &f = faces[i], &g = faces[i + 1];
    if (f.k != g.k || f.region == g.region) continue;
    Vec3 n = f.n;
    if (!normalize(n)) n = {0, 0, 0};  // a flat face: no plane, asked about if moved
    out.push_back({f.region, g.region, n, f.moved || g.moved});
  }
  return out;
}

// Whether an interface face's plane (its unit normal, out of its region) is
// one an interface face between the same regions had: a collapse within a
// flat interface (a trim's cut, stage 4's planes) changes no normal there.
// 1e-9 rad holds the rounding of the cut points on a face of 1 µm.
bool known_plane(const InterfaceFace& f, const std::vector<InterfaceFace>& before) {
  if (dot(f.n, f.n) == 0) return false;
  for (const InterfaceFace& g : before) {
    const bool same = g.inside == f.inside && g.outside == f.outside;
    if (!same && !(g.inside == f.outside && g.outside == f.inside)) continue;
    if ((same ? dot(f.n, g.n) > 0 : dot(f.n, g.n) < 0) && norm(cross(f.n, g.n)) <= 1e-9) return true;
  }
  return false;
}

}  // namespace

// The faces at b after the collapse that a tet with a new corner has, paired
// with the tet across: those between two regions go to the caller's check,
// unless their plane is one of the interface faces at a before (the
// collapse changes no clearance there: the caller may refuse the faces of a
// cut along a plane that slides, d in it, which its clearance rule does not
// know).
bool Collapser::interfaces_accepted(uint32_t a, uint32_t b) const {
  if (!interface_ok_ || star_[a].empty()) return true;
  // The faces paired below are those of the tets at a and b: of one region
  // all, none is an interface face (most of the edges the carving's cuts
  // leave inside a part).
  const uint32_t r = region_[star_[a][0]];
  auto of_r = [&](uint32_t t) { return region_[t] == r; };
  if (std::all_of(star_[a].begin(), star_[a].end(), of_r) && std::all_of(star_[b].begin(), star_[b].end(), of_r))
    return true;
  auto add = [&](std::vector<SideFace>& faces, const std::array<uint32_t, 4>& tt, uint32_t region,
                 uint32_t w, bool moved) {
    for (int f = 0; f < 4; ++f) {
      const uint32_t x = tt[kTetFace[f][0]], y = tt[kTetFace[f][1]], z = tt[kTetFace[f][2]];
      if (x != w && y != w && z != w) continue;
      const Vec3& p = m_.positions[x];
      faces.push_back({key(x, y, z), region, cross(sub(m_.positions[y], p), sub(m_.positions[z], p)), moved});
    }
  };
  std::vector<SideFace> after, before;
  for (uint32_t t : star_[b])
    if (!has(m_.tets[t], a)) add(after, m_.tets[t], region_[t], b, false);
  for (uint32_t t : star_[a]) {
    add(before, m_.tets[t], region_[t], a, false);
    std::array<uint32_t, 4> tt = m_.tets[t];
    if (has(tt, b)) continue;
    for (uint32_t& w : tt)
      if (w == a) w = b;
    add(after, tt, region_[t], b, true);
  }
  const std::vector<InterfaceFace> old = interface_faces(before);
  for (const InterfaceFace& f : interface_faces(after)) {
    if (!f.moved || known_plane(f, old)) continue;
    if (dot(f.n, f.n) == 0 || !interface_ok_(f.inside, f.outside, f.n)) return false;
  }
  return true;
}

// The rules are pure tests of the mesh as it is, so their order changes only
// the time: cheapest and most refusing first. The link condition cost about
// 30 µs a call when it sorted each link (collapse_links.cpp reads each star
// once now) against 0.5 µs for stays_positive, which
// refuses 9 in 10 candidates: tested last, it took the collapse step on the
// coarse elephant at 200k tets from 4.7 s to 1.5 s, with the same collapses.
bool Collapser::try_collapse(uint32_t a, uint32_t b) {
  if (!regions_stay(a, b) || !outer_stays(a, b) || !outer_owners_stay(a, b) || !stays_positive(a, b) ||
      !interfaces_accepted(a, b) || !links_stay(a, b))
    return false;
  apply(a, b);
  return true;
}

void Collapser::apply(uint32_t a, uint32_t b) {
  auto drop = [](std::vector<uint32_t>& list, uint32_t x) {
    list.erase(std::remove(list.begin(), list.end(), x), list.end());
  };
  for (uint32_t t : star_[a]) {
    auto& tt = m_.tets[t];
    if (has(tt, b)) {
      dead_[t] = 1;
      ++result.removed_tets;
      for (uint32_t w : tt)
        if (w != a) drop(star_[w], t);
      continue;
    }
    for (uint32_t& w : tt)
      if (w == a) w = b;
    star_[b].push_back(t);
  }
  for (uint32_t f : outers_[a]) {
    Outer& of = outer_[f];
    if (of.v[0] == b || of.v[1] == b || of.v[2] == b) {
      of.alive = false;
      for (uint32_t w : of.v)
        if (w != a) drop(outers_[w], f);
      continue;
    }
    for (uint32_t& w : of.v)
      if (w == a) w = b;
    outers_[b].push_back(f);
  }
  star_[a].clear();
  outers_[a].clear();
  ++result.collapsed;
  changed_at(b);
}

Status Collapser::run(Context& ctx) {
  if (Status s = drain(ctx); !s) return s;
  if (Status s = collapse_flat_faces(ctx); !s) return s;
  if (Status s = drain(ctx); !s) return s;  // the short edges at the survivors
  if (Status s = remove_small_angles(ctx); !s) return s;
  if (o_.ends_elsewhere)
    if (Status s = collapse_ends_elsewhere(ctx); !s) return s;
  result.refused = short_edges_left();
  return {};
}

// The distinct edges of alive tets still below the threshold (each drain
// counts the ones it refuses again), read on every core in slices.
size_t Collapser::short_edges_left() const {
  std::vector<std::vector<std::pair<uint32_t, uint32_t>>> found(slices_of(m_.tets.size()));
  for_slices(m_.tets.size(), found.size(), [&](size_t begin, size_t end, size_t s) {
    ShortEdge e[6];
    for (size_t t = begin; t < end; ++t)
      if (!dead_[t])
        for (int k = 0, n = short_edges_of(static_cast<uint32_t>(t), e); k < n; ++k) found[s].push_back({e[k].a, e[k].b});
  });
  std::vector<std::pair<uint32_t, uint32_t>> out;
  for (const auto& f : found) out.insert(out.end(), f.begin(), f.end());
  std::sort(out.begin(), out.end());
  return static_cast<size_t>(std::unique(out.begin(), out.end()) - out.begin());
}

// An edge queued again (by every change at a tet that has it) and refused
// is not tried again until something changed: a refused try, undone flips
// included, leaves the mesh as it was, so it would be refused again. A
// change counts from changes_, which every edit and every undone flip
// advances. On scaling-elephant-1200k 5.6 M entries were popped for 0.3 M
// tries.
Status Collapser::drain(Context& ctx) {
  size_t steps = 0;
  ShortEdge refused{-1, kPad, kPad};
  uint64_t refused_at = 0;
  while (!queue_.empty()) {
    if (++steps % 4096 == 0)
      if (Status s = ctx.check(); !s) return s;
    const ShortEdge e = queue_.pop();
    if (e.a == refused.a && e.b == refused.b && e.length == refused.length && changes_ == refused_at) continue;
    if (!is_queued_edge(e)) continue;  // gone with an earlier collapse, or stale
    ++result.short_edges;
    if (!try_collapse(e.a, e.b) && !try_collapse(e.b, e.a) && o_.flips && e.length < o_.min_edge_mm &&
        !try_unblocked(e.a, e.b))
      try_unblocked(e.b, e.a);
    if (!is_queued_edge(e)) continue;
    refused = e, refused_at = changes_;
  }
  return {};
}

// A face's corners collinear at float32's precision (STL, 3MF): rounded to
// float, one corner lies within a float step (FLT_EPSILON x the largest
// coordinate) of the line through the others. The delivery check's exact
// zero-area test (delivery.cpp) on the file's values depends on which corner
// its cross product starts from; this margin covers every start.
bool Collapser::flat_in_float32(const std::array<uint32_t, 3>& v) const {
  std::array<Vec3, 3> x;
  double largest = 0;
  for (int k = 0; k < 3; ++k)
    for (int c = 0; c < 3; ++c) {
      x[k][c] = static_cast<double>(static_cast<float>(m_.positions[v[k]][c]));
      largest = std::max(largest, std::fabs(x[k][c]));
    }
  const double longest = std::max({norm(sub(x[1], x[0])), norm(sub(x[2], x[1])), norm(sub(x[0], x[2]))});
  const double twice_area = norm(cross(sub(x[1], x[0]), sub(x[2], x[0])));
  return twice_area <= std::numeric_limits<float>::epsilon() * largest * longest;
}

// One flat face: its corner with the widest angle (the one between the other
// two, opposite the longest edge) onto the nearer of them, else any corner
// onto any other. Such a corner is typically a Steiner point TetGen put on an
// input edge; outer_stays lets it move only along that edge (or inside its one
// input triangle), so the outer surface stays the input's.
bool Collapser::collapse_flat(std::array<uint32_t, 3> v) {
  auto opposite = [&](int k) { return length(v[(k + 1) % 3], v[(k + 2) % 3]); };
  int mid = 0;
  for (int k = 1; k < 3; ++k)
    if (opposite(k) > opposite(mid)) mid = k;
  std::swap(v[0], v[mid]);
  if (length(v[0], v[2]) < length(v[0], v[1])) std::swap(v[1], v[2]);
  const int order[6][2] = {{0, 1}, {0, 2}, {1, 0}, {1, 2}, {2, 0}, {2, 1}};
  for (const auto& o : order)
    if (edge_exists(v[o[0]], v[o[1]]) && try_collapse(v[o[0]], v[o[1]])) return true;
  return false;
}

// The part faces (outer, and interfaces between two regions) whose corners
// are collinear in float32, as corner triples.
std::vector<std::array<uint32_t, 3>> Collapser::flat_part_faces() const {
  std::vector<std::array<uint32_t, 3>> out;
  for (const Outer& of : outer_)
    if (of.alive && flat_in_float32(of.v)) out.push_back(of.v);
  // The alive tets' flat faces, with their regions (flatness is the sorted
  // corners', so both copies of a face are in or out; few are flat), among
  // the faces whose corners are all at two regions (the others are no
  // interface). Read on every core in slices; the sort makes the list the
  // serial one.
  const std::vector<char> on = surface_vertices();
  std::vector<std::vector<std::pair<Key, uint32_t>>> found(slices_of(m_.tets.size()));
  for_slices(m_.tets.size(), found.size(), [&](size_t begin, size_t end, size_t s) {
    for (size_t t = begin; t < end; ++t) {
      if (dead_[t]) continue;
      const auto& tt = m_.tets[t];
      for (int f = 0; f < 4; ++f) {
        const Key k = key(tt[kTetFace[f][0]], tt[kTetFace[f][1]], tt[kTetFace[f][2]]);
        if (all_on(on, kOnInterface, k[0], k[1], k[2]) && flat_in_float32({k[0], k[1], k[2]}))
          found[s].push_back({k, region_[t]});
      }
    }
  });
  std::vector<std::pair<Key, uint32_t>> faces;
  for (const auto& f : found) faces.insert(faces.end(), f.begin(), f.end());
  std::sort(faces.begin(), faces.end());
  for (size_t i = 0; i + 1 < faces.size(); ++i)
    if (faces[i].first == faces[i + 1].first && faces[i].second != faces[i + 1].second) {
      const Key& k = faces[i].first;
      out.push_back({k[0], k[1], k[2]});
    }
  return out;
}

// At each vertex: kOnOuter when an alive outer face has it, kOnInterface
// when its tets are of two regions or more. A part face (outer, or between
// two regions) has its three corners on one of the two; the scans for part
// faces read only faces whose corners all are, some 10 % of a fine mesh's
// (they were a quarter of lion-1.2M's stage 4). Read on every core.
std::vector<char> Collapser::surface_vertices() const {
  std::vector<char> on(m_.positions.size(), kOnOuter | kOnInterface);
  if (scan_every_face) return on;
  for_slices(on.size(), slices_of(on.size()), [&](size_t begin, size_t end, size_t) {
    for (size_t v = begin; v < end; ++v) {
      char bits = outers_[v].empty() ? 0 : kOnOuter;
      for (uint32_t t : star_[v])
        if (region_[t] != region_[star_[v][0]]) {
          bits |= kOnInterface;
          break;
        }
      on[v] = bits;
    }
  });
  return on;
}

// Part faces of zero area in float32 are made by vertices that double keeps
// apart: such a face's corners are collapsed whatever the edge lengths, under
// the same rules, until none is left or none can go (a few rounds at most).
Status Collapser::collapse_flat_faces(Context& ctx) {
  for (int round = 0; round < 4; ++round) {
    if (Status s = ctx.check(); !s) return s;
    const std::vector<std::array<uint32_t, 3>> flat = flat_part_faces();
    size_t made = 0;
    for (const auto& v : flat) made += collapse_flat(v);
    if (made == 0) break;
  }
  return {};
}

}  // namespace detail

Result<CollapseResult> collapse_short_edges(TetMesh& mesh, std::vector<uint32_t>& tet_region,
                                            const CollapseOptions& options, Context& ctx,
                                            const InterfaceFaceCheck& interface_ok) {
  if (tet_region.size() != mesh.tets.size())
    return make_error(ErrorCode::kInvalidOption, "collapse: tet_region has " +
                                                     std::to_string(tet_region.size()) + " entries for " +
                                                     std::to_string(mesh.tets.size()) + " tets");
  if (!(options.min_edge_mm >= 0) || !(options.min_edge_rel >= 0 && options.min_edge_rel < 0.5))
    return make_error(ErrorCode::kInvalidOption, "collapse: min_edge_mm must be >= 0, min_edge_rel in [0, 0.5)");
  if (!(options.min_angle_deg >= 0 && options.min_angle_deg < 30))
    return make_error(ErrorCode::kInvalidOption, "collapse: min_angle_deg must be in [0, 30)");
  detail::Collapser c(mesh, tet_region, options, interface_ok);
  if (Status s = c.run(ctx); !s) return s.error();
  if (c.result.collapsed == 0) return c.result;
  if (Status s = c.finish(); !s) return s.error();
  return c.result;
}

}  // namespace volseg::tet_edit
