// The hull a round part is trimmed to (docs/method-extraction.md, "Trimming
// a round part along the plane of its loop"). A curved painting's hull has too
// many facets to cut along (the DIP socket's legs: 164, and a trim to its
// 26-DOP made 13-15k tets), but a pin's painting often ends on a flat face of
// its body: the leg's loop lies in the body's bottom face, the painting below
// it, the partition's bulge above it, inside the body. The hull here is that
// plane, raised by half the gap to the next painting above (a painted shoulder
// on the plane has its tets beyond it), and the sides of the painting's
// outline prism, leaning in beyond the plane: cut first along the plane, the
// part's bulge goes to the body whole, and the sides cut only the slab left
// between the two planes (trim.cpp does the cuts).
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "extract/internal.h"

namespace volseg::extract {
namespace {

// The loop must lie in the plane over at least this share of its length.
constexpr double kMinLoopOnPlane = 0.5;
// The sides' tilt towards the plane's normal (sine): 3 x the default
// min_clearance, as carving's cone.
constexpr double kSideTilt = 3e-3;

struct Loop {
  std::vector<std::pair<uint32_t, uint32_t>> edges;  // the painted patch's boundary, part vertices
  std::vector<char> painted;                         // by part vertex
};

// The edges of painted faces whose other face is shared with a part: the
// boundary between the painting and the part's interfaces.
Loop boundary_loop(const Part& part) {
  Loop out;
  const TriMesh& m = part.mesh;
  out.painted.assign(m.positions.size(), 0);
  std::map<std::pair<uint32_t, uint32_t>, int>
      side;  // undirected edge: bit 1 painted, bit 2 shared
  for (size_t f = 0; f < m.triangles.size(); ++f) {
    const int bit = part.face_neighbor[f] == -1 ? 1 : 2;
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = m.triangles[f][k], b = m.triangles[f][(k + 1) % 3];
      side[{std::min(a, b), std::max(a, b)}] |= bit;
      if (bit == 1) out.painted[a] = 1;
    }
  }
  for (const auto& [e, bits] : side)
    if (bits == 3) out.edges.push_back(e);
  return out;
}

// The side facets of the prism of the points' outline along `away`: the 2-D
// convex hull of their projections (monotone chain), one facet per hull
// edge, its normal in the plane, outward. Beside the plane the part keeps
// only what lies over its painting's outline.
std::vector<Plane> outline_facets(const std::vector<Vec3>& pts, const Vec3& away, double top,
                                  double tol) {
  Vec3 u = std::fabs(away[0]) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
  u = sub(u, scale(away, dot(u, away)));
  normalize(u);
  const Vec3 w = cross(away, u);
  std::vector<std::pair<double, double>> p;
  for (const Vec3& x : pts) p.emplace_back(dot(u, x), dot(w, x));
  std::sort(p.begin(), p.end());
  p.erase(std::unique(p.begin(), p.end()), p.end());
  if (p.size() < 3) return {};
  auto turn = [](const auto& o, const auto& a, const auto& b) {
    return (a.first - o.first) * (b.second - o.second) -
           (a.second - o.second) * (b.first - o.first);
  };
  std::vector<std::pair<double, double>> h(2 * p.size());
  size_t k = 0;
  for (size_t i = 0; i < p.size(); ++i) {  // lower chain, then upper: counter-clockwise
    while (k >= 2 && turn(h[k - 2], h[k - 1], p[i]) <= tol * tol) --k;
    h[k++] = p[i];
  }
  for (size_t i = p.size() - 1, lower = k + 1; i-- > 0;) {
    while (k >= lower && turn(h[k - 2], h[k - 1], p[i]) <= tol * tol) --k;
    h[k++] = p[i];
  }
  h.resize(k - 1);
  std::vector<Plane> out;
  for (size_t i = 0; i < h.size(); ++i) {
    const auto& a = h[i];
    const auto& b = h[(i + 1) % h.size()];
    Vec3 n =
        add(scale(u, b.second - a.second), scale(w, a.first - b.first));  // right of a->b: outward
    if (!normalize(n)) continue;
    // Leaning in beyond the plane by kSideTilt: a wall exactly along `away`
    // is not exactly parallel to it once cut (rounded cut points), and its
    // faces would block the part's way out by a rounding (best clearance -0.000000).
    n = add(scale(n, std::sqrt(1 - kSideTilt * kSideTilt)), scale(away, kSideTilt));
    out.push_back({add(add(scale(u, a.first), scale(w, a.second)), scale(away, top)), n});
  }
  return out;
}

// How far above `top` along `away` the nearest painted vertex of any part
// lies, over the box (grown by that height); at most `limit`.
double gap_above(const PartSet& set, const Vec3& away, double top, const BoundingBox& box,
                 double limit, double tol) {
  double gap = limit;
  for (const Part& q : set.parts)
    for (size_t f = 0; f < q.mesh.triangles.size(); ++f) {
      if (q.face_neighbor[f] != -1) continue;
      for (uint32_t v : q.mesh.triangles[f]) {
        const Vec3& x = q.mesh.positions[v];
        const double h = dot(away, x) - top;
        if (h <= tol || h >= gap) continue;
        bool within = true;
        for (int k = 0; k < 3; ++k)
          within = within && x[k] >= box.min[k] - h && x[k] <= box.max[k] + h;
        if (within) gap = h;
      }
    }
  return gap;
}

}  // namespace

