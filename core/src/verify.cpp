// The only file of the parts checks that sees CGAL: exact predicates for the
// face-pair tests, box_intersection_d to find the candidate pairs.
#include "volseg/verify.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/box_intersection_d.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <functional>
#include <numeric>
#include <optional>
#include <sstream>
#include <tuple>
#include <unordered_map>

#include "detail/edge_buckets.h"

namespace volseg {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_3;
using Box = CGAL::Box_intersection_d::Box_with_info_d<double, 3, uint32_t,
                                                      CGAL::Box_intersection_d::ID_FROM_BOX_ADDRESS>;

constexpr uint32_t kNone = 0xFFFFFFFFu;

struct Dsu {
  std::vector<uint32_t> parent;
  explicit Dsu(size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0u); }
  uint32_t find(uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  }
  void unite(uint32_t a, uint32_t b) { parent[find(a)] = find(b); }
};

Point to_point(const Vec3& v) { return Point(v[0], v[1], v[2]); }

// Signed volume of some faces against origin o (divergence theorem).
double tri_volume(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& o) {
  double ax = a[0] - o[0], ay = a[1] - o[1], az = a[2] - o[2];
  double bx = b[0] - o[0], by = b[1] - o[1], bz = b[2] - o[2];
  double cx = c[0] - o[0], cy = c[1] - o[1], cz = c[2] - o[2];
  return (ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)) / 6.0;
}

double tri_area(const Vec3& a, const Vec3& b, const Vec3& c) {
  double ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
  double vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
  double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
  return 0.5 * std::sqrt(nx * nx + ny * ny + nz * nz);
}

Vec3 box_center(const std::vector<Vec3>& positions) {
  BoundingBox b = bounding_box(positions);
  return {(b.min[0] + b.max[0]) / 2, (b.min[1] + b.max[1]) / 2, (b.min[2] + b.max[2]) / 2};
}

std::array<uint32_t, 3> sorted(const Tri& t) {
  std::array<uint32_t, 3> s{t[0], t[1], t[2]};
  std::sort(s.begin(), s.end());
  return s;
}

// Rotation of an oriented triangle that starts at its smallest index.
Tri canonical(const Tri& t) {
  int m = (t[0] < t[1]) ? (t[0] < t[2] ? 0 : 2) : (t[1] < t[2] ? 1 : 2);
  return {t[m], t[(m + 1) % 3], t[(m + 2) % 3]};
}

struct TriHash {
  size_t operator()(const std::array<uint32_t, 3>& k) const {
    uint64_t h = 1469598103934665603ull;
    for (uint32_t v : k) h = (h ^ v) * 1099511628211ull;
    return static_cast<size_t>(h);
  }
};

// True when faces f and g of the soup meet other than in what they share.
bool faces_intersect(const std::vector<Point>& P, const Tri& F, const Tri& G) {
  int fi[3], gj[3], shared = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (F[i] == G[j]) fi[shared] = i, gj[shared] = j, ++shared;
  if (shared == 3) return true;  // the same triangle twice
  if (shared == 2) {
    // A shared edge ab: only a fold (d coplanar, on c's side of ab) overlaps.
    const Point& a = P[F[fi[0]]];
    const Point& b = P[F[fi[1]]];
    const Point& c = P[F[3 - fi[0] - fi[1]]];
    const Point& d = P[G[3 - gj[0] - gj[1]]];
    return CGAL::coplanar(a, b, c, d) && CGAL::coplanar_orientation(a, b, c, d) == CGAL::POSITIVE;
  }
  K::Triangle_3 tf(P[F[0]], P[F[1]], P[F[2]]), tg(P[G[0]], P[G[1]], P[G[2]]);
  if (shared == 1) {
    // A shared vertex: they meet elsewhere iff an opposite edge meets the other face.
    int i = fi[0], j = gj[0];
    K::Segment_3 sf(P[F[(i + 1) % 3]], P[F[(i + 2) % 3]]);
    K::Segment_3 sg(P[G[(j + 1) % 3]], P[G[(j + 2) % 3]]);
    return CGAL::do_intersect(tf, sg) || CGAL::do_intersect(tg, sf);
  }
  return CGAL::do_intersect(tf, tg);
}

struct SoupPairs {
  size_t pairs = 0, degenerate = 0;
  std::vector<std::pair<uint32_t, uint32_t>> first;
  std::string error;
};

