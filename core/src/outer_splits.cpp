// Exact splits of long axis-parallel outer edges at needles (outer_flips.h
// split_outer_strips). A thin planar strip of the input (a rectangle w × L,
// L/w above 57, split by its diagonal) has a needle whichever diagonal it
// takes: no flip removes it, points on its long sides do. On an edge
// parallel to a coordinate axis any double between the ends' varying
// coordinate, the other two copied, is a point exactly on the edge, so the
// faces at the edge split into fans that cover exactly what they covered;
// the flips that follow (flip_outer_faces) then make the strip a ladder of
// fat triangles. Only edges whose two faces are outer faces of one part are
// split (no other part and no interface has them: no T-junction).
#include <algorithm>
#include <cmath>
#include <unordered_map>
#include <vector>

#include "detail/vec3_ops.h"
#include "detail/outer_splits.h"

namespace volseg {
namespace {

using detail::min_angle_deg;

uint64_t edge_key(uint32_t a, uint32_t b) { return detail::surface_edge_key(a, b); }

// The one coordinate in which a and b differ, or -1.
int varying_axis(const Vec3& a, const Vec3& b) {
  int axis = -1;
  for (int k = 0; k < 3; ++k)
    if (a[k] != b[k]) {
      if (axis >= 0) return -1;
      axis = k;
    }
  return axis;
}

using EdgeFaces = std::unordered_map<uint64_t, std::vector<uint32_t>>;

EdgeFaces edge_faces(const TriMesh& m) {
  EdgeFaces e;
  for (uint32_t f = 0; f < m.triangles.size(); ++f)
    for (int k = 0; k < 3; ++k) e[edge_key(m.triangles[f][k], m.triangles[f][(k + 1) % 3])].push_back(f);
  return e;
}

// Pieces each axis-parallel outer edge of a needle is split into: of
// length at most the needle's height over it / tan(piece_angle_deg).
std::unordered_map<uint64_t, int> pieces(const Part& p, const EdgeFaces& edges, const OuterFlipOptions& o) {
  const TriMesh& m = p.mesh;
  std::unordered_map<uint64_t, int> out;
  for (uint32_t f = 0; f < m.triangles.size(); ++f) {
    const Tri& t = m.triangles[f];
    if (p.face_neighbor[f] >= 0 || min_angle_deg(m.positions, t) >= o.small_angle_deg) continue;
    const double twice_area = norm(cross(sub(m.positions[t[1]], m.positions[t[0]]),
                                         sub(m.positions[t[2]], m.positions[t[0]])));
    for (int k = 0; k < 3; ++k) {
      const uint32_t u = t[k], v = t[(k + 1) % 3];
      const auto& fs = edges.at(edge_key(u, v));
      if (fs.size() != 2 || p.face_neighbor[fs[0]] >= 0 || p.face_neighbor[fs[1]] >= 0 ||
          varying_axis(m.positions[u], m.positions[v]) < 0)
        continue;
      const double len = norm(sub(m.positions[u], m.positions[v])), height = twice_area / len;
      const double n = std::ceil(len * std::tan(o.piece_angle_deg * 3.14159265358979323846 / 180) / height);
      if (n < 2) continue;
      int& slot = out[edge_key(u, v)];
      slot = std::max(slot, static_cast<int>(std::min<double>(n, o.max_pieces)));
    }
  }
  return out;
}

// Splits edge (u, v) into n pieces: both its faces become fans. New local
// vertices are appended; edges is kept up to date.
void split_edge(Part& p, EdgeFaces& edges, uint32_t u, uint32_t v, int n) {
  TriMesh& m = p.mesh;
  const Vec3 a = m.positions[u], b = m.positions[v];
  const int axis = varying_axis(a, b);
  std::vector<uint32_t> chain{u};
  for (int j = 1; j < n; ++j) {
    Vec3 x = a;
    x[axis] = a[axis] + (b[axis] - a[axis]) * j / n;
    const double last = m.positions[chain.back()][axis];
    if (!((x[axis] - last) * (b[axis] - a[axis]) > 0) || x[axis] == b[axis]) continue;  // rounding
    chain.push_back(static_cast<uint32_t>(m.positions.size()));
    m.positions.push_back(x);
  }
  chain.push_back(v);
  if (chain.size() < 3) return;
  const std::vector<uint32_t> faces = edges.at(edge_key(u, v));
  edges.erase(edge_key(u, v));
  for (uint32_t f : faces) {
    const Tri t = m.triangles[f];
    int k = 0;
    while (!((t[k] == u && t[(k + 1) % 3] == v) || (t[k] == v && t[(k + 1) % 3] == u))) ++k;
    const uint32_t c = t[(k + 2) % 3];
    std::vector<uint32_t> path = chain;  // along the face's own orientation
    if (t[k] != u) std::reverse(path.begin(), path.end());
    std::vector<uint32_t> g(path.size() - 1, f);  // the pieces: the first keeps f's index
    for (size_t i = 1; i < g.size(); ++i) {
      g[i] = static_cast<uint32_t>(m.triangles.size());
      m.triangles.push_back({});
      if (!m.face_labels.empty()) m.face_labels.push_back(m.face_labels[f]);
      p.face_neighbor.push_back(p.face_neighbor[f]);
      p.face_input.push_back(p.face_input[f]);
      p.face_tet.push_back(p.face_tet[f]);
    }
    for (size_t i = 0; i < g.size(); ++i) {
      m.triangles[g[i]] = {path[i], path[i + 1], c};
      edges[edge_key(path[i], path[i + 1])].push_back(g[i]);
      if (i > 0) edges[edge_key(path[i], c)] = {g[i - 1], g[i]};
    }
    for (uint32_t& h : edges.at(edge_key(path.back(), c)))
      if (h == f) h = g.back();
  }
}

}  // namespace

namespace detail {

size_t split_outer_strips(const Part& p, const OuterFlipOptions& o, Part& out) {
  if (p.face_neighbor.size() != p.mesh.triangles.size() || p.face_input.size() != p.face_neighbor.size() ||
      p.face_tet.size() != p.face_neighbor.size())
    return 0;
  EdgeFaces edges = edge_faces(p.mesh);
  const auto want = pieces(p, edges, o);
  if (want.empty()) return 0;
  std::vector<std::pair<uint64_t, int>> order(want.begin(), want.end());
  std::sort(order.begin(), order.end());  // deterministic
  out = p;
  for (const auto& [key, n] : order)
    split_edge(out, edges, static_cast<uint32_t>(key >> 32), static_cast<uint32_t>(key), n);
  return out.mesh.positions.size() - p.mesh.positions.size();
}

}  // namespace detail
}  // namespace volseg