TrimHull trim_loop_plane(const PartSet& set, uint32_t index, double plate_mm, double tol) {
  const Part& part = set.parts[index];
  TrimHull out;
  if (part.face_neighbor.size() != part.mesh.triangles.size()) {
    out.reason = "the part's faces have no neighbours";
    return out;
  }
  const Loop loop = boundary_loop(part);
  if (loop.edges.empty()) {
    out.reason = "no loop";
    return out;
  }
  // Away from the painting: against its mean outer normal (a planar loop's
  // normal, for any patch it bounds: the patch's vector area is the loop's).
  Vec3 away{0, 0, 0};
  const TriMesh& m = part.mesh;
  for (size_t f = 0; f < m.triangles.size(); ++f)
    if (part.face_neighbor[f] == -1) {
      const auto& t = m.triangles[f];
      away = sub(away, cross(sub(m.positions[t[1]], m.positions[t[0]]),
                             sub(m.positions[t[2]], m.positions[t[0]])));
    }
  if (!normalize(away)) {
    out.reason = "the painting has no mean normal";
    return out;
  }
  // The painting's supporting plane that way: every painted point on or
  // before it.
  double top = -std::numeric_limits<double>::infinity();
  std::vector<Vec3> painted;
  for (size_t v = 0; v < m.positions.size(); ++v)
    if (loop.painted[v]) {
      top = std::max(top, dot(away, m.positions[v]));
      painted.push_back(m.positions[v]);
    }
  auto on_plane = [&](uint32_t v) { return std::fabs(dot(away, m.positions[v]) - top) <= tol; };
  double length = 0, on = 0;
  for (const auto& [a, b] : loop.edges) {
    const double l = norm(sub(m.positions[a], m.positions[b]));
    length += l;
    if (on_plane(a) && on_plane(b)) on += l;
  }
  if (!(on >= kMinLoopOnPlane * length)) {
    out.reason = "the loop does not lie in the painting's supporting plane";
    return out;
  }
  // Painted faces on the plane facing the painting's side (a pin's shoulder
  // under the body) have their tets beyond it: the plane goes up by half the
  // gap to the next painting above (the socket's contact floor, 0.16 mm over
  // the leg's shoulder), at most plate_mm.
  const BoundingBox box = bounding_box(painted);
  const double gap = gap_above(set, away, top, box, 2 * plate_mm, tol);
  const double top_loop = top;
  top += 0.5 * gap;
  Vec3 anchor = scale(away, top);
  out.facets.push_back({anchor, away});
  for (const Plane& side : outline_facets(painted, away, top_loop, tol)) out.facets.push_back(side);
  out.box = box;
  for (int k = 0; k < 3; ++k) {  // the box reaches the raised plane
    out.box.max[k] += std::max(0.0, 0.5 * gap * away[k]);
    out.box.min[k] += std::min(0.0, 0.5 * gap * away[k]);
  }
  out.plane = true;
  return out;
}

}  // namespace volseg::extract
