#include "tet_edit/plane_cut.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <string>
#include <unordered_map>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "detail/vec3_ops.h"

namespace volseg::tet_edit {
namespace {

using Edge = std::array<uint32_t, 2>;
constexpr uint32_t kNone = 0xFFFFFFFFu;
constexpr int kTetEdge[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};

template <class T>
int position(const std::array<T, 4>& t, T v) {
  for (int i = 0; i < 4; ++i)
    if (t[i] == v) return i;
  return -1;
}

}  // namespace

Result<PlaneCut> cut_region(TetMesh& m, std::vector<uint32_t>& tet_region, uint32_t region,
                            const Plane& plane, const FeatureSize& feature,
                            Context& ctx, const std::vector<uint32_t>* region_tets,
                            BoundaryIndex* boundary_index, CutScratch* scratch) {
  const double tol = feature.on_plane_mm;
  const double nn = dot(plane.normal, plane.normal);
  if (!(nn > 0) || !std::isfinite(nn)) {
    return make_error(ErrorCode::kInvalidOption, "cut plane has no normal");
  }
  if (tet_region.size() != m.tets.size() || m.neighbors.size() != m.tets.size()) {
    return make_error(ErrorCode::kInternal, "cut_region: " + std::to_string(tet_region.size()) +
                                                " regions and " +
                                                std::to_string(m.neighbors.size()) +
                                                " neighbour entries for " +
                                                std::to_string(m.tets.size()) + " tets");
  }
  const double inv = 1 / std::sqrt(nn);
  const Vec3 n{plane.normal[0] * inv, plane.normal[1] * inv, plane.normal[2] * inv};
  const size_t nt0 = m.tets.size(), nv0 = m.positions.size();
  PlaneCut out;
  // The region's tets: the caller's list (then only their vertices get a
  // side, in a map: no pass or allocation over the whole mesh), or a scan.
  std::vector<uint32_t> scanned;
  const bool local = region_tets != nullptr;
  if (!local) {
    for (uint32_t t = 0; t < nt0; ++t)
      if (tet_region[t] == region) scanned.push_back(t);
    region_tets = &scanned;
  }
  const std::vector<uint32_t>& mine = *region_tets;
  auto raw_side = [&](const Vec3& p) {
    return (p[0] - plane.anchor[0]) * n[0] + (p[1] - plane.anchor[1]) * n[1] +
           (p[2] - plane.anchor[2]) * n[2];
  };
  auto snapped = [&](double x) { return std::fabs(x) <= tol ? 0.0 : x; };  // on the plane, not moved
  std::optional<CutScratch> own_scratch;
  if (!scratch) scratch = &own_scratch.emplace();
  CutScratch& sc = *scratch;
  if (!local) {
    out.side.resize(nv0);
    for (size_t v = 0; v < nv0; ++v) out.side[v] = snapped(raw_side(m.positions[v]));
  } else {
    sc.side_known.begin(nv0);
    if (sc.side.size() < nv0) sc.side.resize(nv0);
    for (uint32_t t : mine)
      for (uint32_t v : m.tets[t])
        if (sc.side_known.insert(v)) sc.side[v] = snapped(raw_side(m.positions[v]));
  }
  auto side = [&](uint32_t v) { return local ? sc.side[v] : out.side[v]; };
  // A cut point within the minimum feature size of an edge end goes to that end.
  snap_crossings(m, mine, feature, side,
                           [&](uint32_t v) { (local ? sc.side[v] : out.side[v]) = 0; });
  sc.counted.begin(nv0);
  for (uint32_t t : mine)
    for (uint32_t v : m.tets[t])
      if (sc.counted.insert(v) && side(v) == 0 && raw_side(m.positions[v]) != 0) ++out.snapped;

  // Region edges crossing strictly, in one global order.
  std::vector<Edge> cut;
  for (uint32_t t : mine) {
    for (const auto& e : kTetEdge) {
      uint32_t a = m.tets[t][e[0]], b = m.tets[t][e[1]];
      const double sa = side(a), sb = side(b);
      if ((sa < 0 && sb > 0) || (sa > 0 && sb < 0)) cut.push_back({std::min(a, b), std::max(a, b)});
    }
  }
  std::sort(cut.begin(), cut.end(), [](const Edge& a, const Edge& b) {
    return a[0] != b[0] ? a[0] < b[0] : a[1] < b[1];
  });
  cut.erase(std::unique(cut.begin(), cut.end(),
                        [](const Edge& a, const Edge& b) { return a[0] == b[0] && a[1] == b[1]; }),
            cut.end());
  out.split_edges = cut.size();
  if (cut.empty()) return out;

  // Tets around each endpoint (any region: neighbours' tets are split too),
  // found by walking across the faces through the vertex from a region tet.
  sc.slotted.begin(nv0);
  if (sc.slot.size() < nv0) sc.slot.resize(nv0);
  uint32_t nslots = 0;
  for (const Edge& e : cut)
    for (uint32_t v : e)
      if (sc.slotted.insert(v)) sc.slot[v] = nslots++;
  auto slot_of = [&](uint32_t v) { return sc.slotted.has(v) ? sc.slot[v] : kNone; };
  std::vector<std::vector<uint32_t>> inc(nslots);
  {
    std::vector<uint32_t> seed(nslots, kNone);
    for (uint32_t t : mine)
      for (uint32_t v : m.tets[t])
        if (const uint32_t sl = slot_of(v); sl != kNone && seed[sl] == kNone) seed[sl] = t;
    for (const Edge& e : cut)
      for (uint32_t v : e) {
        std::vector<uint32_t>& star = inc[slot_of(v)];
        if (!star.empty()) continue;
        star.push_back(seed[slot_of(v)]);
        sc.in_star.begin(nt0);  // stars grow large where cuts meet
        sc.in_star.insert(star[0]);
        for (size_t i = 0; i < star.size(); ++i) {
          const uint32_t t = star[i];
          const int at = position(m.tets[t], v);
          for (int f = 0; f < 4; ++f) {
            if (f == at) continue;  // the face opposite v does not contain it
            const int32_t nb = m.neighbors[t][f];
            if (nb < 0 || !sc.in_star.insert(static_cast<uint32_t>(nb))) continue;
            star.push_back(static_cast<uint32_t>(nb));
          }
        }
        std::sort(star.begin(), star.end());  // index order, so the split order does not depend on the walk
      }
  }

  // Boundary records of the tets that may be split.
  std::optional<BoundaryIndex> own_records;
  if (!boundary_index) own_records.emplace(m);
  BoundaryIndex& records = boundary_index ? *boundary_index : *own_records;

  const bool labels = m.tet_labels.size() == nt0;
  StampSet& split = sc.split;  // the tets of before the cut that were split
  split.begin(nt0);
  std::vector<uint32_t> parents;  // the same, as a list
  std::vector<uint32_t> across;   // tets whose neighbour entry moved to a child
  std::vector<uint32_t> around;
  struct Halves {
    uint32_t t, c;  // t keeps u, its child c keeps v
    int iu, jv;     // local positions of u and v in t (c has the new vertex at iu, t at jv)
  };
  std::vector<Halves> halves;
  for (size_t ei = 0; ei < cut.size(); ++ei) {
    if (ei % 4096 == 0) {
      if (Status s = ctx.check(); !s) return s.error();
    }
    const uint32_t u = cut[ei][0], v = cut[ei][1];
    // The intersection point, always interpolated from the lower index.
    const double su = side(u), sv = side(v);
    const double lambda = su / (su - sv);
    const Vec3 &pu = m.positions[u], &pv = m.positions[v];
    const auto w = static_cast<uint32_t>(m.positions.size());
    m.positions.push_back({pu[0] + lambda * (pv[0] - pu[0]), pu[1] + lambda * (pv[1] - pu[1]),
                           pu[2] + lambda * (pv[2] - pu[2])});
    if (local) {
      if (sc.side.size() <= w) sc.side.resize(w + 1);
      sc.side[w] = 0;
      sc.side_known.insert(w);
    } else {
      out.side.push_back(0);
    }

    const auto& iu_list = inc[slot_of(u)];
    const auto& iv_list = inc[slot_of(v)];
    const auto& shorter = iu_list.size() <= iv_list.size() ? iu_list : iv_list;
    const uint32_t other = iu_list.size() <= iv_list.size() ? v : u;
    around.clear();
    for (uint32_t t : shorter)
      if (position(m.tets[t], other) >= 0) around.push_back(t);
    halves.clear();
    for (uint32_t t : around) {
      const int iu = position(m.tets[t], u), jv = position(m.tets[t], v);
      const auto c = static_cast<uint32_t>(m.tets.size());
      std::array<uint32_t, 4> child = m.tets[t];
      child[iu] = w;        // the new tet keeps v
      sc.journal.tet(m, t);
      m.tets[t][jv] = w;    // tet t keeps u
      m.tets.push_back(child);
      m.neighbors.push_back({-1, -1, -1, -1});
      tet_region.push_back(tet_region[t]);
      if (labels) m.tet_labels.push_back(m.tet_labels[t]);
      if (t < nt0 && split.insert(t)) parents.push_back(t);
      ++out.new_tets;
      // Neighbours, locally: the face opposite u (u's position holds the new
      // vertex in c) goes to c with its neighbour `opp`, whose entry now
      // names c; the new face joins t and c; the two faces through the edge
      // are halved with the ring's tets, below.
      sc.journal.neighbors(m, t);
      const int32_t opp = m.neighbors[t][iu];
      m.neighbors[c][iu] = opp;
      m.neighbors[c][jv] = static_cast<int32_t>(t);
      m.neighbors[t][iu] = static_cast<int32_t>(c);
      if (opp >= 0) {
        const auto xt = static_cast<uint32_t>(opp);
        sc.journal.neighbors(m, xt);
        const int back = position(m.neighbors[xt], static_cast<int32_t>(t));
        if (back < 0) {
          return make_error(ErrorCode::kInternal, "plane cut: tet " + std::to_string(opp) +
                                                      " across face " + std::to_string(iu) +
                                                      " of tet " + std::to_string(t) +
                                                      " does not list it back");
        }
        m.neighbors[xt][back] = static_cast<int32_t>(c);
        across.push_back(xt);
      }
      halves.push_back({t, c, iu, jv});
      // Incidence: v now belongs to c instead of t; the other two vertices to both.
      auto& lv = inc[slot_of(v)];
      std::replace(lv.begin(), lv.end(), t, c);
      for (int k = 0; k < 4; ++k) {
        if (k == iu || k == jv) continue;
        uint32_t x = child[k];
        if (const uint32_t sl = x < nv0 ? slot_of(x) : kNone; sl != kNone) inc[sl].push_back(c);
      }
      // Local face k of a child lies in face k of its parent, except the new
      // face between the two (face iu of t, face jv of c).
      if (t < records.head.size() && records.head[t] != BoundaryIndex::kEnd) {
        std::vector<uint32_t> keep, moved, list;
        records.for_each(t, [&](uint32_t r) { list.push_back(r); });
        for (uint32_t r : list) {
          const int k = m.boundary[r].local;
          if (k == iu) {
            sc.journal.record(m, r);
            m.boundary[r].tet = c;
            moved.push_back(r);
          } else if (k == jv) {
            keep.push_back(r);
          } else {
            BoundaryFace copy = m.boundary[r];
            copy.tet = c;
            moved.push_back(static_cast<uint32_t>(m.boundary.size()));
            m.boundary.push_back(copy);
            keep.push_back(r);
          }
        }
        records.assign(t, keep);
        records.assign(c, moved);
      }
    }
    // The faces through the edge: t and its ring neighbour keep their u
    // halves (the entry stays), the children share the v halves.
    for (const Halves& h : halves) {
      for (int k = 0; k < 4; ++k) {
        if (k == h.iu || k == h.jv) continue;
        const int32_t nb = m.neighbors[h.t][k];
        if (nb < 0) continue;
        const auto it = std::find_if(halves.begin(), halves.end(),
                                     [&](const Halves& o) { return o.t == static_cast<uint32_t>(nb); });
        if (it == halves.end()) {
          return make_error(ErrorCode::kInternal,
                            "plane cut: tet " + std::to_string(nb) + " across face " +
                                std::to_string(k) + " of tet " + std::to_string(h.t) +
                                " holds the cut edge but was not split with it");
        }
        m.neighbors[h.c][k] = static_cast<int32_t>(it->c);
      }
    }
  }

  // Every link made or moved must be mutual and across a shared face: the
  // changed tets' links, and those of the tets whose entry moved to a child.
  auto check_links = [&](uint32_t t) -> Status {
    for (int f = 0; f < 4; ++f) {
      const int32_t nb = m.neighbors[t][f];
      if (nb < 0) continue;
      const auto& other = m.tets[static_cast<size_t>(nb)];
      bool shares = position(m.neighbors[static_cast<size_t>(nb)], static_cast<int32_t>(t)) >= 0;
      for (int q = 0; q < 3 && shares; ++q) shares = position(other, m.tets[t][kTetFace[f][q]]) >= 0;
      if (!shares) {
        return make_error(ErrorCode::kInternal, "plane cut: tet " + std::to_string(t) + " face " +
                                                    std::to_string(f) + " and its neighbour tet " +
                                                    std::to_string(nb) + " do not match");
      }
    }
    return {};
  };
  for (uint32_t t : parents)
    if (Status st = check_links(t); !st) return st.error();
  for (uint32_t t : across)
    if (Status st = check_links(t); !st) return st.error();
  for (size_t t = nt0; t < m.tets.size(); ++t)
    if (Status st = check_links(static_cast<uint32_t>(t)); !st) return st.error();
  return out;
}

void MeshJournal::begin(const TetMesh& m) {
  active = true;
  positions = m.positions.size();
  tets = m.tets.size();
  tet_labels = m.tet_labels.size();
  boundary = m.boundary.size();
  tets_before.clear();
  neighbors_before.clear();
  record_tet_before.clear();
}

void MeshJournal::restore(TetMesh& m) {
  // Latest first: an entry overwritten twice gets its first value back.
  for (auto it = tets_before.rbegin(); it != tets_before.rend(); ++it) m.tets[it->first] = it->second;
  for (auto it = neighbors_before.rbegin(); it != neighbors_before.rend(); ++it)
    m.neighbors[it->first] = it->second;
  for (auto it = record_tet_before.rbegin(); it != record_tet_before.rend(); ++it)
    m.boundary[it->first].tet = it->second;
  m.positions.resize(positions);
  m.tets.resize(tets);
  m.neighbors.resize(tets);
  m.tet_labels.resize(tet_labels);
  m.boundary.resize(boundary);
  end();
}

void MeshJournal::end() {
  active = false;
  tets_before.clear();
  neighbors_before.clear();
  record_tet_before.clear();
}

void StampSet::begin(size_t n) {
  if (++stamp == 0) {  // wrapped: old marks could equal new stamps
    std::fill(mark.begin(), mark.end(), 0);
    stamp = 1;
  }
  if (mark.size() < n) mark.resize(n, 0);
}

bool StampSet::insert(size_t i) {
  if (i >= mark.size()) mark.resize(std::max(i + 1, mark.size() + mark.size() / 2), 0);
  if (mark[i] == stamp) return false;
  mark[i] = stamp;
  return true;
}

void BoundaryIndex::reset(const TetMesh& m) {
  head.assign(m.tets.size(), kEnd);
  next.assign(m.boundary.size(), kEnd);
  for (uint32_t i = static_cast<uint32_t>(m.boundary.size()); i-- > 0;) {
    const uint32_t t = m.boundary[i].tet;
    if (t >= head.size()) continue;  // cut_region reports such records before using the index
    next[i] = head[t];
    head[t] = i;
  }
}

void BoundaryIndex::assign(uint32_t tet, const std::vector<uint32_t>& records) {
  if (tet >= head.size()) head.resize(tet + 1, kEnd);
  uint32_t first = kEnd;
  for (size_t i = records.size(); i-- > 0;) {
    const uint32_t r = records[i];
    if (r >= next.size()) next.resize(r + 1, kEnd);
    next[r] = first;
    first = r;
  }
  head[tet] = first;
}

int tet_side(const TetMesh& m, const std::vector<double>& side, size_t t) {
  double lo = 0, hi = 0;
  for (uint32_t v : m.tets[t]) lo = std::min(lo, side[v]), hi = std::max(hi, side[v]);
  if (hi > 0) return lo < 0 ? 0 : 1;  // both signs: the tet was not cut (a bug upstream)
  return lo < 0 ? -1 : 0;
}

Pieces pieces_by_side(const TetMesh& m, const std::vector<uint32_t>& tet_region, uint32_t region,
                      const std::vector<double>& side) {
  Pieces out;
  out.piece_of_tet.assign(m.tets.size(), kNoPiece);
  std::vector<uint32_t> stack;
  std::vector<int8_t> tside(m.tets.size(), 0);  // each region tet's side, side by side
  tbb::parallel_for(tbb::blocked_range<size_t>(0, m.tets.size(), 16384), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t t = r.begin(); t != r.end(); ++t)
      if (tet_region[t] == region) tside[t] = static_cast<int8_t>(tet_side(m, side, t));
  });
  for (uint32_t seed = 0; seed < m.tets.size(); ++seed) {
    if (tet_region[seed] != region || out.piece_of_tet[seed] != kNoPiece) continue;
    const auto id = static_cast<uint32_t>(out.pieces.size());
    Piece& piece = out.pieces.emplace_back();
    piece.side = tside[seed];
    out.piece_of_tet[seed] = id;
    stack.assign(1, seed);
    while (!stack.empty()) {
      uint32_t t = stack.back();
      stack.pop_back();
      for (int32_t nb : m.neighbors[t]) {
        if (nb < 0) continue;
        const auto u = static_cast<uint32_t>(nb);
        if (tet_region[u] != region || out.piece_of_tet[u] != kNoPiece || tside[u] != piece.side)
          continue;
        out.piece_of_tet[u] = id;
        stack.push_back(u);
      }
    }
  }
  // Each piece's tets in index order: one pass, no sort.
  for (uint32_t t = 0; t < m.tets.size(); ++t)
    if (out.piece_of_tet[t] != kNoPiece) out.pieces[out.piece_of_tet[t]].tets.push_back(t);
  for (Piece& p : out.pieces) {
    for (uint32_t t : p.tets) {
      p.volume_mm3 += tet_volume(m, t);
      for (uint32_t v : m.tets[t]) p.reach_mm = std::max(p.reach_mm, std::fabs(side[v]));
    }
  }
  // Largest first, ties by first tet: a fixed order for the merges.
  std::vector<uint32_t> perm(out.pieces.size());
  for (uint32_t i = 0; i < perm.size(); ++i) perm[i] = i;
  std::sort(perm.begin(), perm.end(), [&](uint32_t a, uint32_t b) {
    const Piece &x = out.pieces[a], &y = out.pieces[b];
    return x.volume_mm3 != y.volume_mm3 ? x.volume_mm3 > y.volume_mm3 : x.tets[0] < y.tets[0];
  });
  std::vector<uint32_t> rank(perm.size());
  std::vector<Piece> sorted;
  sorted.reserve(perm.size());
  for (uint32_t i = 0; i < perm.size(); ++i) {
    rank[perm[i]] = i;
    sorted.push_back(std::move(out.pieces[perm[i]]));
  }
  out.pieces = std::move(sorted);
  for (uint32_t& p : out.piece_of_tet)
    if (p != kNoPiece) p = rank[p];
  out.shared.assign(out.pieces.size(), {});
  for (size_t t = 0; t < m.tets.size(); ++t) {
    const uint32_t a = out.piece_of_tet[t];
    if (a == kNoPiece) continue;
    for (int32_t nb : m.neighbors[t]) {
      if (nb < 0) continue;
      const uint32_t b = out.piece_of_tet[static_cast<size_t>(nb)];
      if (b != kNoPiece && b != a) ++out.shared[a][b];
    }
  }
  return out;
}

