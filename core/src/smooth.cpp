#include "volseg/smooth.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <numeric>
#include <optional>
#include <queue>
#include <random>
#include <string>
#include <unordered_map>

#include "detail/differential_evolution.h"
#include "detail/first_where.h"
#include "detail/vec3_ops.h"
#include "volseg/metrics.h"

namespace volseg {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Triangles = std::vector<K::Triangle_3>;
using Primitive = CGAL::AABB_triangle_primitive<K, Triangles::const_iterator>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<K, Primitive>>;

constexpr uint32_t kNone = 0xFFFFFFFFu;

double tri_area(const Vec3& a, const Vec3& b, const Vec3& c) {
  return 0.5 * norm(cross(sub(b, a), sub(c, a)));
}
uint64_t edge_key(uint32_t u, uint32_t v) {
  return (static_cast<uint64_t>(std::min(u, v)) << 32) | std::max(u, v);
}
double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// Vertex roles in the whole tet mesh.
enum Role : uint8_t {
  kInterior = 0,  // on no part surface
  kOuter,         // on the outer surface
  kFree,          // on exactly one interface, with a gene
  kKept,          // on one interface but in a component without fixed vertices
  kJunctionCurve, // on >= 2 interfaces, smoothed along its curve
  kJunctionFixed, // on >= 2 interfaces, fixed
  kFrozen,        // in a non-positive input tet: never moves
};

// One interface as a surface mesh with local vertex ids.
struct IfaceMesh {
  std::vector<uint32_t> global;           // local -> global vertex
  std::vector<Tri> tris;                  // local ids
  std::vector<uint32_t> adj_off, adj;     // CSR neighbours (Eq. 9's E)
  std::vector<double> w;                  // Eq. 10 w_ij, parallel to adj, summing to 1 per vertex
  std::vector<std::array<uint32_t, 2>> opposite;  // per adj entry: the corners facing edge ij (kNone: none)
  std::vector<uint32_t> free;             // local ids with a gene
  std::vector<double> loop_dist;          // along the interface from its outer vertices
};

// Eq. 9: d_v = sum_j w_vj v_j - v_v with the normalised weights of Eq. 10.
Vec3 laplacian(const IfaceMesh& m, const std::vector<Vec3>& p, uint32_t v) {
  const uint32_t b = m.adj_off[v], e = m.adj_off[v + 1];
  Vec3 c{0, 0, 0};
  for (uint32_t k = b; k < e; ++k) c = add(c, scale(p[m.adj[k]], m.w[k]));
  return sub(c, p[v]);
}

// Eq. 10 for the free vertices: omega = 1 (the paper), or omega_ij = cot a +
// cot b of the corners facing edge ij (the area gradient's weights), clamped
// at 0 so each d stays a step towards a convex combination of neighbours.
void set_weights(IfaceMesh& m, const std::vector<Vec3>& p, LaplacianWeights kind) {
  for (uint32_t v : m.free) {
    const uint32_t b = m.adj_off[v], e = m.adj_off[v + 1];
    double sum = 0;
    for (uint32_t k = b; k < e; ++k) {
      double om = 1;
      if (kind == LaplacianWeights::kCotangent) {
        om = 0;
        for (uint32_t o : m.opposite[k]) {
          if (o == kNone) continue;
          const Vec3 a = sub(p[v], p[o]), c = sub(p[m.adj[k]], p[o]);
          const double s = norm(cross(a, c));
          if (s > 0) om += dot(a, c) / s;
        }
        om = std::max(om, 0.0);
      }
      m.w[k] = om;
      sum += om;
    }
    for (uint32_t k = b; k < e; ++k) m.w[k] = sum > 0 ? m.w[k] / sum : 1.0 / (e - b);
  }
}

// Eq. 11: f* = A + gamma * sum |d_i|, d_i on the given (candidate) positions,
// summed over the free vertices (fixed ones have no gene and a boundary-biased d).
double fitness(const IfaceMesh& m, const std::vector<Vec3>& p, double gamma) {
  double a = 0;
  for (const Tri& t : m.tris) a += tri_area(p[t[0]], p[t[1]], p[t[2]]);
  double l = 0;
  for (uint32_t v : m.free) l += norm(laplacian(m, p, v));
  return a + gamma * l;
}

// Each local vertex's share of surface_metrics' (metrics.h) Σ |H| A_v: the
// cotangent Laplacian's |L x|_v / 2; -1 on the boundary (edges not used
// twice) and at zero area. Only used to find which moves raised the mean.
std::vector<double> vertex_abs_h(const IfaceMesh& m, const std::vector<Vec3>& pos) {
  const size_t n = m.global.size();
  std::vector<Vec3> lap(n, Vec3{0, 0, 0});
  std::vector<double> area(n, 0), h(n, -1);
  for (const Tri& t : m.tris) {
    const Vec3* p[3] = {&pos[m.global[t[0]]], &pos[m.global[t[1]]], &pos[m.global[t[2]]]};
    const double a = tri_area(*p[0], *p[1], *p[2]);
    for (int k = 0; k < 3; ++k) area[t[k]] += a / 3;
    if (a <= 0) continue;
    for (int k = 0; k < 3; ++k) {
      const int i = (k + 1) % 3, j = (k + 2) % 3;
      const Vec3 ei = sub(*p[i], *p[k]), ej = sub(*p[j], *p[k]);
      const double cot = dot(ei, ej) / norm(cross(ei, ej));
      const Vec3 d = scale(sub(*p[j], *p[i]), 0.5 * cot);
      lap[t[i]] = add(lap[t[i]], d);
      lap[t[j]] = sub(lap[t[j]], d);
    }
  }
  // Boundary as surface_metrics has it: an edge not used by exactly two triangles.
  std::vector<uint8_t> uses(m.adj.size(), 0), boundary(n, 0);
  for (const Tri& t : m.tris)
    for (int k = 0; k < 3; ++k) {
      const uint32_t u = std::min(t[k], t[(k + 1) % 3]), v = std::max(t[k], t[(k + 1) % 3]);
      const auto b = m.adj.begin() + m.adj_off[u], e = m.adj.begin() + m.adj_off[u + 1];
      uint8_t& c = uses[std::lower_bound(b, e, v) - m.adj.begin()];
      c = static_cast<uint8_t>(std::min(c + 1, 3));
    }
  for (uint32_t v = 0; v < n; ++v)
    for (uint32_t k = m.adj_off[v]; k < m.adj_off[v + 1]; ++k)
      if (v < m.adj[k] && uses[k] != 2) boundary[v] = 1, boundary[m.adj[k]] = 1;
  for (uint32_t v = 0; v < n; ++v)
    if (!boundary[v] && area[v] > 0) h[v] = norm(lap[v]) / 2;
  return h;
}

struct Move {
  uint32_t vertex;
  Vec3 to;
};

Status check_options(const SmoothOptions& o) {
  auto bad = [](const std::string& what) {
    return Status(make_error(ErrorCode::kInvalidOption, "smooth: " + what));
  };
  auto finite = [](double x) { return std::isfinite(x); };
  if (!finite(o.min_thickness_mm) || o.min_thickness_mm < 0) return bad("min_thickness_mm must be >= 0");
  if (!finite(o.gamma) || o.gamma < 0) return bad("gamma must be >= 0");
  if (o.population < 4) return bad("population must be >= 4 (DE/rand/1 needs three donors)");
  if (!finite(o.de_f) || o.de_f <= 0 || o.de_f > 2) return bad("de_f must be in (0, 2]");
  if (!finite(o.de_cr) || o.de_cr < 0 || o.de_cr > 1) return bad("de_cr must be in [0, 1]");
  if (o.generations < 1) return bad("generations must be >= 1");
  if (o.outer_iterations < 1) return bad("outer_iterations must be >= 1");
  if (!finite(o.delta) || o.delta < 0) return bad("delta must be >= 0");
  if (!finite(o.fairing_step) || o.fairing_step <= 0 || o.fairing_step > 1)
    return bad("fairing_step must be in (0, 1]");
  if (o.fairing_sweeps < 1) return bad("fairing_sweeps must be >= 1");
  if (!finite(o.junction_step) || o.junction_step <= 0 || o.junction_step > 1)
    return bad("junction_step must be in (0, 1]");
  if (!finite(o.min_volume_ratio) || o.min_volume_ratio < 0 || o.min_volume_ratio >= 1)
    return bad("min_volume_ratio must be in [0, 1)");
  if (o.backtracking > 30) return bad("backtracking must be <= 30");
  if (o.population > 10000 || o.generations > 100000 || o.outer_iterations > 100000)
    return bad("population, generations or outer_iterations absurdly large");
  return {};
}

Status check_inputs(const TetMesh& tets, const PartSet& ps, const TriMesh& input, bool need_input) {
  auto bad = [](const std::string& what) {
    return Status(make_error(ErrorCode::kInvalidOption, "smooth: " + what));
  };
  const size_t n = ps.positions.size();
  if (tets.positions.size() != n) {
    return bad("the part set has " + std::to_string(n) + " positions, the tet mesh " +
               std::to_string(tets.positions.size()));
  }
  for (size_t v = 0; v < n; ++v)
    for (double c : ps.positions[v])
      if (!std::isfinite(c)) return bad("position " + std::to_string(v) + " is not finite");
  const size_t nt = tets.tets.size();
  const size_t t_bad = detail::first_where(nt, [&](size_t t) {
    const auto& q = tets.tets[t];
    return q[0] >= n || q[1] >= n || q[2] >= n || q[3] >= n;
  });
  if (t_bad < nt)
    for (uint32_t v : tets.tets[t_bad])
      if (v >= n) return bad("tet " + std::to_string(t_bad) + " refers to vertex " + std::to_string(v));
  for (size_t i = 0; i < tets.boundary.size(); ++i) {
    const BoundaryFace& bf = tets.boundary[i];
    if (bf.tet >= tets.tets.size() || bf.local > 3)
      return bad("boundary face " + std::to_string(i) + " names tet " + std::to_string(bf.tet));
  }
  for (size_t i = 0; i < ps.interfaces.size(); ++i)
    for (const Tri& t : ps.interfaces[i].triangles)
      for (uint32_t v : t)
        if (v >= n) return bad("interface " + std::to_string(i) + " refers to vertex " + std::to_string(v));
  for (const Part& p : ps.parts) {
    if (p.global_vertex.size() != p.mesh.positions.size() || p.face_neighbor.size() != p.mesh.triangles.size())
      return bad("part " + std::to_string(p.index) + " has inconsistent array sizes");
    for (uint32_t g : p.global_vertex)
      if (g >= n) return bad("part " + std::to_string(p.index) + " refers to vertex " + std::to_string(g));
    for (const Tri& t : p.mesh.triangles)
      for (uint32_t v : t)
        if (v >= p.global_vertex.size())
          return bad("part " + std::to_string(p.index) + " has a face with local vertex " + std::to_string(v));
  }
  if (need_input) {
    if (input.triangles.empty()) return bad("the input surface has no faces (needed for min_thickness_mm)");
    for (size_t f = 0; f < input.triangles.size(); ++f)
      for (uint32_t v : input.triangles[f])
        if (v >= input.positions.size())
          return bad("input face " + std::to_string(f) + " refers to vertex " + std::to_string(v));
  }
  return {};
}

class Smoother {
 public:
  Smoother(const TetMesh& tets, const PartSet& ps, const TriMesh& input, const SmoothOptions& o,
           Context& ctx)
      : tets_(tets), ps_(ps), input_(input), o_(o), ctx_(ctx),
        weights_(o.method == SmoothMethod::kFairing ? o.fairing_weights : o.de_weights),
        pos_(ps.positions) {}

