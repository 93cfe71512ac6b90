// The collapse step's last pass (tet_edit/collapse.h): part faces with an
// angle below min_angle_deg. After the short edges have gone, what stage 4's
// exact cuts still leave are needles (an edge of 2-20 µm against edges of a
// millimetre: above the length threshold, but a face of 0.1-1°) and caps (a
// corner within a fraction of a percent of the opposite edge, no short edge),
// nearly all on interfaces (docs/method-extraction.md, "Collapse"). Each is
// removed by a local edit made through the collapse's own rules (link
// condition, regions, outer surface, positive and not flat, the caller's
// interface check), and kept only when it leaves fewer poor faces around it.
#include <algorithm>
#include <cmath>

#include "tet_edit/collapser.h"

namespace volseg::tet_edit::detail {

// Face (x, y, z) of alive tet t is a part face: on the outer surface (no tet
// across) or between two regions.
bool Collapser::part_face(uint32_t t, uint32_t x, uint32_t y, uint32_t z) const {
  for (uint32_t u : star_[x])
    if (u != t && has(m_.tets[u], y) && has(m_.tets[u], z)) return region_[u] != region_[t];
  return true;
}

// How poor a face is: 0 when its angles reach min_angle_deg and its edges
// min_edge_mm; else 1 + the fraction of min_angle_deg its least angle lacks
// (2 for an edge below min_edge_mm).
double Collapser::poorness(uint32_t x, uint32_t y, uint32_t z) const {
  const Vec3 &p = m_.positions[x], &q = m_.positions[y], &r = m_.positions[z];
  const std::array<Vec3, 3> e{sub(r, q), sub(p, r), sub(q, p)};  // opposite each corner
  const double min_sq = o_.min_edge_mm * o_.min_edge_mm;
  for (int k = 0; k < 3; ++k)
    if (dot(e[k], e[k]) < min_sq) return 2;
  const double limit = angle_limit_, tan_limit = tan_limit_;
  // The least angle, opposite the shortest edge, has sine 2 area / (the two
  // longer edges' product): most faces pass this without a root.
  std::array<double, 3> sq{dot(e[0], e[0]), dot(e[1], e[1]), dot(e[2], e[2])};
  std::sort(sq.begin(), sq.end());
  const Vec3 n = cross(e[0], e[1]);
  if (dot(n, n) >= sin_limit_ * sin_limit_ * sq[1] * sq[2]) return 0;
  double least = limit;
  for (int k = 0; k < 3; ++k) {
    // The angle at corner k, between the edges leaving it: below the limit
    // only where it is acute with |u × w| < tan(limit) u · w.
    const Vec3 u = e[(k + 2) % 3], w = sub(Vec3{0, 0, 0}, e[(k + 1) % 3]);
    const double c = dot(u, w), s = norm(cross(u, w));
    if (c > 0 && s < tan_limit * c) least = std::min(least, std::atan2(s, c));
  }
  return least < limit ? 1 + (limit - least) / limit : 0;
}

// The poor part faces among the faces of the tets at verts: how many, and
// their poorness summed.
Collapser::Poor Collapser::poor_faces_at(const std::vector<uint32_t>& verts) const {
  std::vector<std::pair<Key, uint32_t>> faces;  // each face once, with a tet that has it
  for (uint32_t v : verts)
    for (uint32_t t : star_[v])
      for (int f = 0; f < 4; ++f) {
        const auto& tt = m_.tets[t];
        faces.push_back({key(tt[kTetFace[f][0]], tt[kTetFace[f][1]], tt[kTetFace[f][2]]), t});
      }
  std::sort(faces.begin(), faces.end());
  Poor sum;
  for (size_t i = 0; i < faces.size(); ++i) {
    if (i > 0 && faces[i].first == faces[i - 1].first) continue;
    const Key& k = faces[i].first;
    const double p = poorness(k[0], k[1], k[2]);
    if (p > 0 && part_face(faces[i].second, k[0], k[1], k[2])) ++sum.count, sum.poorness += p;
  }
  return sum;
}

// Every poor part face (an angle below min_angle_deg) once, sorted. A face
// whose corners no edit has changed since round `since` (edited_: an edit
// marks every corner of the tets it leaves at its vertex) is as poor and as
// much a part face as at the last scan: such faces are kept from `before`,
// and only the tets with an edited corner are read again. Same list as a
// full scan, which since 0 is (4.8 M faces at 1.2 M tets, nine times); the
// reading runs on every core in slices merged in order.
std::vector<Key> Collapser::poor_part_faces(uint32_t since, const std::vector<Key>& before) const {
  auto edited = [&](uint32_t v) { return since > 0 && edited_[v] >= since; };
  // A full scan reads only the faces whose corners are all on a part's
  // surface (surface_vertices); a later one reads few tets, unfiltered.
  const std::vector<char> on = since == 0 ? surface_vertices() : std::vector<char>();
  auto on_surface = [&](uint32_t x, uint32_t y, uint32_t z) {
    return on.empty() || all_on(on, kOnOuter | kOnInterface, x, y, z);
  };
  std::vector<std::vector<Key>> found(slices_of(m_.tets.size()));
  for_slices(m_.tets.size(), found.size(), [&](size_t begin, size_t end, size_t s) {
    for (size_t t = begin; t < end; ++t) {
      const auto& tt = m_.tets[t];
      if (dead_[t] || (since > 0 && !edited(tt[0]) && !edited(tt[1]) && !edited(tt[2]) && !edited(tt[3])))
        continue;
      for (int f = 0; f < 4; ++f) {
        const uint32_t x = tt[kTetFace[f][0]], y = tt[kTetFace[f][1]], z = tt[kTetFace[f][2]];
        if (on_surface(x, y, z) && poorness(x, y, z) > 0 &&
            part_face(static_cast<uint32_t>(t), x, y, z))
          found[s].push_back(key(x, y, z));
      }
    }
  });
  std::vector<Key> out;
  if (since > 0)
    for (const Key& k : before)
      if (!edited(k[0]) && !edited(k[1]) && !edited(k[2])) out.push_back(k);
  for (const auto& f : found) out.insert(out.end(), f.begin(), f.end());
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

bool Collapser::face_alive(const std::array<uint32_t, 3>& v) const {
  for (uint32_t t : star_[v[0]])
    if (has(m_.tets[t], v[1]) && has(m_.tets[t], v[2])) return true;
  return false;
}

// Splits edge (a, b) at p (on it): every tet at the edge becomes two, the
// one with b replaced by the new vertex in place, the one with a replaced
// appended (same region and label; replacing a corner by a point of its edge
// keeps the orientation). Outer faces at the edge split alike, keeping their
// record. Returns the new vertex.
uint32_t Collapser::split_edge(uint32_t a, uint32_t b, const Vec3& p) {
  const uint32_t s = static_cast<uint32_t>(m_.positions.size());
  m_.positions.push_back(p);
  input_corner_.push_back(0);
  edited_.push_back(edit_round_);
  stamp_.push_back(++changes_);
  star_.emplace_back();
  outers_.emplace_back();
  auto drop = [](std::vector<uint32_t>& list, uint32_t x) {
    list.erase(std::remove(list.begin(), list.end(), x), list.end());
  };
  std::vector<uint32_t> ring;
  for (uint32_t t : star_[a])
    if (has(m_.tets[t], b)) ring.push_back(t);
  const bool labels = m_.tet_labels.size() == m_.tets.size();
  for (uint32_t t : ring) {
    std::array<uint32_t, 4> child = m_.tets[t];
    for (uint32_t& w : child)
      if (w == a) w = s;
    for (uint32_t& w : m_.tets[t])
      if (w == b) w = s;
    const uint32_t c = static_cast<uint32_t>(m_.tets.size());
    m_.tets.push_back(child);
    region_.push_back(region_[t]);
    if (labels) m_.tet_labels.push_back(m_.tet_labels[t]);
    dead_.push_back(0);
    drop(star_[b], t);
    star_[s].push_back(t);
    for (uint32_t w : child) star_[w].push_back(c);
  }
  std::vector<uint32_t> faces;
  for (uint32_t f : outers_[a])
    if (has({outer_[f].v[0], outer_[f].v[1], outer_[f].v[2], kPad}, b)) faces.push_back(f);
  for (uint32_t f : faces) {
    Outer child = outer_[f];
    for (uint32_t& w : child.v)
      if (w == a) w = s;
    for (uint32_t& w : outer_[f].v)
      if (w == b) w = s;
    const uint32_t c = static_cast<uint32_t>(outer_.size());
    faces_of_input_[input_slot(child.record.input_face)].push_back(c);  // a record of a face as the pass started
    outer_.push_back(child);
    drop(outers_[b], f);
    outers_[s].push_back(f);
    for (uint32_t w : child.v) outers_[w].push_back(c);
  }
  return s;
}

// Runs op (an edit that either changes nothing and returns false, or may have
// changed the mesh) and keeps its change only when it leaves fewer poor part
// faces among the faces at verts than there were, or as many but less poor
// (by 0.05: 5 % of min_angle_deg on one face), so every kept edit lowers
// (count, poorness) and the pass ends.
template <class Op>
bool Collapser::improving(const std::vector<uint32_t>& verts, Op op) {
  Journal j = save(verts);
  open_.push_back(&j);
  const Poor before = poor_faces_at(verts);
  bool keep = false;
  if (op()) {
    const Poor after = poor_faces_at(verts);
    keep = after.count < before.count || (after.count == before.count && after.poorness < before.poorness - 0.05);
  }
  open_.pop_back();
  if (keep) return true;
  restore(j);
  return false;
}

// A cap (x, y, z): its corner opposite the longest edge has its foot well
// inside that edge (its angle obtuse). The edge is flipped through the
// corner (split at the foot, the new vertex collapsed onto the corner), or
// else the corner moved onto its foot (the same split, the corner collapsed
// onto the new vertex: it moves by its small height). Either collapse is
// tried after flips too when only a few tets turning over refuse it
// (collapse_edge): on the DIP switch's interfaces most caps left were
// refused that way.
bool Collapser::fix_cap(const std::array<uint32_t, 3>& v, int c) {
  const uint32_t corner = v[c], a = v[(c + 1) % 3], b = v[(c + 2) % 3];
  const Vec3 &pa = m_.positions[a], &pb = m_.positions[b], &pc = m_.positions[corner];
  const Vec3 ab = sub(pb, pa);
  const double t = dot(sub(pc, pa), ab) / dot(ab, ab);
  if (!(t > 0.01 && t < 0.99) || dot(sub(pa, pc), sub(pb, pc)) >= 0) return false;
  const Vec3 foot = add(pa, scale(ab, t));
  return improving({a, b, corner}, [&] { return collapse_edge(split_edge(a, b, foot), corner); }) ||
         improving({a, b, corner}, [&] { return collapse_edge(corner, split_edge(a, b, foot)); });
}

// The collapses tried for a poor face after fix_cap, as (from, to) edges
// taken both ways: its own edges, shortest first, then the edges from its
// corners to other vertices within four times its least altitude, shortest
// first (a cut point a few µm from an old vertex the cut passed by, whose
// collapse the face's own edges wait for).
std::vector<std::pair<uint32_t, uint32_t>> Collapser::collapse_candidates(const std::array<uint32_t, 3>& v) const {
  std::array<double, 3> opposite{};
  for (int k = 0; k < 3; ++k) opposite[k] = length(v[(k + 1) % 3], v[(k + 2) % 3]);
  std::array<int, 3> by_length{0, 1, 2};
  std::sort(by_length.begin(), by_length.end(), [&](int i, int j) { return opposite[i] < opposite[j]; });
  std::vector<std::pair<uint32_t, uint32_t>> out;
  for (int k : by_length) out.push_back({v[(k + 1) % 3], v[(k + 2) % 3]});
  const double twice_area = norm(cross(sub(m_.positions[v[1]], m_.positions[v[0]]),
                                       sub(m_.positions[v[2]], m_.positions[v[0]])));
  const double reach = 4 * twice_area / opposite[by_length[2]];
  std::vector<std::pair<double, std::pair<uint32_t, uint32_t>>> near;
  for (uint32_t p : v)
    for (uint32_t t : star_[p])
      for (uint32_t w : m_.tets[t])
        if (w != v[0] && w != v[1] && w != v[2] && length(p, w) <= reach)
          near.push_back({length(p, w), {std::min(p, w), std::max(p, w)}});
  std::sort(near.begin(), near.end());
  near.erase(std::unique(near.begin(), near.end()), near.end());
  for (const auto& n : near) out.push_back(n.second);
  return out;
}

// One poor face: fix_cap, else the first improving collapse of the candidates.
bool Collapser::fix_poor_face(const std::array<uint32_t, 3>& v) {
  std::array<double, 3> opposite{};
  for (int k = 0; k < 3; ++k) opposite[k] = length(v[(k + 1) % 3], v[(k + 2) % 3]);
  const int c = static_cast<int>(std::max_element(opposite.begin(), opposite.end()) - opposite.begin());
  if (fix_cap(v, c)) return true;
  const auto candidates = collapse_candidates(v);
  for (const auto& [p, q] : candidates)
    if (improving({p, q}, [&, p = p, q = q] { return collapse_edge(p, q); }) ||
        improving({p, q}, [&, p = p, q = q] { return collapse_edge(q, p); }))
      return true;
  return contract_at_midpoint(candidates.front().first, candidates.front().second);
}

// The face's shortest edge (p, q) contracted onto its midpoint: split there,
// then both ends collapsed onto the new vertex, each under every rule. Each
// end moves by half the edge, so the faces around tilt half as much as with
// either end collapsed onto the other: on the elephant's interfaces, needles
// whose short-edge collapse the plan's clearance check refused both ways
// (the faces beside the needle tilt past the clearance), most of what the
// pass left. Only off the outer surface: the midpoint, rounded, is not
// exactly on an outer edge, and it stays.
bool Collapser::contract_at_midpoint(uint32_t p, uint32_t q) {
  if (!outers_[p].empty() || !outers_[q].empty()) return false;
  const Vec3 mid = scale(add(m_.positions[p], m_.positions[q]), 0.5);
  return improving({p, q}, [&] {
    const uint32_t s = split_edge(p, q, mid);
    return collapse_edge(p, s) && collapse_edge(q, s);
  });
}

// Rounds over the poor part faces until a round makes no edit (eight at most),
// with the short edges the edits queued drained after each.
Status Collapser::remove_small_angles(Context& ctx) {
  if (!(o_.min_angle_deg > 0)) return {};
  std::vector<Key> faces;
  for (int round = 0; round < 8; ++round) {
    if (Status s = ctx.check(); !s) return s;
    // A face that no edit could fix is tried again only when an edit (or an
    // attempt) since the last round changed a tet at one of its corners.
    const uint32_t since = static_cast<uint32_t>(round);
    faces = poor_part_faces(since, faces);
    if (round == 0) result.small_angle_faces = faces.size();
    edit_round_ = since + 1;
    auto retry = [&](const Key& f) {
      return since == 0 || edited_[f[0]] >= since || edited_[f[1]] >= since || edited_[f[2]] >= since;
    };
    size_t made = 0;
    for (const Key& f : faces)
      if (retry(f) && face_alive(f) && fix_poor_face(f)) ++made;
    result.angle_edits += made;
    if (Status s = drain(ctx); !s) return s;
    if (made == 0) break;
  }
  result.small_angle_left = poor_part_faces(0, {}).size();
  return {};
}

}  // namespace volseg::tet_edit::detail
