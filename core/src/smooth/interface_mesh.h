// One interface (a pair of parts) as a surface mesh with local vertex ids:
// the one-rings (Eq. 9's E) and the Laplacian weights (Eq. 10) of §3.3.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "detail/vec3_ops.h"
#include "volseg/mesh.h"
#include "volseg/smooth.h"

namespace volseg::smooth {

inline constexpr uint32_t kNone = 0xFFFFFFFFu;

inline double tri_area(const Vec3& a, const Vec3& b, const Vec3& c) {
  return 0.5 * norm(cross(sub(b, a), sub(c, a)));
}

struct IfaceMesh {
  std::vector<uint32_t> global;           // local -> global vertex
  std::vector<Tri> tris;                  // local ids
  std::vector<uint32_t> adj_off, adj;     // CSR neighbours (Eq. 9's E), sorted per vertex
  std::vector<double> w;                  // Eq. 10 w_ij, parallel to adj, summing to 1 per vertex
  std::vector<std::array<uint32_t, 2>> opposite;  // per adj entry: the corners facing edge ij (kNone: none)
  std::vector<uint32_t> tri_off, tri_of;  // CSR vertex -> its triangles (indices into tris)
  std::vector<uint32_t> free;             // local ids with a gene
  std::vector<double> loop_dist;          // along the interface from its outer vertices
  // colour_free_vertices (kVertex): a colour per free vertex (kNone: not free),
  // and the free vertices by colour (CSR), each class in local-id order.
  std::vector<uint32_t> colour, colour_off, by_colour;
};

// The local mesh of `triangles` (global ids): local ids in order of first
// use, CSR one-rings, uniform weights, the corners facing each edge.
// local_of: all kNone on entry and on return, one entry per global vertex.
void build_iface_mesh(const std::vector<Tri>& triangles, std::vector<uint32_t>& local_of, IfaceMesh& m);

// Colours of the free vertices (m.free set) such that no two of one colour
// share a term of Eq. 11: neither neighbours nor with a free common neighbour.
void colour_free_vertices(IfaceMesh& m);

// Eq. 9: d_v = sum_j w_vj v_j - v_v with the normalised weights of Eq. 10.
Vec3 laplacian(const IfaceMesh& m, const std::vector<Vec3>& p, uint32_t v);

// Eq. 10 for the free vertices: omega = 1 (the paper), or omega_ij = cot a +
// cot b of the corners facing edge ij, clamped at 0. p: local positions.
void set_weights(IfaceMesh& m, const std::vector<Vec3>& p, LaplacianWeights kind);

// Eq. 11: f* = A + gamma * sum |d_i| over the free vertices, p: local positions.
double fitness(const IfaceMesh& m, const std::vector<Vec3>& p, double gamma);

// Each local vertex's share of surface_metrics' (metrics.h) Σ |H| A_v: the
// cotangent Laplacian's |L x|_v / 2; -1 on the boundary (edges not used
// twice) and at zero area. pos: global positions.
std::vector<double> vertex_abs_h(const IfaceMesh& m, const std::vector<Vec3>& pos);

}  // namespace volseg::smooth