  Result<SmoothResult> run();

 private:
  void build_tree();
  double surface_distance(const Vec3& p) const;
  void classify();
  void build_interface(size_t i, std::vector<uint32_t>& local_of);
  void build_junctions();
  void build_interior();
  bool tet_ok(uint32_t t) const;
  Status propose(size_t i, std::vector<Move>& out, double& best_fitness, uint64_t& evals);
  std::vector<Move> junction_moves() const;
  std::vector<Move> interior_moves() const;
  // Thickness filter, apply, inversion guard. Counts rejections by role.
  Status apply(std::vector<Move>& moves, bool thickness);
  // apply(), then undo and retry without the moves on any interface whose f*
  // rose, until none rose; current[i] becomes the f* of every touched interface.
  // Also undone: moves on an interface whose area or mean |H| (surface_metrics,
  // the numbers the stats and issue 4 judge) rose; quality_ follows the state.
  Status apply_monotone(std::vector<Move> moves, std::vector<double>& current);
  double fitness_now(size_t i);
  void count_reject(uint32_t v, bool thickness);
  bool parallel() const { return o_.parallel; }
  template <class F>
  void for_each(size_t n, const F& f) const {
    if (parallel() && n > 1) tbb::parallel_for(size_t(0), n, f);
    else for (size_t i = 0; i < n; ++i) f(i);
  }

  const TetMesh& tets_;
  const PartSet& ps_;
  const TriMesh& input_;
  const SmoothOptions& o_;
  Context& ctx_;
  LaplacianWeights weights_ = LaplacianWeights::kUniform;

  std::vector<Vec3> pos_;
  Triangles input_tris_;
  std::optional<Tree> tree_;