double fraction_above(const double* s, int n) {
  int np = 0, nm = 0;
  for (int i = 0; i < n; ++i) np += s[i] > 0, nm += s[i] < 0;
  if (nm == 0) return np > 0 ? 1 : 0;
  if (np == 0) return 0;
  // One corner alone on its side: its corner simplex, scaled along each edge.
  auto corner = [&](int sign) {
    int a = 0;
    for (int i = 0; i < n; ++i)
      if ((sign > 0 ? s[i] > 0 : s[i] < 0)) a = i;
    double f = 1;
    for (int j = 0; j < n; ++j)
      if (j != a) f *= s[a] / (s[a] - s[j]);
    return f;
  };
  if (np == 1) return corner(1);
  if (nm == 1) return 1 - corner(-1);
  // A tet with two corners on each side: the + part is a prism with the two
  // + corners' edge triangles as ends. Its volume over the tet's, in the
  // tet's barycentric frame (corners a, b above; c, d below).
  int a = -1, b = -1, c = -1, d = -1;
  for (int i = 0; i < 4; ++i) {
    if (s[i] > 0) (a < 0 ? a : b) = i;
    else (c < 0 ? c : d) = i;
  }
  auto t = [&](int u, int v) { return s[u] / (s[u] - s[v]); };  // from u towards v
  // Barycentric points: corner u is e_u; the cut point on (u, v) is (1-t) e_u + t e_v.
  using P = std::array<double, 4>;
  auto pt = [&](int u, int v) {
    P x{0, 0, 0, 0};
    const double tv = t(u, v);
    x[u] = 1 - tv, x[v] = tv;
    return x;
  };
  P ea{0, 0, 0, 0}, eb{0, 0, 0, 0};
  ea[a] = 1, eb[b] = 1;
  // Volume of a tet of barycentric points over the reference tet's: |det| of
  // the last three coordinates' differences (the first is implied).
  auto vol = [&](const P& p0, const P& p1, const P& p2, const P& p3) {
    double m[3][3];
    const P* q[3] = {&p1, &p2, &p3};
    int cols[3], k = 0;
    for (int i = 0; i < 4 && k < 3; ++i)
      if (i != a) cols[k++] = i;
    for (int r = 0; r < 3; ++r)
      for (int cc = 0; cc < 3; ++cc) m[r][cc] = (*q[r])[cols[cc]] - p0[cols[cc]];
    const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                       m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                       m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    return std::fabs(det);
  };
  const P ac = pt(a, c), ad = pt(a, d), bc = pt(b, c), bd = pt(b, d);
  // Prism (a, ac, ad) - (b, bc, bd) as three tets.
  return vol(ea, ac, ad, eb) + vol(ac, ad, eb, bc) + vol(ad, eb, bc, bd);
}