// on_pair, if given, sees every intersecting pair (f, g) as the box search
// reports it; degenerate, if given, gets 1 for each face left out as degenerate.
SoupPairs find_soup_pairs(const std::vector<Vec3>& positions, const std::vector<Tri>& triangles,
                          size_t max_listed, const std::function<void(uint32_t, uint32_t)>& on_pair = {},
                          std::vector<char>* degenerate = nullptr) {
  SoupPairs out;
  if (degenerate) degenerate->assign(triangles.size(), 0);
  try {
    std::vector<Point> P;
    P.reserve(positions.size());
    for (const Vec3& v : positions) P.push_back(to_point(v));
    std::vector<Box> boxes;
    boxes.reserve(triangles.size());
    for (uint32_t f = 0; f < triangles.size(); ++f) {
      const Tri& t = triangles[f];
      if (t[0] >= P.size() || t[1] >= P.size() || t[2] >= P.size() || t[0] == t[1] ||
          t[1] == t[2] || t[0] == t[2] || CGAL::collinear(P[t[0]], P[t[1]], P[t[2]])) {
        ++out.degenerate;
        if (degenerate) (*degenerate)[f] = 1;
        continue;
      }
      boxes.emplace_back(P[t[0]].bbox() + P[t[1]].bbox() + P[t[2]].bbox(), f);
    }
    std::vector<const Box*> ptrs;
    ptrs.reserve(boxes.size());
    for (const Box& b : boxes) ptrs.push_back(&b);
    auto callback = [&](const Box* b, const Box* c) {
      uint32_t f = b->info(), g = c->info();
      if (!faces_intersect(P, triangles[f], triangles[g])) return;
      ++out.pairs;
      if (out.first.size() < max_listed) out.first.emplace_back(std::min(f, g), std::max(f, g));
      if (on_pair) on_pair(f, g);
    };
    // Cutoff as in CGAL's own self_intersections(): fewer, larger leaves.
    CGAL::box_self_intersection_d<CGAL::Sequential_tag>(ptrs.begin(), ptrs.end(), callback,
                                                        std::ptrdiff_t{2000});
  } catch (const std::exception& e) {
    out.error = std::string("CGAL: ") + e.what();
  } catch (...) {
    out.error = "CGAL: unknown exception";
  }
  std::sort(out.first.begin(), out.first.end());
  return out;
}

std::string part_name(const Part& p) {
  return "part " + std::to_string(p.index) + " (region " + std::to_string(p.region) + ", label " +
         std::to_string(p.label) + ")";
}

std::string vertex_name(const Part& p, uint32_t v) {
  std::string s = std::to_string(v);
  if (v < p.global_vertex.size()) s += "/g" + std::to_string(p.global_vertex[v]);
  return s;
}

template <class T>
std::string join(const std::vector<T>& items) {
  std::ostringstream os;
  for (size_t i = 0; i < items.size(); ++i) os << (i ? " " : "") << items[i];
  return os.str();
}

// Which cavities (components of negative volume) lie inside another
// component: parity of ray crossings with the other components' faces, by
// majority over three skew directions (a ray through an edge counts twice).
std::vector<char> cavities_inside(const TriMesh& m, const std::vector<uint32_t>& comp,
                                  const std::vector<uint32_t>& cavity_comps,
                                  const std::vector<uint32_t>& first_face) {
  using Triangles = std::vector<K::Triangle_3>;
  using Primitive = CGAL::AABB_triangle_primitive<K, Triangles::const_iterator>;
  using Tree = CGAL::AABB_tree<CGAL::AABB_traits<K, Primitive>>;
  Triangles tris;
  std::vector<uint32_t> tri_comp;
  for (size_t f = 0; f < m.triangles.size(); ++f) {
    const Tri& t = m.triangles[f];
    K::Triangle_3 tri(to_point(m.positions[t[0]]), to_point(m.positions[t[1]]),
                      to_point(m.positions[t[2]]));
    if (tri.is_degenerate()) continue;  // reported by the intersection test
    tris.push_back(tri);
    tri_comp.push_back(comp[f]);
  }
  Tree tree(tris.begin(), tris.end());
  static const double kDirs[3][3] = {
      {0.5377, 0.8212, 0.1913}, {-0.3137, 0.2719, 0.9098}, {0.7071, -0.6133, -0.3519}};
  std::vector<char> inside(cavity_comps.size(), 0);
  std::vector<Primitive::Id> hits;
  for (size_t i = 0; i < cavity_comps.size(); ++i) {
    const uint32_t c = cavity_comps[i];
    const Point q = to_point(m.positions[m.triangles[first_face[c]][0]]);
    int votes = 0;
    for (const auto& d : kDirs) {
      hits.clear();
      tree.all_intersected_primitives(K::Ray_3(q, K::Vector_3(d[0], d[1], d[2])),
                                      std::back_inserter(hits));
      size_t crossings = 0;
      for (auto it : hits) crossings += tri_comp[static_cast<size_t>(it - tris.begin())] != c;
      votes += static_cast<int>(crossings % 2);
    }
    inside[i] = votes >= 2;
  }
  return inside;
}

}  // namespace

SoupIntersections soup_self_intersections(const std::vector<Vec3>& positions,
                                          const std::vector<Tri>& triangles, size_t max_listed) {
  SoupPairs r = find_soup_pairs(positions, triangles, max_listed);
  return {r.pairs, r.degenerate, std::move(r.first), std::move(r.error)};
}