  std::vector<uint8_t> role_;
  std::vector<uint32_t> owner_;       // the interface of a kFree/kKept vertex
  std::vector<double> dist_;          // distance to the outer surface of movable surface vertices,
  std::vector<uint8_t> exact_;        //   exact or (0) a lower bound
  std::vector<double> vol0_;          // initial tet volumes
  std::vector<uint32_t> vt_off_, vt_;  // vertex -> tets
  std::vector<IfaceMesh> ifaces_;
  std::vector<std::array<uint32_t, 2>> curve_nbrs_;  // per junction-curve vertex (indexed via curve_)
  std::vector<uint32_t> curve_;                      // junction-curve vertices
  std::vector<uint32_t> interior_, in_off_, in_adj_;  // interior vertices and tet-edge neighbours
  std::vector<uint8_t> moved_ever_, thick_hit_;
  std::vector<std::mt19937_64> rngs_;  // one stream per interface, kept across outer iterations
  std::vector<uint32_t> move_index_;   // vertex -> index in the current move list
  std::vector<uint32_t> tet_stamp_, vertex_stamp_;
  uint32_t stamp_ = 0;
  std::vector<uint8_t> in_moves_;      // vertex is in the move list apply_monotone is trying
  std::vector<SurfaceMetrics> quality_;  // per interface at the current positions