double section_area(const std::array<Vec3, 4>& c, const double* s) {
  // The section's corners: a point on each edge with ends strictly apart,
  // and each corner on the plane.
  std::vector<Vec3> pts;
  int above = -1;
  for (int i = 0; i < 4; ++i) {
    if (s[i] == 0) pts.push_back(c[i]);
    if (s[i] > 0) above = i;
  }
  bool below = false;
  for (int i = 0; i < 4; ++i) below = below || s[i] < 0;
  if (above < 0 || !below) return 0;
  for (int i = 0; i < 4; ++i)
    for (int j = i + 1; j < 4; ++j)
      if ((s[i] > 0 && s[j] < 0) || (s[i] < 0 && s[j] > 0)) {
        const double t = s[i] / (s[i] - s[j]);
        pts.push_back(add(c[i], scale(sub(c[j], c[i]), t)));
      }
  if (pts.size() < 3) return 0;
  // A convex polygon of 3 or 4 corners in the plane: order a quad around
  // its centroid (angles in the plane's frame), then fan it.
  if (pts.size() == 4) {
    Vec3 m{0, 0, 0};
    for (const Vec3& p : pts) m = add(m, scale(p, 0.25));
    Vec3 n = cross(sub(pts[1], pts[0]), sub(pts[2], pts[0]));
    if (!(dot(n, n) > 0)) n = cross(sub(pts[1], pts[0]), sub(pts[3], pts[0]));
    Vec3 u = sub(pts[0], m);
    normalize(u);
    normalize(n);
    const Vec3 w = cross(n, u);
    std::sort(pts.begin(), pts.end(), [&](const Vec3& a, const Vec3& b) {
      return std::atan2(dot(sub(a, m), w), dot(sub(a, m), u)) <
             std::atan2(dot(sub(b, m), w), dot(sub(b, m), u));
    });
  }
  Vec3 area{0, 0, 0};
  for (size_t k = 1; k + 1 < pts.size(); ++k)
    area = add(area, cross(sub(pts[k], pts[0]), sub(pts[k + 1], pts[0])));
  return 0.5 * norm(area);
}