namespace {

// What check_part finds before the self-intersection test, with the lists
// its message names.
struct PartScan {
  PartCheck pc;
  bool done = false;  // malformed: pc is final
  std::vector<std::string> boundary_list, nonmanifold_list, misoriented_list, fan_list;
  size_t pieces = 0;
  uint32_t first_label_face = kNone;
};

PartScan scan_part(const Part& part, const VerifyOptions& options) {
  PartScan scan;
  PartCheck& pc = scan.pc;
  pc.part = part.index;
  const TriMesh& m = part.mesh;
  const size_t nf = m.triangles.size(), nv = m.positions.size();
  pc.faces = nf;
  pc.vertices = nv;
  const std::string name = part_name(part);

  // Structure first: nothing below may index out of range.
  if (m.face_labels.size() != nf) ++pc.invalid;
  if (!part.global_vertex.empty() && part.global_vertex.size() != nv) ++pc.invalid;
  size_t first_bad = kNone;
  for (size_t f = 0; f < nf; ++f)
    for (uint32_t v : m.triangles[f])
      if (v >= nv) {
        ++pc.invalid;
        if (first_bad == kNone) first_bad = f;
      }
  if (nf == 0) ++pc.invalid;
  if (pc.invalid) {
    pc.message = name + ": malformed mesh (" + std::to_string(nf) + " faces, " +
                 std::to_string(m.face_labels.size()) + " labels, " + std::to_string(nv) +
                 " vertices, " + std::to_string(part.global_vertex.size()) + " global ids" +
                 (first_bad != kNone ? ", face " + std::to_string(first_bad) +
                                           " has an index out of range"
                                     : std::string()) +
                 ")";
    scan.done = true;
    return scan;
  }

  // Edges: (lo, hi, face, lo->hi?) sorted, one group per undirected edge.
  struct EdgeRec {
    uint32_t lo, hi, face;
    bool forward;
  };
  std::vector<uint32_t> lo_start;
  const std::vector<EdgeRec> edges = detail::edges_by_low_vertex<EdgeRec>(
      m.triangles, nv,
      [&](uint32_t f, int k, uint32_t lo, uint32_t hi) {
        return EdgeRec{lo, hi, f, m.triangles[f][k] < m.triangles[f][(k + 1) % 3]};
      },
      lo_start);
  Dsu faces(nf);
  auto& boundary_list = scan.boundary_list;
  auto& nonmanifold_list = scan.nonmanifold_list;
  auto& misoriented_list = scan.misoriented_list;
  auto edge_name = [&](const EdgeRec& e) {
    return "(" + vertex_name(part, e.lo) + "," + vertex_name(part, e.hi) + ")";
  };
  for (size_t i = 0; i < edges.size();) {
    size_t j = i;
    while (j < edges.size() && edges[j].lo == edges[i].lo && edges[j].hi == edges[i].hi) ++j;
    const size_t n = j - i;
    for (size_t k = i + 1; k < j; ++k) faces.unite(edges[i].face, edges[k].face);
    if (n == 1) {
      if (pc.boundary_edges++ < options.max_listed) boundary_list.push_back(edge_name(edges[i]));
    } else if (n > 2) {
      if (pc.nonmanifold_edges++ < options.max_listed)
        nonmanifold_list.push_back(edge_name(edges[i]));
    } else if (edges[i].forward == edges[i + 1].forward) {
      if (pc.misoriented_edges++ < options.max_listed)
        misoriented_list.push_back(edge_name(edges[i]));
    }
    i = j;
  }

  // Fans around each vertex: components of its link graph, whose nodes are
  // the opposite vertices and whose edges are the incident faces. The nodes
  // are numbered as met (slot[w], valid where stamp[w] is the vertex): one
  // forest for every vertex, no sort.
  std::vector<uint32_t> start(nv + 1, 0), incident(3 * nf);
  for (const Tri& t : m.triangles)
    for (uint32_t v : t) ++start[v + 1];
  for (size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  {
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (uint32_t f = 0; f < nf; ++f)
      for (uint32_t v : m.triangles[f]) incident[fill[v]++] = f;
  }
  auto& fan_list = scan.fan_list;
  std::vector<uint32_t> stamp(nv, kNone), slot(nv), fan;
  auto root = [&](uint32_t x) {
    while (fan[x] != x) x = fan[x] = fan[fan[x]];
    return x;
  };
  for (uint32_t v = 0; v < nv; ++v) {
    if (start[v] == start[v + 1]) continue;  // unused vertex
    fan.clear();
    auto at = [&](uint32_t w) {
      if (stamp[w] != v) {
        stamp[w] = v, slot[w] = static_cast<uint32_t>(fan.size());
        fan.push_back(slot[w]);
      }
      return slot[w];
    };
    for (uint32_t i = start[v]; i < start[v + 1]; ++i) {
      const Tri& t = m.triangles[incident[i]];
      uint32_t a = kNone, b = kNone;
      for (uint32_t w : t)
        if (w != v) (a == kNone ? a : b) = w;
      if (a == kNone) continue;
      const uint32_t ia = at(a);
      if (b == kNone) continue;
      const uint32_t rb = root(at(b));
      fan[root(ia)] = rb;
    }
    size_t fans = 0;
    for (uint32_t i = 0; i < fan.size(); ++i) fans += fan[i] == i;
    if (fans > 1 && pc.nonmanifold_vertices++ < options.max_listed)
      fan_list.push_back(vertex_name(part, v) + " (" + std::to_string(fans) + " fans)");
  }

  // Components and their volumes; negative ones are cavities of a piece.
  const Vec3 o = box_center(m.positions);
  std::vector<uint32_t> comp(nf);
  std::vector<uint32_t> comp_of_root(nf, kNone);
  std::vector<double> comp_volume;
  std::vector<uint32_t> comp_first_face;
  for (uint32_t f = 0; f < nf; ++f) {
    uint32_t r = faces.find(f);
    if (comp_of_root[r] == kNone) {
      comp_of_root[r] = static_cast<uint32_t>(comp_volume.size());
      comp_volume.push_back(0);
      comp_first_face.push_back(f);
    }
    comp[f] = comp_of_root[r];
    const Tri& t = m.triangles[f];
    comp_volume[comp[f]] += tri_volume(m.positions[t[0]], m.positions[t[1]], m.positions[t[2]], o);
  }
  pc.components = comp_volume.size();
  for (double v : comp_volume) pc.volume_mm3 += v;
  size_t& pieces = scan.pieces;
  std::vector<uint32_t> cavity_comps;
  for (uint32_t c = 0; c < comp_volume.size(); ++c) {
    if (comp_volume[c] > 0) {
      ++pieces;
    } else {
      ++pc.cavities;
      cavity_comps.push_back(c);
    }
  }
  if (!cavity_comps.empty()) {
    try {
      for (char in : cavities_inside(m, comp, cavity_comps, comp_first_face))
        pc.cavities_outside += !in;
    } catch (...) {
      pc.cavities_outside = pc.cavities;  // CGAL failed: do not vouch for the cavities
    }
  }

  // Labels.
  for (uint32_t f = 0; f < nf; ++f)
    if (m.face_labels[f] != part.label && pc.label_mismatches++ == 0) scan.first_label_face = f;
  return scan;
}

// The part's check from its scan and its self-intersection test (si; empty
// when not asked for): the flags and the message of the first problem.
PartCheck finish_part(PartScan&& scan, const Part& part, SoupPairs si) {
  PartCheck pc = std::move(scan.pc);
  const TriMesh& m = part.mesh;
  const std::string name = part_name(part);
  const size_t pieces = scan.pieces;
  const uint32_t first_label_face = scan.first_label_face;
  pc.self_intersections = si.pairs;
  pc.degenerate_faces = si.degenerate;
  const std::vector<std::pair<uint32_t, uint32_t>> si_first = std::move(si.first);
  const std::string si_error = std::move(si.error);

  pc.closed = pc.boundary_edges == 0;
  pc.manifold_edges = pc.nonmanifold_edges == 0;
  pc.manifold_vertices = pc.nonmanifold_vertices == 0;
  pc.oriented = pc.misoriented_edges == 0;
  pc.outward = pc.volume_mm3 > 0 && pc.cavities_outside == 0;
  pc.connected = pieces == 1;
  pc.intersection_free = pc.self_intersections == 0 && pc.degenerate_faces == 0 && si_error.empty();
  pc.single_label = pc.label_mismatches == 0;

  std::ostringstream msg;
  msg << name << ": ";
  if (!pc.closed) {
    msg << pc.boundary_edges << " boundary edges, first " << join(scan.boundary_list);
  } else if (!pc.manifold_edges) {
    msg << pc.nonmanifold_edges << " edges with more than two faces, first "
        << join(scan.nonmanifold_list);
  } else if (!pc.manifold_vertices) {
    msg << pc.nonmanifold_vertices << " non-manifold vertices, first " << join(scan.fan_list);
  } else if (!pc.oriented) {
    msg << pc.misoriented_edges << " edges whose faces disagree on winding, first "
        << join(scan.misoriented_list);
  } else if (!pc.outward) {
    if (pc.volume_mm3 <= 0) msg << "signed volume " << pc.volume_mm3 << " mm^3 is not positive";
    else msg << pc.cavities_outside << " inward-oriented shells lie outside the part";
  } else if (!pc.connected) {
    msg << pieces << " separate pieces (" << pc.components << " surface components, "
        << pc.cavities << " cavities)";
  } else if (!si_error.empty()) {
    msg << "self-intersection test failed: " << si_error;
  } else if (pc.self_intersections) {
    msg << pc.self_intersections << " intersecting face pairs, first";
    for (auto [f, g] : si_first) msg << " (" << f << "," << g << ")";
  } else if (pc.degenerate_faces) {
    msg << pc.degenerate_faces << " degenerate faces";
  } else if (!pc.single_label) {
    msg << pc.label_mismatches << " faces not labelled " << part.label << ", first face "
        << first_label_face << " labelled " << m.face_labels[first_label_face];
  }
  if (!pc.ok()) pc.message = msg.str();
  return pc;
}

}  // namespace

PartCheck check_part(const Part& part, const VerifyOptions& options) {
  PartScan scan = scan_part(part, options);
  if (scan.done) return std::move(scan.pc);
  SoupPairs si;
  if (options.self_intersections) si = find_soup_pairs(part.mesh.positions, part.mesh.triangles, options.max_listed);
  return finish_part(std::move(scan), part, std::move(si));
}

namespace {

// The parts' own self-intersection tests read off the union's (the overlap
// check's), instead of a second box search per part. A part's faces are in
// the union soup once each; where its global ids are one-to-one and its
// positions are the global ones bit for bit, every predicate sees the same
// points and the same shared vertices, and the box search reports every pair
// of overlapping boxes whatever else is in the soup: the pairs inside the part
// are exactly those its own test finds. Otherwise (or when the union's test
// failed, or a part has more pairs than it lists) the part runs its own test.
struct PartSoups {
  static constexpr size_t kMostPairs = size_t{1} << 20;  // pairs inside parts kept, at most
  bool usable = false;
  std::vector<char> exact;                        // per part: as above
  std::vector<std::vector<uint32_t>> union_face;  // per part: the soup face of each of its faces
  std::vector<char> degenerate;                   // per soup face
  std::vector<std::array<uint32_t, 3>> within;    // (part, soup f, soup g): pairs inside one part