  SmoothStats stats_;
};

void Smoother::build_tree() {
  input_tris_.reserve(input_.triangles.size());
  for (const Tri& t : input_.triangles) {
    const Vec3 &a = input_.positions[t[0]], &b = input_.positions[t[1]], &c = input_.positions[t[2]];
    K::Triangle_3 tri(K::Point_3(a[0], a[1], a[2]), K::Point_3(b[0], b[1], b[2]),
                      K::Point_3(c[0], c[1], c[2]));
    if (!tri.is_degenerate()) input_tris_.push_back(tri);
  }
  tree_.emplace(input_tris_.begin(), input_tris_.end());
  tree_->build();
  tree_->accelerate_distance_queries();
  // First query builds the internal search tree before any parallel query.
  if (!input_tris_.empty()) (void)tree_->squared_distance(input_tris_[0].vertex(0));
}

double Smoother::surface_distance(const Vec3& p) const {
  if (!tree_ || input_tris_.empty()) return std::numeric_limits<double>::infinity();
  return std::sqrt(tree_->squared_distance(K::Point_3(p[0], p[1], p[2])));
}

bool Smoother::tet_ok(uint32_t t) const {
  const auto& q = tets_.tets[t];
  const Vec3 &a = pos_[q[0]], &b = pos_[q[1]], &c = pos_[q[2]], &d = pos_[q[3]];
  const double vol = dot(sub(b, a), cross(sub(c, a), sub(d, a))) / 6;
  if (!(vol > o_.min_volume_ratio * vol0_[t])) return false;
  // Exact sign: a positive tet in floating point that is flat in exact arithmetic would
  // give parts that touch.
  return CGAL::orientation(K::Point_3(a[0], a[1], a[2]), K::Point_3(b[0], b[1], b[2]),
                           K::Point_3(c[0], c[1], c[2]), K::Point_3(d[0], d[1], d[2])) ==
         CGAL::POSITIVE;
}

void Smoother::classify() {
  const size_t n = pos_.size();
  role_.assign(n, kInterior);
  owner_.assign(n, kNone);
  // Outer: any vertex of an outer face (tet-mesh boundary or a part's outer face).
  for (const BoundaryFace& bf : tets_.boundary)
    for (int k = 0; k < 3; ++k) role_[tets_.tets[bf.tet][kTetFace[bf.local][k]]] = kOuter;
  for (const Part& p : ps_.parts)
    for (size_t f = 0; f < p.mesh.triangles.size(); ++f)
      if (p.face_neighbor[f] < 0)
        for (uint32_t v : p.mesh.triangles[f]) role_[p.global_vertex[v]] = kOuter;
  // Interfaces per vertex.
  std::vector<uint32_t> count(n, 0), last(n, kNone);
  for (size_t i = 0; i < ps_.interfaces.size(); ++i)
    for (const Tri& t : ps_.interfaces[i].triangles)
      for (uint32_t v : t)
        if (last[v] != i) last[v] = static_cast<uint32_t>(i), count[v]++;
  for (size_t v = 0; v < n; ++v) {
    if (role_[v] == kOuter || count[v] == 0) continue;
    if (count[v] == 1) {
      role_[v] = kFree;
      owner_[v] = last[v];
    } else {
      role_[v] = kJunctionFixed;
    }
  }
  // Vertices of non-positive tets never move: the tiling argument needs positive tets.
  // The volumes and exact signs in parallel, the roles they change in tet order.
  vol0_.resize(tets_.tets.size());
  std::vector<uint8_t> positive(tets_.tets.size());
  for_each(tets_.tets.size(), [&](size_t t) {
    const auto& q = tets_.tets[t];
    vol0_[t] = dot(sub(pos_[q[1]], pos_[q[0]]), cross(sub(pos_[q[2]], pos_[q[0]]), sub(pos_[q[3]], pos_[q[0]]))) / 6;
    positive[t] = vol0_[t] > 0 &&
                  CGAL::orientation(K::Point_3(pos_[q[0]][0], pos_[q[0]][1], pos_[q[0]][2]),
                                    K::Point_3(pos_[q[1]][0], pos_[q[1]][1], pos_[q[1]][2]),
                                    K::Point_3(pos_[q[2]][0], pos_[q[2]][1], pos_[q[2]][2]),
                                    K::Point_3(pos_[q[3]][0], pos_[q[3]][1], pos_[q[3]][2])) == CGAL::POSITIVE;
  });
  for (size_t t = 0; t < tets_.tets.size(); ++t) {
    if (positive[t]) continue;
    stats_.degenerate_tets++;
    for (uint32_t v : tets_.tets[t])
      if (role_[v] != kOuter) role_[v] = kFrozen;
  }
  // vertex -> tets
  vt_off_.assign(n + 1, 0);
  for (const auto& q : tets_.tets)
    for (uint32_t v : q) vt_off_[v + 1]++;
  for (size_t v = 0; v < n; ++v) vt_off_[v + 1] += vt_off_[v];
  vt_.resize(vt_off_[n]);
  std::vector<uint32_t> fill(vt_off_.begin(), vt_off_.end() - 1);
  for (uint32_t t = 0; t < tets_.tets.size(); ++t)
    for (uint32_t v : tets_.tets[t]) vt_[fill[v]++] = t;
}

void Smoother::build_interface(size_t i, std::vector<uint32_t>& local_of) {
  IfaceMesh& m = ifaces_[i];
  for (const Tri& t : ps_.interfaces[i].triangles) {
    Tri l;
    for (int k = 0; k < 3; ++k) {
      uint32_t& id = local_of[t[k]];
      if (id == kNone) {
        id = static_cast<uint32_t>(m.global.size());
        m.global.push_back(t[k]);
      }
      l[k] = id;
    }
    m.tris.push_back(l);
  }
  for (uint32_t g : m.global) local_of[g] = kNone;
  const size_t n = m.global.size();
  std::vector<std::pair<uint32_t, uint32_t>> e;
  e.reserve(m.tris.size() * 6);
  for (const Tri& t : m.tris)
    for (int k = 0; k < 3; ++k) {
      e.emplace_back(t[k], t[(k + 1) % 3]);
      e.emplace_back(t[(k + 1) % 3], t[k]);
    }
  std::sort(e.begin(), e.end());
  e.erase(std::unique(e.begin(), e.end()), e.end());
  m.adj_off.assign(n + 1, 0);
  for (const auto& [u, v] : e) m.adj_off[u + 1]++;
  for (size_t v = 0; v < n; ++v) m.adj_off[v + 1] += m.adj_off[v];
  m.adj.resize(e.size());
  for (size_t k = 0; k < e.size(); ++k) m.adj[k] = e[k].second;
  m.w.assign(e.size(), 0);
  for (uint32_t v = 0; v < n; ++v)
    for (uint32_t k = m.adj_off[v]; k < m.adj_off[v + 1]; ++k) m.w[k] = 1.0 / (m.adj_off[v + 1] - m.adj_off[v]);
  m.opposite.assign(e.size(), {kNone, kNone});
  auto entry = [&](uint32_t u, uint32_t v) {
    const auto b = m.adj.begin() + m.adj_off[u], en = m.adj.begin() + m.adj_off[u + 1];
    return static_cast<size_t>(std::lower_bound(b, en, v) - m.adj.begin());
  };
  for (const Tri& t : m.tris)
    for (int k = 0; k < 3; ++k) {
      const uint32_t u = t[k], v = t[(k + 1) % 3], o = t[(k + 2) % 3];
      for (size_t idx : {entry(u, v), entry(v, u)}) {
        auto& slot = m.opposite[idx];
        (slot[0] == kNone ? slot[0] : slot[1]) = o;  // a non-manifold edge keeps two corners
      }
    }

  InterfaceSmoothStats& s = stats_.interfaces[i];
  s.a = ps_.interfaces[i].a;
  s.b = ps_.interfaces[i].b;
  s.vertices = n;
  // Components without a fixed vertex would shrink to a point (a minimal
  // surface without boundary): keep them.
  std::vector<uint32_t> comp(n, kNone);
  for (uint32_t s0 = 0; s0 < n; ++s0) {
    if (comp[s0] != kNone) continue;
    std::vector<uint32_t> stack{s0}, members;
    comp[s0] = s0;
    bool anchored = false;
    while (!stack.empty()) {
      const uint32_t v = stack.back();
      stack.pop_back();
      members.push_back(v);
      if (role_[m.global[v]] != kFree) anchored = true;
      for (uint32_t k = m.adj_off[v]; k < m.adj_off[v + 1]; ++k)
        if (comp[m.adj[k]] == kNone) comp[m.adj[k]] = s0, stack.push_back(m.adj[k]);
    }
    if (!anchored)
      for (uint32_t v : members) role_[m.global[v]] = kKept;
  }
  for (uint32_t v = 0; v < n; ++v) {
    const uint8_t r = role_[m.global[v]];
    if (r == kFree) m.free.push_back(v);
    if (r == kOuter) s.outer_vertices++;
    if (r == kJunctionCurve || r == kJunctionFixed) s.junction_vertices++;
    if (r == kKept || r == kFrozen) s.kept_vertices++;
  }
  s.free_vertices = m.free.size();
  // Distance along the interface from its outer loop (Dijkstra over edges).
  m.loop_dist.assign(n, std::numeric_limits<double>::infinity());
  using QE = std::pair<double, uint32_t>;
  std::priority_queue<QE, std::vector<QE>, std::greater<>> q;
  for (uint32_t v = 0; v < n; ++v)
    if (role_[m.global[v]] == kOuter) m.loop_dist[v] = 0, q.emplace(0.0, v);
  while (!q.empty()) {
    auto [d, v] = q.top();
    q.pop();
    if (d > m.loop_dist[v]) continue;
    for (uint32_t k = m.adj_off[v]; k < m.adj_off[v + 1]; ++k) {
      const uint32_t w = m.adj[k];
      const double nd = d + norm(sub(pos_[m.global[w]], pos_[m.global[v]]));
      if (nd < m.loop_dist[w]) m.loop_dist[w] = nd, q.emplace(nd, w);
    }
  }
}

void Smoother::build_junctions() {
  // Junction edges: edges of two or more interfaces (three or more parts meet).
  std::vector<std::pair<uint64_t, uint32_t>> edges;
  for (size_t i = 0; i < ifaces_.size(); ++i) {
    const IfaceMesh& m = ifaces_[i];
    for (uint32_t v = 0; v < m.global.size(); ++v)
      for (uint32_t k = m.adj_off[v]; k < m.adj_off[v + 1]; ++k) {
        const uint32_t gv = m.global[v], gw = m.global[m.adj[k]];
        if (gv < gw && role_[gv] != kFree && role_[gw] != kFree && role_[gv] != kKept && role_[gw] != kKept)
          edges.emplace_back(edge_key(gv, gw), static_cast<uint32_t>(i));
      }
  }
  std::sort(edges.begin(), edges.end());
  std::unordered_map<uint32_t, std::vector<uint32_t>> jn;  // junction vertex -> junction neighbours
  for (size_t k = 0; k < edges.size();) {
    size_t e = k, distinct = 0;
    uint32_t prev = kNone;
    while (e < edges.size() && edges[e].first == edges[k].first) {
      if (edges[e].second != prev) distinct++, prev = edges[e].second;
      ++e;
    }
    if (distinct >= 2) {
      const uint32_t u = static_cast<uint32_t>(edges[k].first >> 32), w = static_cast<uint32_t>(edges[k].first);
      jn[u].push_back(w);
      jn[w].push_back(u);
    }
    k = e;
  }
  std::vector<uint32_t> junction;
  for (uint32_t v = 0; v < pos_.size(); ++v)
    if (role_[v] == kJunctionFixed) junction.push_back(v);
  for (uint32_t v : junction) {
    auto it = jn.find(v);
    if (o_.junctions == JunctionMode::kCurve && it != jn.end() && it->second.size() == 2) {
      role_[v] = kJunctionCurve;
      curve_.push_back(v);
      curve_nbrs_.push_back({it->second[0], it->second[1]});
    }
  }
  stats_.junction_curve_vertices = curve_.size();
  stats_.junction_fixed_vertices = junction.size() - curve_.size();
}

void Smoother::build_interior() {
  const size_t n = pos_.size();
  std::vector<uint32_t> index(n, kNone);
  for (uint32_t v = 0; v < n; ++v)
    if (role_[v] == kInterior) index[v] = static_cast<uint32_t>(interior_.size()), interior_.push_back(v);
  std::vector<std::pair<uint32_t, uint32_t>> e;
  for (const auto& q : tets_.tets)
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b)
        if (a != b && index[q[a]] != kNone) e.emplace_back(index[q[a]], q[b]);
  std::sort(e.begin(), e.end());
  e.erase(std::unique(e.begin(), e.end()), e.end());
  in_off_.assign(interior_.size() + 1, 0);
  for (const auto& [u, v] : e) in_off_[u + 1]++;
  for (size_t v = 0; v < interior_.size(); ++v) in_off_[v + 1] += in_off_[v];
  in_adj_.resize(e.size());
  for (size_t k = 0; k < e.size(); ++k) in_adj_[k] = e[k].second;
  stats_.interior_vertices = interior_.size();
}

