// The collapse step's link condition (tet_edit/collapse.h): a collapse of a
// onto b keeps the topology when Lk(a) ∩ Lk(b) = Lk(ab) [Dey, Edelsbrunner,
// Guha, Nekhayev 1999], in the whole mesh and in each region at a, each
// complex's rim closed by the vertex at infinity ω. Part of the Collapser
// (tet_edit/collapser.h).
//
// Each star is read once per test (its tets, and its faces paired with the
// tet across by one sort), and the links are compared only on Lk(ab)'s
// vertices: once the shared vertices are Lk(ab)'s, a shared edge or triangle
// has all its corners among them. The same verdicts as building and sorting
// each whole link per complex, which was a third of the collapse step on
// scaling-elephant-800k (the rim of a region found by a scan of the star for
// each face's tet across).
#include <algorithm>

#include "tet_edit/collapser.h"

namespace volseg::tet_edit::detail {

namespace {

std::array<uint32_t, 2> other_two(const std::array<uint32_t, 3>& o, uint32_t w) {
  return o[0] == w ? std::array<uint32_t, 2>{o[1], o[2]}
         : o[1] == w ? std::array<uint32_t, 2>{o[0], o[2]}
                     : std::array<uint32_t, 2>{o[0], o[1]};
}

template <class T>
void sort_unique(std::vector<T>& v) {
  std::sort(v.begin(), v.end());
  v.erase(std::unique(v.begin(), v.end()), v.end());
}

}  // namespace

// The star of v as the link test reads it: by tet (in star_ order) its
// region and the triangle opposite v (sorted); the faces at v, each as the
// sorted pair of its other corners with its tet and the tet across (the
// first other of the star with that pair, -1 for none); and the outer faces'
// pairs.
struct Collapser::LinkStar {
  struct Face {
    std::array<uint32_t, 2> xy;
    uint32_t tet;
    int32_t across;
  };
  std::vector<uint32_t> region;
  std::vector<std::array<uint32_t, 3>> opposite;
  std::vector<Face> faces;
  std::vector<std::array<uint32_t, 2>> outer;
  bool in(size_t k, uint32_t r) const { return r == kPad || region[k] == r; }
  // The rim of region r's complex at v (kPad: every tet's: the outer faces).
  std::vector<std::array<uint32_t, 2>> rim(uint32_t r) const {
    if (r == kPad) return outer;
    std::vector<std::array<uint32_t, 2>> out;
    for (const Face& f : faces)
      if (region[f.tet] == r && (f.across < 0 || region[static_cast<size_t>(f.across)] != r)) out.push_back(f.xy);
    return out;
  }
};

Collapser::LinkStar Collapser::link_star(uint32_t v) const {
  LinkStar s;
  const auto& star = star_[v];
  s.region.reserve(star.size()), s.opposite.reserve(star.size()), s.faces.reserve(3 * star.size());
  for (uint32_t k = 0; k < star.size(); ++k) {
    std::array<uint32_t, 3> o{};
    int n = 0;
    for (uint32_t w : m_.tets[star[k]])
      if (w != v) o[n++] = w;
    std::sort(o.begin(), o.end());
    s.region.push_back(region_[star[k]]);
    s.opposite.push_back(o);
    for (int e = 0; e < 3; ++e) s.faces.push_back({other_two(o, o[e]), k, -1});
  }
  std::sort(s.faces.begin(), s.faces.end(),
            [](const LinkStar::Face& x, const LinkStar::Face& y) { return x.xy != y.xy ? x.xy < y.xy : x.tet < y.tet; });
  for (size_t i = 0; i < s.faces.size();) {
    size_t j = i;
    while (j < s.faces.size() && s.faces[j].xy == s.faces[i].xy) ++j;
    if (j - i >= 2)
      for (size_t k = i; k < j; ++k) s.faces[k].across = static_cast<int32_t>(s.faces[k == i ? i + 1 : i].tet);
    i = j;
  }
  for (uint32_t f : outers_[v]) {
    const auto& w = outer_[f].v;
    const std::array<uint32_t, 3> o = key(w[0], w[1], w[2]);
    s.outer.push_back(other_two(o, v));
  }
  return s;
}

// Lk(a) ∩ Lk(b) = Lk(ab) in the complex of `region`'s tets (kPad: every
// tet). Lk(ab) has vertices and edges only, so the links may share no
// triangle. Vertices first, being the fewest; then the edges and triangles
// of each link whose corners are all Lk(ab)'s vertices.
bool Collapser::link_condition(const LinkStar& sa, const LinkStar& sb, uint32_t b, uint32_t region) const {
  const auto rim_a = sa.rim(region), rim_b = sb.rim(region);
  auto vertices = [&](const LinkStar& s, const std::vector<std::array<uint32_t, 2>>& rim) {
    std::vector<uint32_t> out;
    for (size_t k = 0; k < s.opposite.size(); ++k)
      if (s.in(k, region)) out.insert(out.end(), s.opposite[k].begin(), s.opposite[k].end());
    for (const auto& xy : rim) out.push_back(xy[0]), out.push_back(xy[1]), out.push_back(kOmega);
    sort_unique(out);
    return out;
  };
  std::vector<uint32_t> ab_vertices;
  std::vector<std::array<uint32_t, 2>> ab_edges;
  auto add_edge = [&](uint32_t x, uint32_t y) {
    ab_edges.push_back(edge_key(x, y)), ab_vertices.push_back(x), ab_vertices.push_back(y);
  };
  for (size_t k = 0; k < sa.opposite.size(); ++k) {
    const auto& o = sa.opposite[k];
    if (sa.in(k, region) && (o[0] == b || o[1] == b || o[2] == b)) {
      const auto xy = other_two(o, b);
      add_edge(xy[0], xy[1]);
    }
  }
  for (const auto& xy : rim_a)
    if (xy[0] == b || xy[1] == b) add_edge(xy[0] == b ? xy[1] : xy[0], kOmega);
  sort_unique(ab_vertices), sort_unique(ab_edges);
  if (meet(vertices(sa, rim_a), vertices(sb, rim_b)) != ab_vertices) return false;
  auto on = [&](uint32_t x) { return std::binary_search(ab_vertices.begin(), ab_vertices.end(), x); };
  // The link's edges and triangles on Lk(ab)'s vertices.
  auto restricted = [&](const LinkStar& s, const std::vector<std::array<uint32_t, 2>>& rim,
                        std::vector<std::array<uint32_t, 2>>& edges, std::vector<Key>& triangles) {
    auto add_triangle = [&](uint32_t x, uint32_t y, uint32_t z) {
      const bool ox = on(x), oy = on(y), oz = on(z);
      if (ox && oy) edges.push_back(edge_key(x, y));
      if (ox && oz) edges.push_back(edge_key(x, z));
      if (oy && oz) edges.push_back(edge_key(y, z));
      if (ox && oy && oz) triangles.push_back(key(x, y, z));
    };
    for (size_t k = 0; k < s.opposite.size(); ++k)
      if (s.in(k, region)) add_triangle(s.opposite[k][0], s.opposite[k][1], s.opposite[k][2]);
    for (const auto& xy : rim) add_triangle(xy[0], xy[1], kOmega);
    sort_unique(edges), sort_unique(triangles);
  };
  std::vector<std::array<uint32_t, 2>> edges_a, edges_b;
  std::vector<Key> triangles_a, triangles_b;
  restricted(sa, rim_a, edges_a, triangles_a);
  restricted(sb, rim_b, edges_b, triangles_b);
  return meet(edges_a, edges_b) == ab_edges && meet(triangles_a, triangles_b).empty();
}

// The link condition in the whole mesh and in each region at a: each part's
// surface (its outer faces and interfaces) stays a closed manifold of the
// same topology. The whole mesh's alone let a collapse pinch a region at an
// edge (the sample with the small-angle pass, under a load that changed its
// TetGen mesh: an edge with four faces of one part).
bool Collapser::links_stay(uint32_t a, uint32_t b) const {
  const LinkStar sa = link_star(a), sb = link_star(b);
  if (!link_condition(sa, sb, b, kPad)) return false;
  std::vector<uint32_t> regions = sa.region;
  sort_unique(regions);
  for (uint32_t r : regions)
    if (!link_condition(sa, sb, b, r)) return false;
  return true;
}

}  // namespace volseg::tet_edit::detail