  // find_soup_pairs on the part's own faces, or nullopt where not known.
  std::optional<SoupPairs> of(uint32_t part, size_t max_listed) const {
    if (!usable || !exact[part]) return std::nullopt;
    SoupPairs r;
    const std::vector<uint32_t>& uf = union_face[part];
    for (uint32_t u : uf) r.degenerate += degenerate[u];
    std::unordered_map<uint32_t, uint32_t> local;  // soup face -> the part's face, for its pairs only
    for (const auto& w : within)
      if (w[0] == part) local[w[1]] = local[w[2]] = kNone;
    if (local.empty()) return r;
    for (uint32_t f = 0; f < uf.size(); ++f)
      if (auto it = local.find(uf[f]); it != local.end()) it->second = f;
    for (const auto& w : within) {
      if (w[0] != part) continue;
      if (++r.pairs > max_listed) return std::nullopt;  // which ones its own test lists is its box order
      const uint32_t f = local.at(w[1]), g = local.at(w[2]);
      r.first.emplace_back(std::min(f, g), std::max(f, g));
    }
    std::sort(r.first.begin(), r.first.end());
    return r;
  }
};

// check_overlap; with `soups`, also what PartSoups needs.
OverlapCheck overlap_of(const PartSet& set, double reference_volume, const VerifyOptions& options,
                        PartSoups* soups) {
  OverlapCheck oc;
  oc.reference_volume_mm3 = reference_volume;
  oc.volume_rel_tol = options.volume_rel_tol;
  const auto& P = set.positions;
  const Vec3 o = box_center(P);

  std::vector<Tri> soup;
  std::vector<std::pair<int32_t, int32_t>> owners;  // parts owning each soup face
  std::unordered_map<std::array<uint32_t, 3>, uint32_t, TriHash> shared;
  std::string first_invalid;
  const size_t np = set.parts.size();
  std::vector<uint32_t> stamp;  // per global vertex: 1 + the last part that used it
  if (soups) {
    soups->usable = options.self_intersections;
    for (size_t i = 0; i < np; ++i) soups->usable = soups->usable && set.parts[i].index == i;
    soups->exact.assign(np, 0);
    soups->union_face.assign(np, {});
    if (soups->usable) stamp.assign(P.size(), 0);
  }
  std::vector<int32_t> merged_twice;  // parts owning a soup face that stands for two of one part's or three faces
  for (const Part& p : set.parts) {
    bool valid = p.global_vertex.size() == p.mesh.positions.size() &&
                 p.face_neighbor.size() == p.mesh.triangles.size();
    for (uint32_t g : p.global_vertex) valid = valid && g < P.size();
    for (const Tri& t : p.mesh.triangles)
      for (uint32_t v : t) valid = valid && v < p.global_vertex.size();
    if (!valid) {
      if (oc.invalid++ == 0) first_invalid = part_name(p);
      continue;
    }
    std::vector<uint32_t>* union_face = nullptr;
    if (soups && soups->usable) {
      char exact = 1;
      for (size_t k = 0; k < p.global_vertex.size(); ++k) {
        const uint32_t g = p.global_vertex[k];
        exact &= stamp[g] != p.index + 1 && std::memcmp(&p.mesh.positions[k], &P[g], sizeof(Vec3)) == 0;
        stamp[g] = p.index + 1;
      }
      soups->exact[p.index] = exact;
      union_face = &soups->union_face[p.index];
      union_face->resize(p.mesh.triangles.size());
    }
    for (size_t f = 0; f < p.mesh.triangles.size(); ++f) {
      const Tri& t = p.mesh.triangles[f];
      Tri g{p.global_vertex[t[0]], p.global_vertex[t[1]], p.global_vertex[t[2]]};
      oc.volume_sum_mm3 += tri_volume(P[g[0]], P[g[1]], P[g[2]], o);
      if (union_face) (*union_face)[f] = static_cast<uint32_t>(soup.size());
      if (p.face_neighbor[f] >= 0) {
        // Interface faces appear in both parts: test each once.
        auto [it, inserted] = shared.try_emplace(sorted(g), static_cast<uint32_t>(soup.size()));
        if (!inserted) {
          auto& own = owners[it->second];
          if (own.first == static_cast<int32_t>(p.index) || own.second >= 0)
            merged_twice.insert(merged_twice.end(), {own.first, own.second, static_cast<int32_t>(p.index)});
          own.second = static_cast<int32_t>(p.index);
          if (union_face) (*union_face)[f] = it->second;
          continue;
        }
      }
      soup.push_back(g);
      owners.emplace_back(static_cast<int32_t>(p.index), -1);
    }
  }
  if (soups && soups->usable)
    for (int32_t part : merged_twice)
      if (part >= 0) soups->exact[static_cast<size_t>(part)] = 0;
  oc.relative_volume_error = std::fabs(oc.volume_sum_mm3 - reference_volume) /
                             std::max(std::fabs(reference_volume), 1e-300);
  oc.union_faces = soup.size();
  std::string si_error;
  std::vector<std::pair<uint32_t, uint32_t>> first;
  if (options.self_intersections) {
    oc.checked_intersections = true;
    std::function<void(uint32_t, uint32_t)> on_pair;
    if (soups && soups->usable)
      on_pair = [&](uint32_t f, uint32_t g) {
        for (int32_t part : {owners[f].first, owners[f].second})
          if (part >= 0 && (part == owners[g].first || part == owners[g].second)) {
            if (soups->within.size() == PartSoups::kMostPairs) soups->usable = false;
            if (soups->usable) soups->within.push_back({static_cast<uint32_t>(part), f, g});
          }
      };
    SoupPairs si = find_soup_pairs(P, soup, 1, on_pair, soups && soups->usable ? &soups->degenerate : nullptr);
    if (soups && !si.error.empty()) soups->usable = false;
    oc.intersecting_pairs = si.pairs;
    oc.degenerate_faces = si.degenerate;
    si_error = std::move(si.error);
    if (!si.first.empty()) {
      oc.first_parts = {owners[si.first[0].first].first, owners[si.first[0].second].first};
      first = std::move(si.first);
    }
    if (!si_error.empty()) ++oc.invalid;
  }

  std::ostringstream msg;
  if (oc.invalid && !first_invalid.empty()) {
    msg << oc.invalid << " parts have indices out of range, first " << first_invalid;
  } else if (!si_error.empty()) {
    msg << "intersection test failed: " << si_error;
  } else if (oc.intersecting_pairs) {
    auto [f, g] = first[0];
    msg << oc.intersecting_pairs << " intersecting face pairs between or within parts, first: "
        << "a face of part " << owners[f].first;
    if (owners[f].second >= 0) msg << "/" << owners[f].second;
    msg << " and a face of part " << owners[g].first;
    if (owners[g].second >= 0) msg << "/" << owners[g].second;
  } else if (oc.degenerate_faces) {
    msg << oc.degenerate_faces << " degenerate faces";
  } else if (oc.relative_volume_error > oc.volume_rel_tol) {
    msg << "the parts' volumes add up to " << oc.volume_sum_mm3 << " mm^3, not "
        << reference_volume << " (relative error " << oc.relative_volume_error << ")";
  }
  if (!oc.ok()) oc.message = msg.str();
  return oc;
}

}  // namespace

OverlapCheck check_overlap(const PartSet& set, double reference_volume, const VerifyOptions& options) {
  return overlap_of(set, reference_volume, options, nullptr);
}

namespace {

// What check_partset's message names: the first problem of each kind its
// steps find.
struct PartSetFirsts {
  std::string failed, iface, list;
  bool input_ok = false;
  uint32_t bad_input = kNone, uncovered = kNone, nonconforming = kNone;
};

// The parts' own checks (in parallel, each into its slot) and the overlap
// test (which reads only the set) side by side on the two cores. Each part's
// self-intersections are then read off the overlap test's (PartSoups), or
// tested on their own where they cannot be.
void check_each_part(const PartSet& set, const VerifyOptions& options, PartSetCheck& pc) {
  const size_t np = set.parts.size();
  pc.parts.resize(np);
  std::vector<PartScan> scans(np);
  PartSoups soups;
  tbb::parallel_invoke(
      [&] { tbb::parallel_for(size_t{0}, np, [&](size_t i) { scans[i] = scan_part(set.parts[i], options); }); },
      [&] { pc.overlap = overlap_of(set, pc.input_volume_mm3, options, &soups); });
  tbb::parallel_for(size_t{0}, np, [&](size_t i) {
    const Part& part = set.parts[i];
    if (scans[i].done) {
      pc.parts[i] = std::move(scans[i].pc);
      return;
    }
    SoupPairs si;
    if (options.self_intersections) {
      std::optional<SoupPairs> known = soups.of(static_cast<uint32_t>(i), options.max_listed);
      si = known ? std::move(*known) : find_soup_pairs(part.mesh.positions, part.mesh.triangles, options.max_listed);
    }
    pc.parts[i] = finish_part(std::move(scans[i]), part, std::move(si));
  });
}

// Per part, whether it is usable below (its check found no malformed mesh and
// its per-face arrays, index and global ids are consistent); parts that are
// not are left out of everything after. Counts the failed parts (naming the
// first), sums the usable ones' volumes and counts their stale positions.
std::vector<char> usable_parts(const PartSet& set, PartSetCheck& pc, PartSetFirsts& first) {
  const auto& P = set.positions;
  const size_t np = set.parts.size();
  std::vector<char> usable(np, 0);
  for (const Part& p : set.parts) {
    const PartCheck& c = pc.parts[static_cast<size_t>(&p - set.parts.data())];
    bool ok = c.invalid == 0 && p.global_vertex.size() == p.mesh.positions.size() &&
              p.face_neighbor.size() == p.mesh.triangles.size() &&
              p.face_input.size() == p.mesh.triangles.size() && p.index < np &&
              &set.parts[p.index] == &p;
    for (uint32_t g : p.global_vertex) ok = ok && g < P.size();
    if ((!c.ok() || !ok) && pc.failed_parts++ == 0) {
      first.failed = !c.ok() ? c.message
                             : part_name(p) + ": per-face arrays, index or global ids inconsistent";
    }
    if (!ok) continue;
    usable[p.index] = 1;
    pc.volume_sum_mm3 += c.volume_mm3;
    for (size_t i = 0; i < p.global_vertex.size(); ++i)
      if (p.mesh.positions[i] != P[p.global_vertex[i]]) ++pc.stale_positions;
  }
  return usable;
}

// Conformance: the same sums in the same order for `match` and `total`, so
// a conforming face gives exactly 1 and a conforming set exactly 1. Returns
// the usable parts' outer faces as vertex sets (global ids).
std::vector<std::array<uint32_t, 3>> check_conformance(const PartSet& set, const TriMesh& input,
                                                       const std::vector<char>& usable,
                                                       PartSetCheck& pc, PartSetFirsts& first) {
  const size_t ni = input.triangles.size();
  bool input_ok = input.face_labels.size() == ni;
  for (const Tri& t : input.triangles)
    for (uint32_t v : t) input_ok = input_ok && v < input.positions.size();
  first.input_ok = input_ok;
  std::vector<double> match(ni, 0), total(ni, 0);
  std::vector<std::array<uint32_t, 3>> outer_keys;
  for (const Part& p : set.parts) {
    if (!usable[p.index]) continue;
    for (size_t f = 0; f < p.mesh.triangles.size(); ++f) {
      if (p.face_neighbor[f] >= 0) continue;
      const Tri& t = p.mesh.triangles[f];
      outer_keys.push_back(
          sorted({p.global_vertex[t[0]], p.global_vertex[t[1]], p.global_vertex[t[2]]}));
      const uint32_t i = p.face_input[f];
      if (i >= ni || !input_ok) {
        if (pc.bad_face_input++ == 0) first.bad_input = i;
        continue;
      }
      double a = tri_area(p.mesh.positions[t[0]], p.mesh.positions[t[1]], p.mesh.positions[t[2]]);
      total[i] += a;
      if (input.face_labels[i] == p.label) match[i] += a;
    }
  }
  double input_area = 0, weighted = 0, covered = 0;
  if (input_ok) {
    for (size_t i = 0; i < ni; ++i) {
      const Tri& t = input.triangles[i];
      double a = tri_area(input.positions[t[0]], input.positions[t[1]], input.positions[t[2]]);
      input_area += a;
      covered += total[i];
      if (total[i] > 0) {
        weighted += a * (match[i] / total[i]);
        if (match[i] != total[i] && first.nonconforming == kNone)
          first.nonconforming = static_cast<uint32_t>(i);
      } else if (a > 0 && pc.uncovered_input_faces++ == 0) {
        first.uncovered = static_cast<uint32_t>(i);
      }
    }
  }
  pc.conformance = input_area > 0 ? weighted / input_area : 0;
  pc.coverage_relative_error =
      input_area > 0 ? std::fabs(covered - input_area) / input_area : 1.0;
  return outer_keys;
}

// Outer faces against the tet mesh's boundary faces (as vertex sets).
void check_boundary_faces(const TetMesh& tets, std::vector<std::array<uint32_t, 3>> outer_keys,
                          PartSetCheck& pc) {
  std::vector<std::array<uint32_t, 3>> boundary_keys;
  boundary_keys.reserve(tets.boundary.size());
  for (const BoundaryFace& bf : tets.boundary) {
    if (bf.tet >= tets.tets.size() || bf.local > 3) {
      ++pc.missing_boundary_faces;
      continue;
    }
    const auto& t = tets.tets[bf.tet];
    boundary_keys.push_back(
        sorted({t[kTetFace[bf.local][0]], t[kTetFace[bf.local][1]], t[kTetFace[bf.local][2]]}));
  }
  std::sort(boundary_keys.begin(), boundary_keys.end());
  std::sort(outer_keys.begin(), outer_keys.end());
  size_t i = 0, j = 0;
  while (i < boundary_keys.size() || j < outer_keys.size()) {
    if (j == outer_keys.size() || (i < boundary_keys.size() && boundary_keys[i] < outer_keys[j])) {
      ++pc.missing_boundary_faces, ++i;
    } else if (i == boundary_keys.size() || outer_keys[j] < boundary_keys[i]) {
      ++pc.extra_outer_faces, ++j;
    } else {
      ++i, ++j;
    }
  }
}

// An interface face of part `owner` facing part `other`.
struct IfaceRec {
  Tri key;  // canonical rotation, global indices
  uint32_t owner, other;
  auto tie() const { return std::tie(key, owner, other); }
  bool operator<(const IfaceRec& r) const { return tie() < r.tie(); }
};

// Interfaces: each face of part a facing b appears reversed in b, facing a.
// Returns the interface faces sorted; pair_faces gets the number of faces of
// a facing b (key a << 32 | b), for the interface list check.
std::vector<IfaceRec> check_interface_faces(const PartSet& set, const std::vector<char>& usable,
                                            std::unordered_map<uint64_t, size_t>& pair_faces,
                                            PartSetCheck& pc, PartSetFirsts& first) {
  const size_t np = set.parts.size();
  std::vector<IfaceRec> recs;
  for (const Part& p : set.parts) {
    if (!usable[p.index]) continue;
    for (size_t f = 0; f < p.mesh.triangles.size(); ++f) {
      const int32_t q = p.face_neighbor[f];
      if (q < 0) continue;
      const Tri& t = p.mesh.triangles[f];
      Tri g{p.global_vertex[t[0]], p.global_vertex[t[1]], p.global_vertex[t[2]]};
      if (static_cast<size_t>(q) >= np || static_cast<uint32_t>(q) == p.index ||
          !usable[static_cast<size_t>(q)]) {
        if (pc.interface_mismatches++ == 0)
          first.iface =
              part_name(p) + " face " + std::to_string(f) + " names neighbour " + std::to_string(q);
        continue;
      }
      recs.push_back({canonical(g), p.index, static_cast<uint32_t>(q)});
      ++pair_faces[(uint64_t{p.index} << 32) | static_cast<uint32_t>(q)];
    }
  }
  std::sort(recs.begin(), recs.end());
  for (const IfaceRec& r : recs) {
    IfaceRec twin{canonical({r.key[0], r.key[2], r.key[1]}), r.other, r.owner};
    if (!std::binary_search(recs.begin(), recs.end(), twin) && pc.interface_mismatches++ == 0) {
      first.iface = "part " + std::to_string(r.owner) + " face (g" + std::to_string(r.key[0]) +
                    ",g" + std::to_string(r.key[1]) + ",g" + std::to_string(r.key[2]) +
                    ") facing part " + std::to_string(r.other) + " has no reversed twin there";
    }
  }
  return recs;
}

// PartSet::interfaces against the parts' interface faces (recs, pair_faces
// from check_interface_faces): each pair listed once, from the lower part,
// with exactly its faces.
void check_interface_lists(const PartSet& set, const std::vector<IfaceRec>& recs,
                           const std::unordered_map<uint64_t, size_t>& pair_faces, PartSetCheck& pc,
                           PartSetFirsts& first) {
  const size_t np = set.parts.size();
  std::unordered_map<uint64_t, size_t> listed;
  for (const Interface& iface : set.interfaces) {
    const uint64_t key = (uint64_t{iface.a} << 32) | iface.b;
    bool bad = iface.a >= iface.b || iface.b >= np || listed.count(key);
    listed[key] += iface.triangles.size();
    for (const Tri& t : iface.triangles) {
      if (bad) break;
      bad = !std::binary_search(recs.begin(), recs.end(), IfaceRec{canonical(t), iface.a, iface.b});
    }
    if (bad && pc.interface_list_mismatches++ == 0)
      first.list = "interface " + std::to_string(iface.a) + "-" + std::to_string(iface.b) +
                   " lists triangles that are not part " + std::to_string(iface.a) +
                   "'s faces towards part " + std::to_string(iface.b);
  }
  for (const auto& [key, n] : pair_faces) {
    if ((key >> 32) > (key & 0xFFFFFFFFu)) continue;  // listed from the lower part
    auto it = listed.find(key);
    if ((it == listed.end() || it->second != n) && pc.interface_list_mismatches++ == 0)
      first.list = "interface " + std::to_string(key >> 32) + "-" +
                   std::to_string(key & 0xFFFFFFFFu) + " lists " +
                   std::to_string(it == listed.end() ? 0 : it->second) + " of " +
                   std::to_string(n) + " triangles";
  }
}

// The first problem, in the order of the checks.
std::string partset_message(const PartSetCheck& pc, size_t np, const TriMesh& input,
                            const PartSetFirsts& first) {
  std::ostringstream msg;
  if (pc.failed_parts) {
    msg << pc.failed_parts << " of " << np << " parts fail: " << first.failed;
  } else if (!first.input_ok) {
    msg << "the input surface has out-of-range indices or missing labels";
  } else if (pc.bad_face_input) {
    msg << pc.bad_face_input << " outer faces name no input face, first names " << first.bad_input;
  } else if (pc.relative_volume_error > pc.volume_rel_tol) {
    msg << "the parts' volumes add up to " << pc.volume_sum_mm3 << " mm^3, the input has "
        << pc.input_volume_mm3 << " (relative error " << pc.relative_volume_error << ")";
  } else if (pc.uncovered_input_faces) {
    msg << pc.uncovered_input_faces << " input faces have no outer face, first " << first.uncovered;
  } else if (pc.coverage_relative_error > pc.coverage_rel_tol) {
    msg << "outer faces cover the input's area with relative error " << pc.coverage_relative_error;
  } else if (pc.conformance != 1.0) {
    msg << "conformance " << pc.conformance;
    if (first.nonconforming != kNone)
      msg << ": input face " << first.nonconforming << " (label "
          << input.face_labels[first.nonconforming] << ") is covered by parts of another label";
  } else if (pc.missing_boundary_faces || pc.extra_outer_faces) {
    msg << pc.missing_boundary_faces << " tet-mesh boundary faces missing from the parts, "
        << pc.extra_outer_faces << " outer faces that are not tet-mesh boundary faces";
  } else if (pc.interface_mismatches) {
    msg << pc.interface_mismatches << " interface faces do not coincide: " << first.iface;
  } else if (pc.interface_list_mismatches) {
    msg << pc.interface_list_mismatches << " interface lists are wrong: " << first.list;
  } else if (pc.stale_positions) {
    msg << pc.stale_positions << " part vertices differ from the global positions";
  } else if (!pc.overlap.ok()) {
    msg << "overlap: " << pc.overlap.message;
  }
  return msg.str();
}

}  // namespace

PartSetCheck check_partset(const PartSet& set, const TetMesh& tets, const TriMesh& input,
                           const VerifyOptions& options) {
  PartSetCheck pc;
  pc.volume_rel_tol = options.volume_rel_tol;
  pc.coverage_rel_tol = options.coverage_rel_tol;
  pc.input_volume_mm3 = signed_volume(input);
  PartSetFirsts first;
  check_each_part(set, options, pc);
  const std::vector<char> usable = usable_parts(set, pc, first);
  pc.tet_volume_mm3 = total_volume(tets);
  pc.relative_volume_error = std::fabs(pc.volume_sum_mm3 - pc.input_volume_mm3) /
                             std::max(std::fabs(pc.input_volume_mm3), 1e-300);
  check_boundary_faces(tets, check_conformance(set, input, usable, pc, first), pc);
  std::unordered_map<uint64_t, size_t> pair_faces;
  const std::vector<IfaceRec> recs = check_interface_faces(set, usable, pair_faces, pc, first);
  check_interface_lists(set, recs, pair_faces, pc, first);
  if (!pc.ok()) pc.message = partset_message(pc, set.parts.size(), input, first);
  return pc;
}

}  // namespace volseg