Status Smoother::propose(size_t i, std::vector<Move>& out, double& best_fitness, uint64_t& evals) {
  IfaceMesh& m = ifaces_[i];
  std::vector<Vec3> base(m.global.size());
  for (size_t v = 0; v < base.size(); ++v) base[v] = pos_[m.global[v]];
  // Weights from the base positions, fixed during this iteration's DE.
  if (weights_ == LaplacianWeights::kCotangent) set_weights(m, base, weights_);
  const double current = fitness(m, base, o_.gamma);
  best_fitness = current;
  if (m.free.empty()) return {};
  std::vector<Vec3> d(m.free.size());
  for (size_t k = 0; k < m.free.size(); ++k) d[k] = laplacian(m, base, m.free[k]);

  std::vector<Vec3> target = base;
  if (o_.method == SmoothMethod::kDifferentialEvolution) {
    // Eq. 8: candidate v'_i = v_i + alpha_i d_i, alpha_i in [0, 2] (the genes).
    // One candidate buffer per thread, not a copy of base per evaluation:
    // every evaluation rewrites all free vertices, the others stay base's.
    tbb::enumerable_thread_specific<std::vector<Vec3>> scratch([&] { return base; });
    auto f = [&](std::span<const double> alpha) {
      std::vector<Vec3>& p = scratch.local();
      for (size_t k = 0; k < m.free.size(); ++k) p[m.free[k]] = add(base[m.free[k]], scale(d[k], alpha[k]));
      return fitness(m, p, o_.gamma);
    };
    detail::DeOptions de;
    de.population = o_.population;
    de.f = o_.de_f;
    de.cr = o_.de_cr;
    de.generations = o_.generations;
    de.lower = 0;
    de.upper = 2;
    de.parallel = o_.parallel;
    std::mt19937_64& rng = rngs_[i];
    auto stop = [&] { return !ctx_.check().ok(); };
    detail::DeResult r = detail::de_minimize(m.free.size(), f, de, rng, stop);
    evals += r.evaluations;
    if (r.stopped) return ctx_.check();
    if (!(r.best_fitness < current)) return {};  // no individual beats the current interface
    best_fitness = r.best_fitness;
    for (size_t k = 0; k < m.free.size(); ++k) target[m.free[k]] = add(base[m.free[k]], scale(d[k], r.best[k]));
  } else {
    // Jacobi sweeps of Eq. 8 with alpha = fairing_step for every free vertex.
    std::vector<Vec3> next = target;
    for (uint32_t s = 0; s < o_.fairing_sweeps; ++s) {
      if (s > 0 && weights_ == LaplacianWeights::kCotangent) set_weights(m, target, weights_);
      for (uint32_t v : m.free) next[v] = add(target[v], scale(laplacian(m, target, v), o_.fairing_step));
      std::swap(target, next);
      next = target;
    }
    best_fitness = fitness(m, target, o_.gamma);
    evals += 1;
    if (!(best_fitness < current)) {
      best_fitness = current;
      return {};
    }
  }
  for (uint32_t v : m.free)
    if (target[v] != base[v]) out.push_back({m.global[v], target[v]});
  return {};
}

std::vector<Move> Smoother::junction_moves() const {
  // 1-D Laplacian along the junction curve: the curve's two neighbours only,
  // so the curve straightens while its ends (outer or branching vertices) stay.
  std::vector<Move> out;
  for (size_t k = 0; k < curve_.size(); ++k) {
    const uint32_t v = curve_[k];
    const Vec3 mid = scale(add(pos_[curve_nbrs_[k][0]], pos_[curve_nbrs_[k][1]]), 0.5);
    const Vec3 to = add(pos_[v], scale(sub(mid, pos_[v]), o_.junction_step));
    if (to != pos_[v]) out.push_back({v, to});
  }
  return out;
}

std::vector<Move> Smoother::interior_moves() const {
  // Plain Laplacian of the tet vertices off every part surface: spreads the
  // tets the interface squeezed, so the next iteration has room to move.
  std::vector<Move> out;
  for (size_t k = 0; k < interior_.size(); ++k) {
    const uint32_t v = interior_[k];
    const uint32_t b = in_off_[k], e = in_off_[k + 1];
    if (b == e) continue;
    Vec3 c{0, 0, 0};
    for (uint32_t j = b; j < e; ++j) c = add(c, pos_[in_adj_[j]]);
    const Vec3 to = add(pos_[v], scale(sub(scale(c, 1.0 / (e - b)), pos_[v]), 0.5));
    if (to != pos_[v]) out.push_back({v, to});
  }
  return out;
}

void Smoother::count_reject(uint32_t v, bool thickness) {
  switch (role_[v]) {
    case kFree:
      (thickness ? stats_.interfaces[owner_[v]].thickness_rejections
                 : stats_.interfaces[owner_[v]].inversion_rejections)++;
      break;
    case kJunctionCurve:
      (thickness ? stats_.junction_thickness_rejections : stats_.junction_inversion_rejections)++;
      break;
    default:
      stats_.interior_inversion_rejections++;
      break;
  }
}

