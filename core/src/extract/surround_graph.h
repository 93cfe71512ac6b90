// Paper §3.4 "Processing sequence": which part surrounds which (Eq. 12-14),
// and an order from the outermost part inward.
#pragma once

#include <cstdint>
#include <vector>

#include "volseg/mesh.h"
#include "volseg/parts.h"

namespace volseg::extract {

// Eq. (12)-(13) for one interface I_ab, evaluated from part a.
// Convention: n_k is the area-weighted normal at v_k of the interface faces
// as part a sees them, pointing out of a (PartSet::interfaces are oriented
// that way). Seen from b every n_k flips, so s_c(b) = -s_c(a).
//   s_c > 0: I_ab is convex from a, so b surrounds a (edge b -> a);
//   s_c < 0: concave from a, a surrounds b (edge a -> b), Eq. (14).
struct InterfaceConvexity {
  uint32_t a = 0, b = 0;  // part indices, as in PartSet::interfaces
  Vec3 centroid{0, 0, 0};  // c_ab, Eq. (12)
  double s_c = 0;          // Eq. (13) from a
  double normalized = 0;   // s_c / Σ |v_k - c_ab|: the mean cosine, in [-1, 1]
  size_t vertices = 0;
};

struct SurroundEdge {
  uint32_t outer = 0, inner = 0;  // outer surrounds inner
  double convexity = 0;           // |normalized| of the interface
};

struct SurroundGraph {
  std::vector<InterfaceConvexity> interfaces;  // one per PartSet interface, same order
  std::vector<SurroundEdge> edges;             // interfaces with |normalized| >= min_convexity
};

InterfaceConvexity interface_convexity(const PartSet& set, const Interface& iface);

// Interfaces flatter than min_convexity (|normalized| below it) give no edge:
// their sign is noise (a plane has s_c = 0 up to rounding).
SurroundGraph build_surround_graph(const PartSet& set, double min_convexity);

// Kahn's topological order of the nodes with active[node], restricted to the
// edges between them, outermost first; among ready nodes the larger weight
// (volume) goes first, ties by index. When no node is ready the graph has a
// cycle: the largest remaining node is taken (paper: "we temporarily start
// with the largest volume part") and listed in cycle_breaks.
struct SurroundOrder {
  std::vector<uint32_t> order;
  std::vector<uint32_t> cycle_breaks;
  std::vector<uint32_t> in_cycles;  // nodes on a directed cycle (strong components > 1)
};
SurroundOrder surround_order(size_t nodes, const std::vector<SurroundEdge>& edges,
                             const std::vector<double>& weight, const std::vector<char>& active);

}  // namespace volseg::extract
