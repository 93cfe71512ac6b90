#include "volseg/clearance.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <set>
#include <unordered_map>

#include "detail/triangle_tree.h"
#include "detail/vec3_ops.h"
#include "volseg/verify.h"

namespace volseg {
namespace {

using detail::triangle_tree::K;
using detail::triangle_tree::Tree;
using detail::triangle_tree::Triangles;

// Per local vertex of a part: on an outer face, on an interface face.
struct VertexSides {
  std::vector<char> outer, iface;
};

VertexSides vertex_sides(const Part& p) {
  VertexSides s{std::vector<char>(p.mesh.positions.size(), 0),
                std::vector<char>(p.mesh.positions.size(), 0)};
  for (size_t f = 0; f < p.mesh.triangles.size(); ++f)
    for (uint32_t v : p.mesh.triangles[f]) (p.face_neighbor[f] < 0 ? s.outer : s.iface)[v] = 1;
  return s;
}

Vec3 face_normal(const std::vector<Vec3>& x, const Tri& t) {  // length = 2 × area
  return cross(sub(x[t[1]], x[t[0]]), sub(x[t[2]], x[t[0]]));
}

// The move of each interface-only vertex of part p: the least-squares offset
// d of the interface faces' planes near it by -h (n_i · d = -h, weighted by
// area and by 1 - (r/R)² at distance r of the face's nearest corner, R the
// larger of 2h and the part's mean interface edge; the pseudo-inverse keeps a
// flat neighbourhood's move on its normal, and a crease keeps both planes'
// distances), capped at max_stretch × h. Taking the faces of a ball, not of
// the vertex's own ring, moves the slivers of the tet mesh's cuts with their
// surroundings, so they do not turn over. Other vertices do not move.
std::vector<Vec3> interface_moves(const Part& p, const VertexSides& sides, double h,
                                  double max_stretch, size_t& stretched) {
  const std::vector<Vec3>& x = p.mesh.positions;
  const size_t nv = x.size();
  std::vector<std::vector<uint32_t>> faces_at(nv);
  double edge_sum = 0;
  size_t edges = 0;
  for (uint32_t f = 0; f < p.mesh.triangles.size(); ++f) {
    if (p.face_neighbor[f] < 0) continue;
    const Tri& t = p.mesh.triangles[f];
    for (int k = 0; k < 3; ++k) {
      faces_at[t[k]].push_back(f);
      edge_sum += norm(sub(x[t[k]], x[t[(k + 1) % 3]]));
      ++edges;
    }
  }
  std::vector<Vec3> move(nv, Vec3{0, 0, 0});
  if (edges == 0) return move;
  const double R = std::max(2 * h, edge_sum / static_cast<double>(edges));
  // Interface vertices hashed in cells of size R.
  auto cell = [&](const Vec3& q) {
    return std::array<int64_t, 3>{static_cast<int64_t>(std::floor(q[0] / R)),
                                  static_cast<int64_t>(std::floor(q[1] / R)),
                                  static_cast<int64_t>(std::floor(q[2] / R))};
  };
  auto key = [](const std::array<int64_t, 3>& c) {
    return static_cast<uint64_t>(c[0] * 73856093) ^ static_cast<uint64_t>(c[1] * 19349663) ^
           static_cast<uint64_t>(c[2] * 83492791);
  };
  std::unordered_map<uint64_t, std::vector<uint32_t>> grid;
  for (uint32_t v = 0; v < nv; ++v)
    if (sides.iface[v]) grid[key(cell(x[v]))].push_back(v);
  std::vector<uint32_t> stamp(p.mesh.triangles.size(), 0xFFFFFFFFu);
  std::vector<double> nearest(p.mesh.triangles.size(), 0);
  std::vector<uint32_t> ball;
  for (uint32_t v = 0; v < nv; ++v) {
    if (!sides.iface[v] || sides.outer[v]) continue;
    ball.clear();
    const auto c = cell(x[v]);
    for (int64_t i = -1; i <= 1; ++i)
      for (int64_t j = -1; j <= 1; ++j)
        for (int64_t k = -1; k <= 1; ++k) {
          auto it = grid.find(key({c[0] + i, c[1] + j, c[2] + k}));
          if (it == grid.end()) continue;
          for (uint32_t u : it->second) {
            const double r = norm(sub(x[u], x[v]));
            if (r >= R) continue;
            for (uint32_t f : faces_at[u]) {
              if (stamp[f] != v) stamp[f] = v, nearest[f] = r, ball.push_back(f);
              nearest[f] = std::min(nearest[f], r);
            }
          }
        }
    Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    for (uint32_t f : ball) {
      Vec3 n = face_normal(x, p.mesh.triangles[f]);
      const double w = norm(n) / 2 * (1 - (nearest[f] / R) * (nearest[f] / R));
      if (!normalize(n)) continue;
      const Eigen::Vector3d e(n[0], n[1], n[2]);
      M += w * e * e.transpose();
      b -= w * h * e;
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(M);
    const Eigen::Vector3d lambda = eig.eigenvalues();
    const double top = lambda.maxCoeff();
    if (!(top > 0)) continue;
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k)
      if (lambda[k] > 0.05 * top) {  // directions the faces pin down (a crease: two, a corner: three)
        const Eigen::Vector3d u = eig.eigenvectors().col(k);
        d += u * (u.dot(b) / lambda[k]);
      }
    const double len = d.norm();
    if (len > max_stretch * h) {
      d *= max_stretch * h / len;
      ++stretched;
    }
    move[v] = {d[0], d[1], d[2]};
  }
  return move;
}

constexpr int kShortenRounds = 10;  // halvings: a thousandth of the move is left

// Scales the moves of t's moved corners by `factor` (0.5: halve, 0: pin).
void shorten_moves(const Tri& t, double factor, std::vector<Vec3>& move, std::vector<char>& shortened,
                   bool& any) {
  for (uint32_t v : t)
    if (move[v] != Vec3{0, 0, 0}) move[v] = scale(move[v], factor), shortened[v] = 1, any = true;
}

// Faces the moves would turn over (normal by 90° or more) get their moved
// corners' moves halved until none does (marked in `shortened`). Such faces
// sit where the interface folds within about a face of the seam or a crease.
void shorten_turning_moves(const Part& p, std::vector<Vec3>& move, std::vector<char>& shortened) {
  const std::vector<Vec3>& x = p.mesh.positions;
  for (int round = 0; round < kShortenRounds; ++round) {
    bool any = false;
    for (const Tri& t : p.mesh.triangles) {
      const Vec3 a = add(x[t[0]], move[t[0]]), b = add(x[t[1]], move[t[1]]), c = add(x[t[2]], move[t[2]]);
      if (dot(cross(sub(b, a), sub(c, a)), face_normal(x, t)) <= 0) shorten_moves(t, 0.5, move, shortened, any);
    }
    if (!any) break;
  }
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Distances from the moved interface vertices of part a that face part b to
// b's surface.
GapStats measure_gap(const PartSet& set, uint32_t a, uint32_t b, const std::vector<char>& moved_a,
                     const Tree& tree_b) {
  const Part& pa = set.parts[a];
  std::vector<char> faces_b(pa.mesh.positions.size(), 0), near_outer(pa.mesh.positions.size(), 0);
  for (size_t f = 0; f < pa.mesh.triangles.size(); ++f) {
    const Tri& t = pa.mesh.triangles[f];
    if (pa.face_neighbor[f] == static_cast<int32_t>(b))
      for (uint32_t v : t) faces_b[v] = 1;
    bool touches_fixed = false;  // a face with a vertex on the outer surface
    for (uint32_t v : t) touches_fixed = touches_fixed || !moved_a[v];
    if (touches_fixed && pa.face_neighbor[f] >= 0)
      for (uint32_t v : t) near_outer[v] = 1;
  }
  GapStats g;
  std::vector<double> all;
  double imin = INFINITY, imax = 0;
  for (size_t v = 0; v < pa.mesh.positions.size(); ++v) {
    if (!moved_a[v] || !faces_b[v]) continue;
    const Vec3& x = pa.mesh.positions[v];
    const double d = std::sqrt(tree_b.squared_distance(K::Point_3(x[0], x[1], x[2])));
    all.push_back(d);
    if (!near_outer[v]) {
      ++g.interior_samples;
      imin = std::min(imin, d);
      imax = std::max(imax, d);
    }
  }
  g.samples = all.size();
  if (!all.empty()) {
    g.min_mm = *std::min_element(all.begin(), all.end());
    g.max_mm = *std::max_element(all.begin(), all.end());
    g.median_mm = median(all);
  }
  if (g.interior_samples) g.interior_min_mm = imin, g.interior_max_mm = imax;
  return g;
}

void measure_gaps(const PartSet& set, const std::vector<std::vector<char>>& moved,
                  ClearanceReport& r) {
  std::vector<Triangles> tris(set.parts.size());
  std::vector<std::unique_ptr<Tree>> trees(set.parts.size());
  auto tree_of = [&](uint32_t p) -> const Tree& {
    if (!trees[p]) {
      const Part& part = set.parts[p];
      for (const Tri& t : part.mesh.triangles) {
        const Vec3 &x = part.mesh.positions[t[0]], &y = part.mesh.positions[t[1]],
                   &z = part.mesh.positions[t[2]];
        tris[p].emplace_back(K::Point_3(x[0], x[1], x[2]), K::Point_3(y[0], y[1], y[2]),
                             K::Point_3(z[0], z[1], z[2]));
      }
      trees[p] = std::make_unique<Tree>(tris[p].begin(), tris[p].end());
      trees[p]->accelerate_distance_queries();
    }
    return *trees[p];
  };
  for (const Interface& f : set.interfaces) {
    r.gaps.push_back({f.a, f.b, measure_gap(set, f.a, f.b, moved[f.a], tree_of(f.b))});
    r.gaps.push_back({f.b, f.a, measure_gap(set, f.b, f.a, moved[f.b], tree_of(f.a))});
  }
}

// Stage 4's collision test on the shrunk parts, in the plan's order. The
// interface faces no longer touch, so they are tested as free faces (rays and
// swept edges), not by the contact rule for shared faces.
void recheck_plan(PartSet set, const ExtractionPlan& plan, ClearanceReport& r) {
  for (Part& p : set.parts) std::fill(p.face_neighbor.begin(), p.face_neighbor.end(), -1);
  const auto& order = plan.extraction_order;
  if (order.size() != set.parts.size() || plan.parts.size() != set.parts.size()) return;
  r.plan_checked = true;
  r.plan_verified = true;
  size_t passed = 0;
  for (size_t k = 0; k < order.size(); ++k) {
    const std::vector<uint32_t> remaining(order.begin() + static_cast<std::ptrdiff_t>(k) + 1, order.end());
    const ExtractabilityCheck c =
        check_extractable(set, order[k], plan.parts[order[k]].direction, remaining);
    if (c.ok()) {
      ++passed;
    } else if (r.plan_verified) {
      r.plan_verified = false;
      r.plan_message = "part " + std::to_string(order[k]) + " (extraction step " + std::to_string(k) +
                       ") collides with the clearance: " + c.message;
    }
  }
  if (r.plan_verified)
    r.plan_message = std::to_string(passed) + " of " + std::to_string(order.size()) +
                     " parts leave along their directions with the clearance";
}

// The shrunk copy of `set`: moved vertices get new global indices (one per
// part), interfaces list part a's side.
PartSet shrunk_copy(const PartSet& set, const std::vector<std::vector<Vec3>>& moves,
                    std::vector<std::vector<char>>& moved) {
  PartSet out = set;
  std::vector<std::unordered_map<uint32_t, uint32_t>> new_global(set.parts.size());
  for (size_t p = 0; p < set.parts.size(); ++p) {
    Part& part = out.parts[p];
    moved[p].assign(part.mesh.positions.size(), 0);
    for (size_t v = 0; v < part.mesh.positions.size(); ++v) {
      const Vec3& d = moves[p][v];
      if (d[0] == 0 && d[1] == 0 && d[2] == 0) continue;
      moved[p][v] = 1;
      part.mesh.positions[v] = add(part.mesh.positions[v], d);
      const uint32_t g = static_cast<uint32_t>(out.positions.size());
      new_global[p][part.global_vertex[v]] = g;
      part.global_vertex[v] = g;
      out.positions.push_back(part.mesh.positions[v]);
    }
    part.volume_mm3 = signed_volume(part.mesh);
    part.outer_area_mm2 = part.interface_area_mm2 = 0;
    for (size_t f = 0; f < part.mesh.triangles.size(); ++f)
      (part.face_neighbor[f] < 0 ? part.outer_area_mm2 : part.interface_area_mm2) +=
          triangle_area(part.mesh, f);
  }
  for (Interface& f : out.interfaces) {
    f.area_mm2 = 0;
    for (Tri& t : f.triangles) {
      for (uint32_t& g : t)
        if (auto it = new_global[f.a].find(g); it != new_global[f.a].end()) g = it->second;
      f.area_mm2 += norm(face_normal(out.positions, t)) / 2;
    }
  }
  return out;
}

// Faces the moves would make meet another face (of the part: an interface
// vertex closer than its move to the part's outer surface, where the
// interface meets it at an acute angle; or of the part across, where a move
// capped at an acute crease of the interface points across a face of the
// neighbour near a fixed vertex) get their moved corners' moves halved, the
// union of the shrunk parts tested again; from the fifth round on the moves
// are set to 0 instead (a crossing at a fixed vertex does not go away by
// scaling: the vertex goes back to where it was, shared by both parts again).
// Returns the number of vertices shortened.
size_t shorten_intersecting_moves(const PartSet& set, std::vector<std::vector<Vec3>>& moves) {
  std::vector<std::vector<char>> shortened(set.parts.size());
  for (size_t p = 0; p < set.parts.size(); ++p) shortened[p].assign(moves[p].size(), 0);
  for (int round = 0; round < kShortenRounds; ++round) {
    std::vector<std::vector<char>> moved(set.parts.size());
    const PartSet shrunk = shrunk_copy(set, moves, moved);
    std::vector<Tri> soup;
    std::vector<std::pair<uint32_t, uint32_t>> owner;  // (part, face) of each soup face
    std::set<Tri> fixed_faces;  // interface faces with no corner moved are in both parts: once
    for (uint32_t p = 0; p < shrunk.parts.size(); ++p) {
      const Part& part = shrunk.parts[p];
      for (uint32_t f = 0; f < part.mesh.triangles.size(); ++f) {
        const Tri& t = part.mesh.triangles[f];
        Tri g{part.global_vertex[t[0]], part.global_vertex[t[1]], part.global_vertex[t[2]]};
        Tri key = g;
        std::sort(key.begin(), key.end());
        if (part.face_neighbor[f] >= 0 && !fixed_faces.insert(key).second) continue;
        soup.push_back(g);
        owner.emplace_back(p, f);
      }
    }
    const SoupIntersections si = soup_self_intersections(shrunk.positions, soup, size_t{1} << 20);
    bool any = false;
    for (const auto& [f, g] : si.first)
      for (uint32_t k : {f, g}) {
        const auto [p, face] = owner[k];
        shorten_moves(set.parts[p].mesh.triangles[face], round < 4 ? 0.5 : 0.0, moves[p], shortened[p], any);
      }
    if (!any) break;
  }
  size_t n = 0;
  for (const auto& s : shortened) n += static_cast<size_t>(std::count(s.begin(), s.end(), 1));
  return n;
}

// Validity of the shrunk parts; the first problem goes to r.message.
void check_shrunk(const PartSet& before, const PartSet& after, const ClearanceOptions& o,
                  ClearanceReport& r) {
  auto note = [&](const std::string& m) {
    if (r.message.empty()) r.message = m;
  };
  VerifyOptions vo;
  vo.self_intersections = o.self_intersections;
  for (size_t p = 0; p < after.parts.size(); ++p) {
    const Part &a = after.parts[p], &b = before.parts[p];
    size_t turned = 0;
    for (size_t f = 0; f < a.mesh.triangles.size(); ++f)
      if (dot(face_normal(a.mesh.positions, a.mesh.triangles[f]),
              face_normal(b.mesh.positions, b.mesh.triangles[f])) <= 0)
        ++turned;
    r.turned_faces += turned;
    if (turned) note("part " + std::to_string(p) + ": " + std::to_string(turned) + " faces turn over");
    for (size_t f = 0; f < a.mesh.triangles.size(); ++f)
      if (a.face_neighbor[f] < 0)
        for (uint32_t v : a.mesh.triangles[f])
          r.outer_vertices_moved += a.mesh.positions[v] != b.mesh.positions[v];  // corners, counted per face
    const PartCheck c = check_part(a, vo);
    if (!c.ok()) {
      ++r.invalid_parts;
      note("part " + std::to_string(p) + ": " + c.message);
    }
  }
  if (r.outer_vertices_moved) note(std::to_string(r.outer_vertices_moved) + " outer vertices moved");
  double sum = 0;
  for (const Part& p : after.parts) sum += p.volume_mm3;
  r.volume_after_mm3 = sum;
  if (o.self_intersections) {
    const OverlapCheck oc = check_overlap(after, sum, vo);
    r.overlapping_pairs = oc.intersecting_pairs;
    if (!oc.ok()) note("the shrunk parts overlap: " + oc.message);
  }
}

}  // namespace

Result<ClearanceReport> apply_clearance(PartSet& parts, const ExtractionPlan* plan,
                                        const ClearanceOptions& o, Context& ctx) {
  ClearanceReport r;
  r.clearance_mm = o.clearance_mm;
  if (!(o.clearance_mm >= 0) || !std::isfinite(o.clearance_mm))
    return make_error(ErrorCode::kInvalidOption,
                      "clearance must be finite and >= 0 mm, got " + std::to_string(o.clearance_mm));
  if (!(o.max_stretch >= 1) || !std::isfinite(o.max_stretch))
    return make_error(ErrorCode::kInvalidOption, "clearance max_stretch must be >= 1");
  for (const Part& p : parts.parts) r.volume_before_mm3 += p.volume_mm3;
  r.volume_after_mm3 = r.volume_before_mm3;
  if (o.clearance_mm == 0) return r;

  const double h = o.clearance_mm / 2;
  std::vector<std::vector<Vec3>> moves(parts.parts.size());
  for (size_t p = 0; p < parts.parts.size(); ++p) {
    if (auto st = ctx.check(); !st) return st.error();
    const VertexSides sides = vertex_sides(parts.parts[p]);
    moves[p] = interface_moves(parts.parts[p], sides, h, o.max_stretch, r.stretched_vertices);
    std::vector<char> shortened(moves[p].size(), 0);
    shorten_turning_moves(parts.parts[p], moves[p], shortened);
    r.shortened_vertices += static_cast<size_t>(std::count(shortened.begin(), shortened.end(), 1));
    for (size_t v = 0; v < sides.iface.size(); ++v) r.fixed_vertices += sides.iface[v] && sides.outer[v];
  }
  std::vector<std::vector<char>> moved(parts.parts.size());
  if (o.self_intersections) r.shortened_vertices += shorten_intersecting_moves(parts, moves);
  PartSet shrunk = shrunk_copy(parts, moves, moved);
  for (const auto& m : moved) r.moved_vertices += static_cast<size_t>(std::count(m.begin(), m.end(), 1));
  if (auto st = ctx.check(); !st) return st.error();
  check_shrunk(parts, shrunk, o, r);
  if (!r.message.empty())
    return make_error(ErrorCode::kInvalidOption,
                      "clearance " + std::to_string(o.clearance_mm) + " mm: " + r.message +
                          " (the interface mesh is too coarse or thin there for this clearance; "
                          "try a smaller --clearance or more tets)");
  if (auto st = ctx.check(); !st) return st.error();
  measure_gaps(shrunk, moved, r);
  if (plan) recheck_plan(shrunk, *plan, r);
  parts = std::move(shrunk);
  r.applied = true;
  return r;
}

}  // namespace volseg