Status Smoother::apply(std::vector<Move>& moves, bool thickness) {
  const bool check_thickness = thickness && o_.min_thickness_mm > 0;
  const uint32_t max_halvings = o_.backtracking;
  // Algorithm 1 lines 13-17: a vertex whose new position would leave the
  // offset volume (closer than min_thickness to the outer surface) keeps its
  // previous position. With allow_moves_away a vertex already too close may
  // still move if it gets no closer, so no vertex ever starts violating; with
  // backtracking the move is first halved up to `backtracking` times.
  const size_t nm = moves.size();
  std::vector<Vec3> old(nm);
  std::vector<double> nd(nm, std::numeric_limits<double>::infinity());
  std::vector<uint8_t> nexact(nm, 0);
  std::vector<uint32_t> halvings(nm, 0);
  std::vector<uint8_t> keep(nm, 1);
  for (size_t k = 0; k < nm; ++k) old[k] = pos_[moves[k].vertex];
  // May the vertex go from old[k] to `to`? Distance is 1-Lipschitz, so
  // dist(to) >= dist(old) - |to - old| settles most cases without a query
  // (queries from deep inside are slow: every triangle is almost as far).
  auto accept = [&](size_t k, const Vec3& to, double& d_out, uint8_t& exact_out) {
    const uint32_t v = moves[k].vertex;
    const double step = norm(sub(to, old[k]));
    if (dist_[v] - step >= o_.min_thickness_mm) {
      d_out = dist_[v] - step;
      exact_out = 0;
      return true;
    }
    d_out = surface_distance(to);
    exact_out = 1;
    if (d_out >= o_.min_thickness_mm) return true;
    if (!o_.allow_moves_away) return false;
    const double from = exact_[v] ? dist_[v] : surface_distance(old[k]);
    return d_out >= from;
  };
  if (check_thickness) {
    for_each(nm, [&](size_t k) {
      for (uint32_t h = 0; h <= max_halvings; ++h) {
        if (accept(k, moves[k].to, nd[k], nexact[k])) {
          halvings[k] = h;
          return;
        }
        moves[k].to = add(old[k], scale(sub(moves[k].to, old[k]), 0.5));
      }
      keep[k] = 0;
    });
    for (size_t k = 0; k < nm; ++k) {
      if (halvings[k] || !keep[k]) thick_hit_[moves[k].vertex] = 1;
      if (!keep[k]) count_reject(moves[k].vertex, true);
    }
  }
  std::vector<uint32_t> moved;
  for (size_t k = 0; k < nm; ++k) {
    if (!keep[k]) continue;
    const uint32_t v = moves[k].vertex;
    pos_[v] = moves[k].to;
    move_index_[v] = static_cast<uint32_t>(k);
    moved.push_back(v);
  }
  // Inversion guard: every tet around a moved vertex must stay positive (and
  // above min_volume_ratio of its initial volume); otherwise the moved
  // vertices of that tet are pulled back (halved, then reverted). Only tets
  // around changed vertices are checked again; each vertex changes at most
  // backtracking + 1 times, so this ends, in the state before the call at worst.
  // The tets around verts, each checked once (the first thread to stamp it
  // checks it), in parallel; bad_tets gets those that fail, in no particular
  // order: only the set is used (the vertices pulled back are sorted below).
  std::vector<uint32_t> bad_tets;
  tbb::enumerable_thread_specific<std::vector<uint32_t>> bad_local;
  auto check_around = [&](const std::vector<uint32_t>& verts) {
    const uint32_t st = ++stamp_;
    for (std::vector<uint32_t>& l : bad_local) l.clear();
    auto range = [&](size_t b, size_t e) {
      std::vector<uint32_t>& out = bad_local.local();
      for (size_t i = b; i < e; ++i)
        for (uint32_t k = vt_off_[verts[i]]; k < vt_off_[verts[i] + 1]; ++k) {
          const uint32_t t = vt_[k];
          if (std::atomic_ref<uint32_t>(tet_stamp_[t]).exchange(st, std::memory_order_relaxed) != st && !tet_ok(t))
            out.push_back(t);
        }
    };
    if (parallel() && verts.size() > 256)
      tbb::parallel_for(tbb::blocked_range<size_t>(0, verts.size(), 256),
                        [&](const tbb::blocked_range<size_t>& r) { range(r.begin(), r.end()); });
    else
      range(0, verts.size());
    bad_tets.clear();
    for (const std::vector<uint32_t>& l : bad_local) bad_tets.insert(bad_tets.end(), l.begin(), l.end());
  };
  check_around(moved);
  std::vector<uint32_t> changed;
  std::vector<Vec3> trial;
  std::vector<double> trial_d;
  std::vector<uint8_t> trial_exact, trial_ok;
  while (!bad_tets.empty()) {
    if (Status s = ctx_.check(); !s.ok()) {
      for (uint32_t v : moved) move_index_[v] = kNone;
      return s;
    }
    changed.clear();
    ++stamp_;  // marks vertices already pulled back in this round
    for (uint32_t t : bad_tets)
      for (uint32_t v : tets_.tets[t])
        if (move_index_[v] != kNone && vertex_stamp_[v] != stamp_) vertex_stamp_[v] = stamp_, changed.push_back(v);
    if (changed.empty()) break;
    std::sort(changed.begin(), changed.end());
    trial.resize(changed.size());
    trial_d.assign(changed.size(), std::numeric_limits<double>::infinity());
    trial_exact.assign(changed.size(), 0);
    trial_ok.assign(changed.size(), 0);
    for_each(changed.size(), [&](size_t j) {
      const uint32_t v = changed[j], k = move_index_[v];
      if (halvings[k] >= max_halvings) return;
      trial[j] = add(old[k], scale(sub(pos_[v], old[k]), 0.5));
      trial_ok[j] = !check_thickness || accept(k, trial[j], trial_d[j], trial_exact[j]);
    });
    for (size_t j = 0; j < changed.size(); ++j) {
      const uint32_t v = changed[j], k = move_index_[v];
      if (trial_ok[j]) {
        pos_[v] = trial[j];
        nd[k] = trial_d[j];
        nexact[k] = trial_exact[j];
        halvings[k]++;
      } else {
        pos_[v] = old[k];
        move_index_[v] = kNone;
        count_reject(v, false);
      }
    }
    check_around(changed);
  }
  for (uint32_t v : moved) {
    const uint32_t k = move_index_[v];
    if (k == kNone) continue;
    move_index_[v] = kNone;
    moved_ever_[v] = 1;
    if (check_thickness) dist_[v] = nd[k], exact_[v] = nexact[k];
  }
  return {};
}

// Eq. 11 at the current positions; cotangent weights are those of the same positions.
double Smoother::fitness_now(size_t i) {
  IfaceMesh& m = ifaces_[i];
  std::vector<Vec3> p(m.global.size());
  for (size_t v = 0; v < p.size(); ++v) p[v] = pos_[m.global[v]];
  if (weights_ == LaplacianWeights::kCotangent) set_weights(m, p, weights_);
  return fitness(m, p, o_.gamma);
}