namespace {

// pieces_across's signed distances: each vertex's, snapped as cut_region
// snaps, and its sign (+1, -1, 0 on the plane) beside it, which the passes
// over the tets read (a byte per vertex instead of a double: the trials'
// scans over the tets are bound by these reads).
void snapped_sides(const TetMesh& m, const std::vector<uint32_t>& tet_region, uint32_t region,
                   const Plane& plane, const FeatureSize& feature, std::vector<double>& side,
                   std::vector<int8_t>& sign) {
  const double tol = feature.on_plane_mm;
  const double inv = 1 / std::sqrt(dot(plane.normal, plane.normal));
  const Vec3 n{plane.normal[0] * inv, plane.normal[1] * inv, plane.normal[2] * inv};
  side.resize(m.positions.size());
  sign.resize(m.positions.size());
  for (size_t v = 0; v < m.positions.size(); ++v) {
    const Vec3& p = m.positions[v];
    const double x = (p[0] - plane.anchor[0]) * n[0] + (p[1] - plane.anchor[1]) * n[1] +
                     (p[2] - plane.anchor[2]) * n[2];
    side[v] = std::fabs(x) <= tol ? 0.0 : x;
    sign[v] = static_cast<int8_t>((side[v] > 0) - (side[v] < 0));
  }
  if (!feature.snaps_along_edges()) return;
  // As cut_region does, in the tets' order. Only a tet with corners strictly
  // on both sides has an edge that crosses, and snapping (which puts
  // vertices on the plane) makes no new crossing: the others are left out.
  std::vector<uint32_t> crossing;
  for (uint32_t t = 0; t < m.tets.size(); ++t) {
    if (tet_region[t] != region) continue;
    int pos = 0, neg = 0;
    for (uint32_t v : m.tets[t]) pos |= sign[v] > 0, neg |= sign[v] < 0;
    if (pos && neg) crossing.push_back(t);
  }
  snap_crossings(
      m, crossing, feature, [&](uint32_t v) { return side[v]; },
      [&](uint32_t v) { side[v] = 0, sign[v] = 0; });
}

// Per region tet, which corners lie strictly above (bits 0-3: corner k) and
// below (bits 4-7), and the components: union-find over the vertices
// strictly on a side, joined along the tets' edges. On return every entry of
// parent is its vertex's root. False when a region tet lies in the plane.
bool side_components(const TetMesh& m, const std::vector<uint32_t>& tet_region, uint32_t region,
                     const std::vector<int8_t>& sign, std::vector<uint8_t>& corners,
                     std::vector<uint32_t>& parent) {
  const size_t nt = m.tets.size();
  corners.assign(nt, 0);
  parent.resize(m.positions.size());
  for (uint32_t v = 0; v < parent.size(); ++v) parent[v] = v;
  auto find = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (uint32_t t = 0; t < nt; ++t) {
    if (tet_region[t] != region) continue;
    uint8_t above = 0, below = 0;
    for (int k = 0; k < 4; ++k) {
      const int8_t x = sign[m.tets[t][k]];
      above |= static_cast<uint8_t>((x > 0) << k);
      below |= static_cast<uint8_t>((x < 0) << k);
    }
    if (!above && !below) return false;
    corners[t] = static_cast<uint8_t>(above | below << 4);
    for (const uint8_t on : {above, below}) {
      uint32_t first = kNoPiece;
      for (int k = 0; k < 4; ++k) {
        if (!(on & (1 << k))) continue;
        const uint32_t r = find(m.tets[t][k]);
        if (first == kNoPiece) {
          first = r;
        } else if (r != first) {
          parent[std::max(r, first)] = std::min(r, first);
          first = std::min(r, first);
        }
      }
    }
  }
  // A root is its set's smallest vertex (a union hangs the larger root under
  // the smaller, path halving only shortens): in increasing order, each
  // vertex's parent is already its root's.
  for (uint32_t v = 0; v < parent.size(); ++v) parent[v] = parent[parent[v]];
  return true;
}

// The pieces, largest first (ties by first tet, as pieces_by_side), plus
// and minus renumbered to match.
void sort_pieces(PiecesAcross& out) {
  auto& ps = out.pieces.pieces;
  std::vector<uint32_t> perm(ps.size());
  for (uint32_t i = 0; i < perm.size(); ++i) perm[i] = i;
  std::sort(perm.begin(), perm.end(), [&](uint32_t a, uint32_t b) {
    return ps[a].volume_mm3 != ps[b].volume_mm3 ? ps[a].volume_mm3 > ps[b].volume_mm3
                                                : ps[a].tets[0] < ps[b].tets[0];
  });
  std::vector<uint32_t> rank(perm.size());
  std::vector<Piece> sorted;
  sorted.reserve(perm.size());
  bool moved = false;
  for (uint32_t i = 0; i < perm.size(); ++i) {
    rank[perm[i]] = i;
    moved = moved || perm[i] != i;
    sorted.push_back(std::move(ps[perm[i]]));
  }
  ps = std::move(sorted);
  if (!moved) return;
  for (auto* v : {&out.plus, &out.minus})
    for (uint32_t& p : *v)
      if (p != kNoPiece) p = rank[p];
}

// shared: the tets crossing between two pieces, and the faces lying in the
// plane with material of a piece on each side.
void shared_faces(const TetMesh& m, const std::vector<uint32_t>& tet_region, uint32_t region,
                  const std::vector<uint8_t>& corners, PiecesAcross& out) {
  auto& shared = out.pieces.shared;
  shared.assign(out.pieces.pieces.size(), {});
  for (uint32_t t = 0; t < m.tets.size(); ++t) {
    if (tet_region[t] != region) continue;
    if (out.plus[t] != kNoPiece && out.minus[t] != kNoPiece) {
      ++shared[out.plus[t]][out.minus[t]];
      ++shared[out.minus[t]][out.plus[t]];
    }
    if (out.plus[t] == kNoPiece) continue;
    // A face in the plane has three corners on it.
    if (__builtin_popcount(~(corners[t] | corners[t] >> 4) & 0xF) < 3) continue;
    for (int f = 0; f < 4; ++f) {  // a face in the plane with material below it
      const int32_t nb = m.neighbors[t][f];
      if (nb < 0 || tet_region[static_cast<size_t>(nb)] != region) continue;
      const uint32_t under = out.minus[static_cast<size_t>(nb)];
      if (under == kNoPiece) continue;
      bool in_plane = true;
      for (int k = 0; k < 3; ++k) in_plane = in_plane && out.side[m.tets[t][kTetFace[f][k]]] == 0;
      if (!in_plane) continue;
      ++shared[out.plus[t]][under];
      ++shared[under][out.plus[t]];
    }
  }
}

}  // namespace

