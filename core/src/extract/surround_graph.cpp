#include "extract/surround_graph.h"

#include <boost/graph/adjacency_list.hpp>
#include <boost/graph/strong_components.hpp>

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "detail/vec3_ops.h"

namespace volseg::extract {
namespace {

}  // namespace

InterfaceConvexity interface_convexity(const PartSet& set, const Interface& iface) {
  InterfaceConvexity out;
  out.a = iface.a;
  out.b = iface.b;
  // Vertex normals: sum of the incident faces' area vectors (|cross| = 2 area),
  // faces counter-clockwise seen from outside a, so they point out of a.
  std::unordered_map<uint32_t, Vec3> normal;
  normal.reserve(iface.triangles.size() * 2);
  for (const Tri& t : iface.triangles) {
    const Vec3 n = cross(sub(set.positions[t[1]], set.positions[t[0]]),
                         sub(set.positions[t[2]], set.positions[t[0]]));
    for (uint32_t v : t) {
      Vec3& s = normal[v];
      for (int k = 0; k < 3; ++k) s[k] += n[k];
    }
  }
  if (normal.empty()) return out;
  // Eq. (12): centroid of the interface's vertices (each once).
  std::vector<uint32_t> verts;
  verts.reserve(normal.size());
  for (const auto& [v, n] : normal) verts.push_back(v);
  std::sort(verts.begin(), verts.end());  // a fixed summation order
  for (uint32_t v : verts)
    for (int k = 0; k < 3; ++k) out.centroid[k] += set.positions[v][k];
  for (int k = 0; k < 3; ++k) out.centroid[k] /= static_cast<double>(verts.size());
  // Eq. (13) with unit normals; the normalised value divides by Σ|v_k - c|.
  double radial = 0;
  for (uint32_t v : verts) {
    const Vec3& n = normal[v];
    const double len = std::sqrt(dot(n, n));
    const Vec3 r = sub(set.positions[v], out.centroid);
    radial += std::sqrt(dot(r, r));
    if (len > 0) out.s_c += dot(r, n) / len;
  }
  out.normalized = radial > 0 ? out.s_c / radial : 0;
  out.vertices = verts.size();
  return out;
}

SurroundGraph build_surround_graph(const PartSet& set, double min_convexity) {
  SurroundGraph g;
  g.interfaces.reserve(set.interfaces.size());
  for (const Interface& iface : set.interfaces) {
    InterfaceConvexity c = interface_convexity(set, iface);
    const double m = std::fabs(c.normalized);
    if (m >= min_convexity && m > 0) {
      // Eq. (14): concave from a (s_c < 0) means a surrounds b.
      if (c.s_c < 0) g.edges.push_back({c.a, c.b, m});
      else g.edges.push_back({c.b, c.a, m});
    }
    g.interfaces.push_back(c);
  }
  return g;
}

SurroundOrder surround_order(size_t nodes, const std::vector<SurroundEdge>& edges,
                             const std::vector<double>& weight, const std::vector<char>& active) {
  SurroundOrder out;
  std::vector<std::vector<uint32_t>> succ(nodes);
  std::vector<size_t> indegree(nodes, 0);
  for (const SurroundEdge& e : edges) {
    if (e.outer >= nodes || e.inner >= nodes || !active[e.outer] || !active[e.inner]) continue;
    succ[e.outer].push_back(e.inner);
    ++indegree[e.inner];
  }

  // Nodes on cycles, for the record (Boost's Tarjan).
  {
    using G = boost::adjacency_list<boost::vecS, boost::vecS, boost::directedS>;
    G graph(nodes);
    for (uint32_t u = 0; u < nodes; ++u)
      for (uint32_t v : succ[u]) boost::add_edge(u, v, graph);
    std::vector<int> comp(nodes, 0);
    const int ncomp = boost::strong_components(graph, comp.data());
    std::vector<size_t> size(static_cast<size_t>(ncomp), 0);
    for (uint32_t u = 0; u < nodes; ++u)
      if (active[u]) ++size[static_cast<size_t>(comp[u])];
    for (uint32_t u = 0; u < nodes; ++u)
      if (active[u] && size[static_cast<size_t>(comp[u])] > 1) out.in_cycles.push_back(u);
  }

  auto heavier = [&](uint32_t x, uint32_t y) {
    return weight[x] != weight[y] ? weight[x] > weight[y] : x < y;
  };
  std::vector<char> done(nodes, 0);
  size_t left = 0;
  for (uint32_t u = 0; u < nodes; ++u) left += active[u] ? 1 : 0;
  while (left > 0) {
    // Ready nodes: no edge from an active node not yet ordered. Few parts, so
    // a scan per step is cheaper than a heap.
    int64_t pick = -1;
    for (uint32_t u = 0; u < nodes; ++u) {
      if (!active[u] || done[u] || indegree[u] != 0) continue;
      if (pick < 0 || heavier(u, static_cast<uint32_t>(pick))) pick = u;
    }
    if (pick < 0) {  // a cycle: the largest remaining part first (§3.4)
      for (uint32_t u = 0; u < nodes; ++u) {
        if (!active[u] || done[u]) continue;
        if (pick < 0 || heavier(u, static_cast<uint32_t>(pick))) pick = u;
      }
      out.cycle_breaks.push_back(static_cast<uint32_t>(pick));
    }
    const auto p = static_cast<uint32_t>(pick);
    done[p] = 1;
    --left;
    out.order.push_back(p);
    for (uint32_t v : succ[p])
      if (indegree[v] > 0) --indegree[v];
  }
  return out;
}

}  // namespace volseg::extract