Status Smoother::apply_monotone(std::vector<Move> moves, std::vector<double>& current) {
  // The guarded state is not the one the DE evaluated: halved and reverted
  // moves leave an interface part-way, and junction moves change interfaces
  // (stopped ones too) that nothing evaluated. So an interface's f* can rise.
  // Then: undo, drop the moves on each interface whose f* rose (its junction
  // moves first, as nothing evaluated them; else its own proposal), and guard
  // again. Each round drops at least one move, and no move at all is the
  // previous state, so this ends with no interface's f* above its last value.
  const size_t ni = ifaces_.size();
  struct Saved {
    uint32_t v;
    Vec3 pos;
    double dist;
    uint8_t exact, moved_ever, thick_hit;
  };
  auto counters = [&] {
    std::vector<uint64_t> c;
    c.reserve(2 * ni + 2);
    for (const InterfaceSmoothStats& st : stats_.interfaces)
      c.push_back(st.thickness_rejections), c.push_back(st.inversion_rejections);
    c.push_back(stats_.junction_thickness_rejections);
    c.push_back(stats_.junction_inversion_rejections);
    return c;
  };
  auto set_counters = [&](const std::vector<uint64_t>& c) {
    for (size_t i = 0; i < ni; ++i)
      stats_.interfaces[i].thickness_rejections = c[2 * i], stats_.interfaces[i].inversion_rejections = c[2 * i + 1];
    stats_.junction_thickness_rejections = c[2 * ni];
    stats_.junction_inversion_rejections = c[2 * ni + 1];
  };
  std::vector<Saved> saved;
  std::vector<uint8_t> touched(ni);
  std::vector<uint32_t> list;
  std::vector<double> next;
  std::vector<SurfaceMetrics> next_q, next_q_of;
  std::vector<std::vector<double>> h_after;
  while (true) {
    saved.clear();
    for (const Move& mv : moves) {
      const uint32_t v = mv.vertex;
      saved.push_back({v, pos_[v], dist_[v], exact_[v], moved_ever_[v], thick_hit_[v]});
    }
    const std::vector<uint64_t> c0 = counters();
    std::vector<Move> trial = moves;  // apply() halves the targets it backtracks
    if (Status s = apply(trial, true); !s.ok()) return s;
    ++stamp_;
    for (const Saved& sv : saved)
      if (pos_[sv.v] != sv.pos) vertex_stamp_[sv.v] = stamp_;
    list.clear();
    for (uint32_t i = 0; i < ni; ++i)
      for (uint32_t g : ifaces_[i].global)
        if (vertex_stamp_[g] == stamp_) {
          list.push_back(i);
          break;
        }
    next.assign(list.size(), 0);
    next_q.assign(list.size(), {});
    for_each(list.size(), [&](size_t k) {
      next[k] = fitness_now(list[k]);
      next_q[k] = surface_metrics(pos_, ps_.interfaces[list[k]].triangles);
    });
    std::fill(touched.begin(), touched.end(), 0);
    bool rose = false;
    for (size_t k = 0; k < list.size(); ++k) {
      const uint32_t i = list[k];
      if (next[k] > current[i]) {
        touched[i] = 1, rose = true;
      } else if ((next_q[k].area_mm2 > quality_[i].area_mm2 ||
                 next_q[k].mean_abs_curvature > quality_[i].mean_abs_curvature)) {
        touched[i] = 2, rose = true;
      }
    }
    if (!rose) {
      for (size_t k = 0; k < list.size(); ++k) current[list[k]] = next[k], quality_[list[k]] = next_q[k];
      return {};
    }
    if (Status s = ctx_.check(); !s.ok()) return s;
    // f* fell but area or mean |H| rose: |H| per vertex now, compared with the
    // previous state below, to drop only the moves around vertices whose |H| rose.
    h_after.assign(ni, {});
    next_q_of.assign(ni, {});
    for (size_t k = 0; k < list.size(); ++k) next_q_of[list[k]] = next_q[k];
    for (uint32_t i = 0; i < ni; ++i)
      if (touched[i] == 2) h_after[i] = vertex_abs_h(ifaces_[i], pos_);
    for (auto it = saved.rbegin(); it != saved.rend(); ++it) {
      pos_[it->v] = it->pos;
      dist_[it->v] = it->dist;
      exact_[it->v] = it->exact;
      moved_ever_[it->v] = it->moved_ever;
      thick_hit_[it->v] = it->thick_hit;
    }
    set_counters(c0);
    for (const Move& mv : moves) in_moves_[mv.vertex] = 1;
    ++stamp_;  // now marks the vertices whose moves are dropped
    for (uint32_t i = 0; i < ni; ++i) {
      if (!touched[i]) continue;
      const IfaceMesh& m = ifaces_[i];
      if (touched[i] == 2) {
        // Many vertices' |H| rises in a step that lowers the mean, so only the
        // worst rises are blamed: the largest per-vertex rises that together
        // make up the net rise of the sum. Their moves and their neighbours'
        // (a move changes its neighbours' |H|) are dropped. Nothing to blame
        // (an area rise, no net rise of the sum, or no move next to it): the
        // whole proposal and the junction moves on it, as for f*.
        const std::vector<double> h0 = vertex_abs_h(m, pos_);
        const std::vector<double>& h1 = h_after[i];
        std::vector<std::pair<double, uint32_t>> rise;
        double net = 0;
        for (uint32_t v = 0; v < m.global.size(); ++v) {
          const double d = std::max(h1[v], 0.0) - std::max(h0[v], 0.0);
          net += d;
          if (d > 0) rise.emplace_back(d, v);
        }
        std::sort(rise.begin(), rise.end(), [](const auto& x, const auto& y) {
          return x.first != y.first ? x.first > y.first : x.second < y.second;
        });
        bool any = false;
        auto movable = [&](uint32_t g) { return in_moves_[g] && (role_[g] == kFree || role_[g] == kJunctionCurve); };
        if (next_q_of[i].area_mm2 <= quality_[i].area_mm2 && net > 0) {
          double blamed = 0;
          for (const auto& [d, v] : rise) {
            if (blamed >= net) break;
            blamed += d;
            auto mark = [&](uint32_t u) {
              if (movable(m.global[u])) vertex_stamp_[m.global[u]] = stamp_, any = true;
            };
            mark(v);
            for (uint32_t k = m.adj_off[v]; k < m.adj_off[v + 1]; ++k) mark(m.adj[k]);
          }
        }
        if (!any)
          for (uint32_t g : m.global)
            if (movable(g)) vertex_stamp_[g] = stamp_;
        stats_.interfaces[i].quality_rejections++;
        continue;
      }
      bool junction = false;
      for (uint32_t g : m.global)
        if (role_[g] == kJunctionCurve && in_moves_[g]) vertex_stamp_[g] = stamp_, junction = true;
      if (junction) {
        stats_.junction_fitness_rejections++;
      } else {
        for (uint32_t v : m.free) vertex_stamp_[m.global[v]] = stamp_;
        stats_.interfaces[i].fitness_rejections++;
      }
    }
    for (const Move& mv : moves) in_moves_[mv.vertex] = 0;
    std::erase_if(moves, [&](const Move& mv) { return vertex_stamp_[mv.vertex] == stamp_; });
  }
}