// The components: a tet's material on a side holds its corners there, and
// two tets' materials join exactly when they share such a corner, because
// the star of a vertex of a valid (manifold) solid is face-connected and
// every face in it has that corner. (Two tets whose material below the plane
// meets at an edge on the plane share no corner below it.) A vertex is on
// one side only, so one forest serves both.
PiecesAcross pieces_across(const TetMesh& m, const std::vector<uint32_t>& tet_region,
                           uint32_t region, const Plane& plane, const FeatureSize& feature,
                           const std::vector<double>* volumes) {
  if (volumes && volumes->size() != m.tets.size()) volumes = nullptr;
  PiecesAcross out;
  std::vector<int8_t> sign;
  snapped_sides(m, tet_region, region, plane, feature, out.side, sign);
  const size_t nt = m.tets.size();
  out.plus.assign(nt, kNoPiece);
  out.minus.assign(nt, kNoPiece);
  std::vector<uint8_t> corners;
  std::vector<uint32_t> root;
  if (!side_components(m, tet_region, region, sign, corners, root)) {
    out.flat = true;
    return out;
  }
  // Pieces numbered by their first tet; volumes summed in the tets' order.
  std::vector<uint32_t> id_of(m.positions.size(), kNoPiece);
  auto& ps = out.pieces.pieces;
  for (uint32_t t = 0; t < nt; ++t) {
    if (tet_region[t] != region) continue;
    const double volume = volumes ? (*volumes)[t] : tet_volume(m, t);
    const uint8_t both = corners[t];
    for (int s = 0; s < 2; ++s) {
      const uint8_t on = s == 0 ? both & 0xF : both >> 4;
      if (!on) continue;
      const uint32_t r = root[m.tets[t][__builtin_ctz(on)]];
      if (id_of[r] == kNoPiece) {
        id_of[r] = static_cast<uint32_t>(ps.size());
        ps.emplace_back().side = s == 0 ? 1 : -1;
      }
      const uint32_t id = id_of[r];
      (s == 0 ? out.plus : out.minus)[t] = id;
      Piece& p = ps[id];
      p.tets.push_back(t);  // in increasing order
      if (!(s == 0 ? both >> 4 : both & 0xF)) {
        p.volume_mm3 += volume;  // all of it: fraction_above is exactly 1
        continue;
      }
      double sd[4];
      for (int k = 0; k < 4; ++k) sd[k] = (s == 0 ? 1 : -1) * out.side[m.tets[t][k]];
      p.volume_mm3 += volume * fraction_above(sd, 4);
    }
  }
  // The largest distance of a piece's corners on its side: those are its
  // component's vertices.
  for (uint32_t v = 0; v < root.size(); ++v) {
    if (sign[v] == 0 || id_of[root[v]] == kNoPiece) continue;
    Piece& p = ps[id_of[root[v]]];
    p.reach_mm = std::max(p.reach_mm, std::fabs(out.side[v]));
  }
  sort_pieces(out);
  shared_faces(m, tet_region, region, corners, out);
  return out;
}

