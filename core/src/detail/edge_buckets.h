// A triangle mesh's half-edges grouped by undirected edge, without a full
// sort: a counting sort on the edge's lower vertex (the vertices are dense),
// then each vertex's few records by (higher vertex, face). The records come
// out in the order a full sort by (low, high, face) would give, so the two
// halves of an edge are adjacent and in face order. verify.cpp (manifold
// checks) and extract/part_faces.cpp (convex edges) both read a mesh this way.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "volseg/mesh.h"

namespace volseg::detail {

// make(face, k, lo, hi) builds the record of the half-edge from corner k to
// corner k + 1 of `face`; Rec must have `hi` and `face` members. Returns the
// records; start[v] .. start[v + 1] are those whose lower vertex is v.
// Every vertex index must be below num_vertices.
template <class Rec, class Make>
std::vector<Rec> edges_by_low_vertex(const std::vector<Tri>& triangles, size_t num_vertices,
                                     Make make, std::vector<uint32_t>& start) {
  start.assign(num_vertices + 1, 0);
  for (const Tri& t : triangles)
    for (int k = 0; k < 3; ++k) ++start[std::min(t[k], t[(k + 1) % 3]) + 1];
  for (size_t v = 0; v < num_vertices; ++v) start[v + 1] += start[v];
  std::vector<uint32_t> fill(start.begin(), start.end() - 1);
  std::vector<Rec> out(start[num_vertices]);
  for (uint32_t f = 0; f < triangles.size(); ++f) {
    const Tri& t = triangles[f];
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = t[k], b = t[(k + 1) % 3];
      out[fill[std::min(a, b)]++] = make(f, k, std::min(a, b), std::max(a, b));
    }
  }
  for (size_t v = 0; v < num_vertices; ++v)
    std::sort(out.begin() + start[v], out.begin() + start[v + 1], [](const Rec& x, const Rec& y) {
      return x.hi != y.hi ? x.hi < y.hi : x.face < y.face;
    });
  return out;
}

}  // namespace volseg::detail