Result<SmoothResult> Smoother::run() {
  const auto t0 = std::chrono::steady_clock::now();
  if (Status s = check_options(o_); !s.ok()) return s.error();
  const bool need_input = o_.min_thickness_mm > 0;
  if (Status s = check_inputs(tets_, ps_, input_, need_input); !s.ok()) return s.error();
  if (Status s = ctx_.check(); !s.ok()) return s.error();
  try {
    if (need_input) build_tree();
  } catch (const std::exception& e) {
    return make_error(ErrorCode::kInternal, std::string("smooth: CGAL AABB tree failed: ") + e.what());
  } catch (...) {
    return make_error(ErrorCode::kInternal, "smooth: CGAL AABB tree failed");
  }
  const size_t n = pos_.size();
  const size_t ni = ps_.interfaces.size();
  classify();
  ifaces_.resize(ni);
  stats_.interfaces.resize(ni);
  {
    std::vector<uint32_t> local_of(n, kNone);
    for (size_t i = 0; i < ni; ++i) {
      build_interface(i, local_of);
      if (Status s = ctx_.check(); !s.ok()) return s.error();
    }
  }
  build_junctions();
  if (o_.relax_interior) build_interior();
  if (stats_.degenerate_tets) {
    ctx_.warn("smooth: " + std::to_string(stats_.degenerate_tets) +
              " non-positive tets in the input; their vertices were not moved");
  }
  move_index_.assign(n, kNone);
  in_moves_.assign(n, 0);
  tet_stamp_.assign(tets_.tets.size(), 0);
  vertex_stamp_.assign(n, 0);
  moved_ever_.assign(n, 0);
  thick_hit_.assign(n, 0);
  dist_.assign(n, std::numeric_limits<double>::infinity());
  exact_.assign(n, 1);
  if (need_input) {
    std::vector<uint32_t> surf;
    for (uint32_t v = 0; v < n; ++v)
      if (role_[v] == kFree || role_[v] == kJunctionCurve) surf.push_back(v);
    for_each(surf.size(), [&](size_t k) { dist_[surf[k]] = surface_distance(pos_[surf[k]]); });
  }
  auto thin = [&](const IfaceMesh& m) {
    size_t c = 0;
    for (uint32_t v : m.free) {
      const uint32_t g = m.global[v];
      // A lower bound at or above the minimum is enough; otherwise measure.
      c += dist_[g] < o_.min_thickness_mm && (exact_[g] || surface_distance(pos_[g]) < o_.min_thickness_mm);
    }
    return c;
  };
  quality_.resize(ni);
  for_each(ni, [&](size_t i) {
    quality_[i] = surface_metrics(pos_, ps_.interfaces[i].triangles);
    stats_.interfaces[i].area_before_mm2 = quality_[i].area_mm2;
    stats_.interfaces[i].mean_abs_h_before = quality_[i].mean_abs_curvature;
  });
  for (size_t i = 0; i < ni; ++i) {
    stats_.interfaces[i].thin_vertices_before = need_input ? thin(ifaces_[i]) : 0;
    stats_.area_before_mm2 += stats_.interfaces[i].area_before_mm2;
    rngs_.emplace_back(splitmix64(o_.seed) ^ splitmix64(0x5EED0000ull + i));
  }

  stats_.setup_seconds = seconds_since(t0);
  // Fitness before the first iteration.
  std::vector<double> current(ni);
  for_each(ni, [&](size_t i) { current[i] = fitness_now(i); });
  std::vector<uint8_t> active(ni);
  for (size_t i = 0; i < ni; ++i) {
    stats_.interfaces[i].fitness.push_back(current[i]);
    active[i] = !ifaces_[i].free.empty();
  }
  stats_.fitness.push_back(std::accumulate(current.begin(), current.end(), 0.0));

  // Algorithm 1, all interfaces in lockstep: the DE of each interface only
  // reads positions and writes its own free vertices (no free vertex is on
  // two interfaces), and the guards then run once over all moves.
  for (uint32_t t = 1; t <= o_.outer_iterations; ++t) {
    if (Status s = ctx_.check(); !s.ok()) return s.error();
    std::vector<uint32_t> act;
    for (uint32_t i = 0; i < ni; ++i)
      if (active[i]) act.push_back(i);
    if (act.empty()) break;
    const auto t_opt = std::chrono::steady_clock::now();
    std::vector<std::vector<Move>> props(act.size());
    std::vector<double> best(act.size());
    std::vector<uint64_t> evals(act.size(), 0);
    std::vector<Status> status(act.size());
    for_each(act.size(), [&](size_t k) { status[k] = propose(act[k], props[k], best[k], evals[k]); });
    for (const Status& s : status)
      if (!s.ok()) return s.error();
    stats_.optimize_seconds += seconds_since(t_opt);

    const auto t_guard = std::chrono::steady_clock::now();
    std::vector<Move> moves;
    for (size_t k = 0; k < act.size(); ++k) {
      moves.insert(moves.end(), props[k].begin(), props[k].end());
      stats_.interfaces[act[k]].fitness_evaluations += evals[k];
      stats_.fitness_evaluations += evals[k];
    }
    std::vector<Move> jm = junction_moves();
    moves.insert(moves.end(), jm.begin(), jm.end());
    const std::vector<double> previous = current;
    if (Status s = apply_monotone(std::move(moves), current); !s.ok()) return s.error();
    if (o_.relax_interior) {
      std::vector<Move> im = interior_moves();
      if (Status s = apply(im, false); !s.ok()) return s.error();
    }
    stats_.guard_seconds += seconds_since(t_guard);

    // Δ of Algorithm 1 line 19, per interface; line 8 read as "continue while
    // t <= T_N and the last iteration improved f* by at least delta * f*".
    // current[] holds the guarded f* of every interface the moves touched.
    for (const uint32_t i : act) {
      InterfaceSmoothStats& s = stats_.interfaces[i];
      const double improvement = previous[i] - current[i];
      s.fitness.push_back(current[i]);
      s.iterations = t;
      if (!(improvement >= o_.delta * std::fabs(previous[i]))) active[i] = 0;
    }
    stats_.fitness.push_back(std::accumulate(current.begin(), current.end(), 0.0));
    stats_.iterations = t;
    ctx_.progress("smooth", static_cast<double>(t) / o_.outer_iterations);
  }

  for_each(ni, [&](size_t i) {
    const SurfaceMetrics me = surface_metrics(pos_, ps_.interfaces[i].triangles);
    stats_.interfaces[i].area_after_mm2 = me.area_mm2;
    stats_.interfaces[i].mean_abs_h_after = me.mean_abs_curvature;
  });
  for (size_t i = 0; i < ni; ++i) {
    InterfaceSmoothStats& s = stats_.interfaces[i];
    const IfaceMesh& m = ifaces_[i];
    s.thin_vertices_after = need_input ? thin(m) : 0;
    double sum = 0;
    for (uint32_t v : m.free) {
      const uint32_t g = m.global[v];
      if (moved_ever_[g] || !thick_hit_[g]) continue;
      s.frozen_vertices++;
      if (std::isfinite(m.loop_dist[v])) {
        s.frozen_band_max_mm = std::max(s.frozen_band_max_mm, m.loop_dist[v]);
        sum += m.loop_dist[v];
      }
    }
    if (s.frozen_vertices) s.frozen_band_mean_mm = sum / s.frozen_vertices;
    stats_.area_after_mm2 += s.area_after_mm2;
  }
  ctx_.progress("smooth", 1.0);
  stats_.seconds = seconds_since(t0);
  return SmoothResult{std::move(pos_), std::move(stats_)};
}

}  // namespace

Result<SmoothResult> smooth_interfaces(const TetMesh& tets, const PartSet& parts,
                                       const TriMesh& input, const SmoothOptions& options,
                                       Context& ctx) {
  try {
    Smoother s(tets, parts, input, options, ctx);
    return s.run();
  } catch (const std::bad_alloc&) {
    return make_error(ErrorCode::kTooLarge, "smooth: out of memory");
  } catch (const std::exception& e) {
    return make_error(ErrorCode::kInternal, std::string("smooth: ") + e.what());
  }
}

}  // namespace volseg