TetMesh region_submesh(const TetMesh& m, const std::vector<uint32_t>& tet_region,
                       uint32_t region, std::vector<uint32_t>* origin) {
  constexpr uint32_t kNone = 0xFFFFFFFFu;
  TetMesh sub;
  if (origin) origin->clear();
  std::vector<uint32_t> local(m.positions.size(), kNone), tet_local(m.tets.size(), kNone);
  for (size_t t = 0; t < m.tets.size(); ++t) {
    if (tet_region[t] != region) continue;
    std::array<uint32_t, 4> lt{};
    for (int k = 0; k < 4; ++k) {
      uint32_t& v = local[m.tets[t][k]];
      if (v == kNone) {
        v = static_cast<uint32_t>(sub.positions.size());
        sub.positions.push_back(m.positions[m.tets[t][k]]);
      }
      lt[k] = v;
    }
    tet_local[t] = static_cast<uint32_t>(sub.tets.size());
    sub.tets.push_back(lt);
    if (origin) origin->push_back(static_cast<uint32_t>(t));
  }
  if (m.neighbors.size() != m.tets.size()) {
    build_neighbors(sub);
    return sub;
  }
  // The mesh's neighbours, where they are in the region (same vertex order,
  // so the same local faces).
  sub.neighbors.assign(sub.tets.size(), {-1, -1, -1, -1});
  for (size_t t = 0; t < m.tets.size(); ++t) {
    if (tet_local[t] == kNone) continue;
    for (int f = 0; f < 4; ++f) {
      const int32_t nb = m.neighbors[t][f];
      if (nb >= 0 && static_cast<size_t>(nb) < m.tets.size() && tet_local[static_cast<size_t>(nb)] != kNone)
        sub.neighbors[tet_local[t]][f] = static_cast<int32_t>(tet_local[static_cast<size_t>(nb)]);
    }
  }
  return sub;
}

}  // namespace volseg::tet_edit
