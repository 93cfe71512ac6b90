#include "volseg/extract.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <cmath>
#include <memory>
#include <numeric>
#include <optional>
#include <sstream>
#include <string>

#include <tbb/parallel_for.h>

#include "detail/carve.h"
#include "detail/extractability.h"
#include "detail/plane_cut.h"
#include "detail/rebuild_parts.h"
#include "detail/surround_graph.h"
#include "detail/vertex_stars.h"
#include "detail/vec3_ops.h"
#include "volseg/verify.h"

namespace volseg {
namespace {

using detail::PartScene;
using detail::SweepTester;

constexpr double kPi = 3.14159265358979323846;

std::string fmt(const Vec3& v) {
  std::ostringstream s;
  s.precision(3);
  s << "(" << v[0] << ", " << v[1] << ", " << v[2] << ")";
  return s.str();
}

// Deterministic, nearly uniform directions (Fibonacci lattice).
std::vector<Vec3> fibonacci_sphere(int n) {
  std::vector<Vec3> out;
  out.reserve(static_cast<size_t>(std::max(n, 0)));
  const double golden = kPi * (3 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1 - (2.0 * i + 1) / n;
    const double r = std::sqrt(std::max(0.0, 1 - z * z));
    const double phi = golden * i;
    out.push_back({r * std::cos(phi), r * std::sin(phi), z});
  }
  return out;
}

// A part's faces shared with parts still in place: unit outward normals
// (duplicates removed: only the minimum over them matters) and per
// neighbour the area-weighted normal sum.
struct SharedFaces {
  std::vector<Vec3> normals;
  std::vector<std::pair<uint32_t, Vec3>> per_neighbor;  // (part, Σ area·n_out)
  Vec3 total{0, 0, 0};                                   // Σ area·n_out over them
  Vec3 all_interfaces{0, 0, 0};                          // the same over every interface face
  size_t faces = 0;
  uint32_t first_face = 0;  // for messages
};

SharedFaces shared_faces(const PartSet& set, uint32_t part, const std::vector<char>& in_r) {
  SharedFaces out;
  const Part& p = set.parts[part];
  std::vector<Vec3> per(set.parts.size(), Vec3{0, 0, 0});
  std::vector<char> seen(set.parts.size(), 0);
  for (size_t f = 0; f < p.mesh.triangles.size(); ++f) {
    const int32_t nb = p.face_neighbor[f];
    if (nb < 0) continue;
    const Tri& t = p.mesh.triangles[f];
    const Vec3& a = set.positions[p.global_vertex[t[0]]];
    const Vec3& b = set.positions[p.global_vertex[t[1]]];
    const Vec3& c = set.positions[p.global_vertex[t[2]]];
    Vec3 n2 = cross(sub(b, a), sub(c, a));  // 2 · area · n_out
    out.all_interfaces = add(out.all_interfaces, n2);
    const auto r = static_cast<uint32_t>(nb);
    if (r >= in_r.size() || !in_r[r]) continue;
    if (out.faces++ == 0) out.first_face = static_cast<uint32_t>(f);
    per[r] = add(per[r], n2);
    seen[r] = 1;
    out.total = add(out.total, n2);
    if (normalize(n2)) out.normals.push_back(n2);
  }
  std::sort(out.normals.begin(), out.normals.end());
  out.normals.erase(std::unique(out.normals.begin(), out.normals.end()), out.normals.end());
  for (uint32_t r = 0; r < set.parts.size(); ++r)
    if (seen[r]) out.per_neighbor.emplace_back(r, per[r]);
  return out;
}

// min over shared faces of -d·n_out: how squarely the part leaves them.
// -d·n for face f of tet t, n its unit normal out of t; `if_flat` for a
// zero-area face (the callers differ on whether such a face blocks).
double tet_face_clearance(const TetMesh& tets, uint32_t t, int f, const Vec3& d, double if_flat) {
  const auto& tt = tets.tets[t];
  const Vec3& a = tets.positions[tt[kTetFace[f][0]]];
  Vec3 n = cross(sub(tets.positions[tt[kTetFace[f][1]]], a), sub(tets.positions[tt[kTetFace[f][2]]], a));
  return normalize(n) ? -dot(d, n) : if_flat;
}

double clearance(const SharedFaces& sf, const Vec3& d) {
  double c = 1;
  for (const Vec3& n : sf.normals) c = std::min(c, -dot(d, n));
  return c;
}

Vec3 part_centroid(const PartSet& set, const Part& p) {
  Vec3 c{0, 0, 0};
  for (uint32_t g : p.global_vertex) c = add(c, set.positions[g]);
  return p.global_vertex.empty() ? c : scale(c, 1.0 / static_cast<double>(p.global_vertex.size()));
}

struct Candidates {
  std::vector<Vec3> dirs;
  void add_dir(Vec3 v) {
    if (!normalize(v)) return;
    for (const Vec3& d : dirs)
      if (dot(d, v) > 1 - 1e-12) return;
    dirs.push_back(v);
  }
};

// The collision scene of the parts in place, built on the first global test:
// most searches fail on their shared faces before they need one, and building
// it takes every remaining part's triangles and convex edges (from the cache
// where a part is unchanged). The part set must not change while it is in use.
class LazyScene {
 public:
  LazyScene(const PartSet& set, std::vector<uint32_t> parts, detail::PartFacesCache* cache)
      : set_(set), parts_(std::move(parts)), cache_(cache) {}
  const std::shared_ptr<const PartScene>& get() {
    if (!scene_) scene_ = std::make_shared<const PartScene>(set_, parts_, cache_);
    return scene_;
  }
  detail::PartFacesCache* cache() const { return cache_; }

 private:
  const PartSet& set_;
  std::vector<uint32_t> parts_;
  detail::PartFacesCache* cache_;
  std::shared_ptr<const PartScene> scene_;
};

// §3.4 direction search for one part against the parts `remaining`.
struct Search {
  bool found = false;
  Vec3 direction{0, 0, 1};
  double clearance = 0;
  Vec3 best{0, 0, 1};  // o_i when not found: best clearance among the failures
  double best_clearance = -2;
  size_t locally_valid = 0, collision_tests = 0, directions = 0;
  std::string reason;
};

Search search_direction(const PartSet& set, uint32_t part, const std::vector<uint32_t>& remaining,
                        LazyScene& scene, const std::vector<Vec3>& sphere,
                        const ExtractOptions& opt) {
  Search out;
  std::vector<char> in_r(set.parts.size(), 0);
  for (uint32_t r : remaining) in_r[r] = 1;
  const SharedFaces sf = shared_faces(set, part, in_r);

  // Candidates: the negated mean normals first (the natural pulls), then the
  // axes, then the sphere; earlier ones win ties.
  Candidates cand;
  if (sf.faces > 0) {
    cand.add_dir(scale(sf.total, -1));
    for (const auto& [r, n] : sf.per_neighbor) cand.add_dir(scale(n, -1));
  } else {
    // Nothing shared any more: away from where its neighbours were, else
    // away from the model's centre.
    cand.add_dir(scale(sf.all_interfaces, -1));
    BoundingBox bb = bounding_box(set.positions);
    cand.add_dir(sub(part_centroid(set, set.parts[part]),
                     scale(add(bb.min, bb.max), 0.5)));
  }
  for (int a = 0; a < 3; ++a)
    for (double s : {1.0, -1.0}) {
      Vec3 e{0, 0, 0};
      e[a] = s;
      cand.add_dir(e);
    }
  for (const Vec3& d : sphere) cand.add_dir(d);
  out.directions = cand.dirs.size();

  std::vector<double> cl(cand.dirs.size());
  for (size_t i = 0; i < cand.dirs.size(); ++i) cl[i] = clearance(sf, cand.dirs[i]);
  std::vector<uint32_t> rank(cand.dirs.size());
  std::iota(rank.begin(), rank.end(), 0u);
  std::stable_sort(rank.begin(), rank.end(),
                   [&](uint32_t a, uint32_t b) { return cl[a] > cl[b] + 1e-12; });
  out.best = cand.dirs[rank[0]];
  out.best_clearance = cl[rank[0]];
  for (uint32_t i : rank) out.locally_valid += cl[i] >= opt.min_clearance ? 1 : 0;
  if (out.locally_valid == 0) {
    out.reason = "no direction leaves all " + std::to_string(sf.faces) +
                 " shared faces (best clearance " + std::to_string(out.best_clearance) + " at " +
                 fmt(out.best) + ")";
    return out;
  }
  if (remaining.empty()) {
    out.found = true;
    out.direction = out.best;
    out.clearance = out.best_clearance;
    return out;
  }
  SweepTester tester(set, part, remaining, scene.get(), scene.cache());
  std::string first_hit;
  for (uint32_t i : rank) {
    if (cl[i] < opt.min_clearance || out.collision_tests >= static_cast<size_t>(opt.max_global_tests))
      break;
    ++out.collision_tests;
    detail::SweepHits h = tester.test(cand.dirs[i], true);
    if (!h.collides()) {
      out.found = true;
      out.direction = cand.dirs[i];
      out.clearance = cl[i];
      return out;
    }
    if (first_hit.empty()) first_hit = h.error.empty() ? h.first : h.error;
  }
  out.reason = std::to_string(out.locally_valid) + " directions leave the shared faces; the best " +
               std::to_string(out.collision_tests) + " collide (first: " + first_hit + ")";
  return out;
}

// r_i: two points farthest apart, exact among the extremes along many
// directions (the true pair is within cos(spacing) of it).
std::pair<Vec3, Vec3> farthest_pair(const std::vector<Vec3>& pts) {
  if (pts.empty()) return {};
  std::vector<size_t> idx;
  for (const Vec3& d : fibonacci_sphere(96)) {
    size_t lo = 0, hi = 0;
    for (size_t i = 1; i < pts.size(); ++i) {
      if (dot(pts[i], d) < dot(pts[lo], d)) lo = i;
      if (dot(pts[i], d) > dot(pts[hi], d)) hi = i;
    }
    idx.push_back(lo), idx.push_back(hi);
  }
  std::sort(idx.begin(), idx.end());
  idx.erase(std::unique(idx.begin(), idx.end()), idx.end());
  double best = -1;
  std::pair<Vec3, Vec3> out{pts[0], pts[0]};
  for (size_t a = 0; a < idx.size(); ++a)
    for (size_t b = a + 1; b < idx.size(); ++b) {
      const Vec3 d = sub(pts[idx[b]], pts[idx[a]]);
      if (dot(d, d) > best) best = dot(d, d), out = {pts[idx[a]], pts[idx[b]]};
    }
  return out;
}

// Which pieces of a cut become parts: components too small or too thin are
// merged into the neighbouring piece they share most faces with (all pieces
// carry the split part's label, so a merge never mixes labels).
struct Grouping {
  std::vector<uint32_t> group;  // per piece: the piece it was merged into (a root)
  std::vector<uint32_t> roots;  // surviving pieces, largest first
  uint32_t merged = 0;
};

Grouping group_pieces(const detail::Pieces& pcs, double part_volume, const ExtractOptions& opt) {
  const size_t n = pcs.pieces.size();
  Grouping g;
  g.group.resize(n);
  std::iota(g.group.begin(), g.group.end(), 0u);
  std::vector<double> vol(n);
  std::vector<double> reach(n);
  std::vector<size_t> members(n, 1);
  for (size_t i = 0; i < n; ++i) vol[i] = pcs.pieces[i].volume_mm3, reach[i] = pcs.pieces[i].reach_mm;
  std::vector<std::map<uint32_t, size_t>> shared = pcs.shared;
  std::vector<char> alive(n, 1);
  const double min_vol = std::max(opt.min_piece_volume_mm3, opt.min_piece_fraction * part_volume);
  auto small = [&](size_t i) {
    return vol[i] < min_vol || (members[i] == 1 && reach[i] < opt.min_piece_thickness_mm);
  };
  for (size_t alive_count = n; alive_count > 1;) {
    int64_t s = -1;
    for (size_t i = 0; i < n; ++i)
      if (alive[i] && small(i) && (s < 0 || vol[i] < vol[static_cast<size_t>(s)])) s = static_cast<int64_t>(i);
    if (s < 0) break;
    const auto si = static_cast<uint32_t>(s);
    int64_t into = -1;
    size_t into_faces = 0;
    for (const auto& [j, faces] : shared[si]) {
      if (!alive[j] || j == si || faces == 0) continue;
      if (into < 0 || faces > into_faces ||
          (faces == into_faces && vol[j] > vol[static_cast<size_t>(into)]))
        into = j, into_faces = faces;
    }
    if (into < 0) break;  // not adjacent to any piece (cannot happen in a connected part)
    const auto t = static_cast<uint32_t>(into);
    alive[si] = 0;
    --alive_count;
    ++g.merged;
    vol[t] += vol[si];
    reach[t] = std::max(reach[t], reach[si]);
    members[t] += members[si];
    for (const auto& [j, faces] : shared[si]) {
      if (j == t) continue;
      shared[t][j] += faces;
      shared[j][t] += faces;
      shared[j].erase(si);
    }
    shared[t].erase(si);
    shared[si].clear();
    for (uint32_t& x : g.group)
      if (x == si) x = t;
  }
  for (size_t i = 0; i < n; ++i)
    if (alive[i]) g.roots.push_back(static_cast<uint32_t>(i));
  std::sort(g.roots.begin(), g.roots.end(), [&](uint32_t a, uint32_t b) {
    return vol[a] != vol[b] ? vol[a] > vol[b] : a < b;
  });
  // Every surviving group must be large enough, or the plane is rejected.
  for (uint32_t r : g.roots)
    if (vol[r] < min_vol) g.roots.clear();
  return g;
}

struct SplitAttempt {
  bool done = false;
  std::string reason;
  SplitRecord record;
};

// max over candidate directions of min over `normals` of -d·n: how well a
// piece with these shared faces could leave them (the local filter alone).
double best_local_clearance(std::vector<Vec3> normals, const Vec3& area_sum,
                            const std::vector<Vec3>& sphere) {
  if (normals.empty()) return 1;
  std::sort(normals.begin(), normals.end());
  normals.erase(std::unique(normals.begin(), normals.end()), normals.end());
  Candidates cand;
  cand.add_dir(scale(area_sum, -1));
  for (const Vec3& d : sphere) cand.add_dir(d);
  double best = -2;
  for (const Vec3& d : cand.dirs) {
    double c = 1;
    for (const Vec3& n : normals) {
      c = std::min(c, -dot(d, n));
      if (c <= best) break;
    }
    best = std::max(best, c);
  }
  return best;
}

// What stage 4 asks of a part it changed (check_part without the
// self-intersection test): a valid solid, closed, manifold, oriented
// outward, in one piece.
bool valid_solid(const PartCheck& pc) {
  return pc.closed && pc.manifold_edges && pc.manifold_vertices && pc.oriented && pc.outward &&
         pc.connected;
}

// §3.4 division plane: anchor at the centroid of the part's interface
// vertices, normal o_i × r_i. Variants rotate the normal about o_i and move
// the anchor; each is tried on a scratch copy of the part, and the one whose
// pieces can best leave their shared faces (the paper: "extractability is
// optimized") is cut for real, the paper's plane winning ties.
Result<SplitAttempt> split_part(TetMesh& tets, std::vector<uint32_t>& tet_region,
                                std::vector<uint32_t>& region_label, PartSet& set, uint32_t part,
                                const std::vector<char>& in_r, const Vec3& o,
                                const std::vector<Vec3>& sphere, const ExtractOptions& opt,
                                Context& ctx) {
  constexpr uint32_t kOutside = 0xFFFFFFFFu;
  SplitAttempt out;
  const Part& p = set.parts[part];
  const uint32_t region = p.region, label = p.label;
  const double part_volume = p.volume_mm3;
  // Two printable pieces need twice the smallest printable volume: no trial cut can help.
  if (part_volume < 2 * opt.min_piece_volume_mm3) {
    std::ostringstream why;
    why << "part volume " << part_volume << " mm^3 is below two printable pieces (2 x "
        << opt.min_piece_volume_mm3 << " mm^3)";
    out.reason = why.str();
    return out;
  }

  // Interface vertices: with the parts in place, else all, else every vertex.
  std::vector<char> mark(set.positions.size(), 0);
  std::vector<Vec3> pts;
  for (int pass = 0; pass < 3 && pts.empty(); ++pass) {
    for (size_t f = 0; f < p.mesh.triangles.size(); ++f) {
      const int32_t nb = p.face_neighbor[f];
      if (pass == 0 && (nb < 0 || !in_r[static_cast<size_t>(nb)])) continue;
      if (pass == 1 && nb < 0) continue;
      for (uint32_t v : p.mesh.triangles[f]) {
        const uint32_t g = p.global_vertex[v];
        if (!mark[g]) mark[g] = 1, pts.push_back(set.positions[g]);
      }
    }
  }
  Vec3 anchor{0, 0, 0};
  for (const Vec3& x : pts) anchor = add(anchor, x);
  anchor = scale(anchor, 1.0 / static_cast<double>(pts.size()));
  auto [r0, r1] = farthest_pair(pts);
  Vec3 r = sub(r1, r0);
  Vec3 n0 = cross(o, r);
  if (!(norm(n0) > 1e-9 * norm(r))) {
    // r_i along o_i: the widest pair across o_i instead.
    std::vector<Vec3> flat;
    for (const Vec3& x : pts) flat.push_back(sub(x, scale(o, dot(x, o))));
    auto [f0, f1] = farthest_pair(flat);
    r = sub(f1, f0);
    n0 = cross(o, r);
  }
  if (!normalize(n0)) {
    Vec3 axis{0, 0, 0};
    axis[std::fabs(o[0]) < 0.6 ? 0 : (std::fabs(o[1]) < 0.6 ? 1 : 2)] = 1;
    n0 = cross(o, axis);
    normalize(n0);
  }
  Vec3 m0 = cross(o, n0);
  normalize(m0);
  out.record.part = part;
  out.record.region = region;
  out.record.label = label;
  out.record.blocked_direction = o;
  out.record.diameter = r;

  // Trials: the paper's plane, the normal rotated about o_i, then offsets.
  double lo = 1e300, hi = -1e300;
  for (uint32_t g : p.global_vertex) {
    lo = std::min(lo, dot(sub(set.positions[g], anchor), n0));
    hi = std::max(hi, dot(sub(set.positions[g], anchor), n0));
  }
  struct Trial {
    double angle, offset;
  };
  std::vector<Trial> trials{{0, 0}};
  for (int k = 1; k <= 3; ++k) trials.push_back({k * kPi / 8, 0}), trials.push_back({-k * kPi / 8, 0});
  trials.push_back({kPi / 2, 0});
  for (double f : {0.25, -0.25, 0.5, -0.5, 0.75, -0.75})
    trials.push_back({0, f * (f > 0 ? hi : -lo)});
  if (trials.size() > static_cast<size_t>(opt.plane_trials)) trials.resize(static_cast<size_t>(opt.plane_trials));
  double edge_sum = 0;
  size_t edge_count = 0;
  for (const Tri& t : p.mesh.triangles)
    for (int k = 0; k < 3; ++k)
      edge_sum += norm(sub(p.mesh.positions[t[k]], p.mesh.positions[t[(k + 1) % 3]])), ++edge_count;
  const double mean_edge = edge_count ? edge_sum / static_cast<double>(edge_count) : 1;
  auto plane_of = [&](const Trial& tr) {
    detail::Plane plane;
    plane.normal = add(scale(n0, std::cos(tr.angle)), scale(m0, std::sin(tr.angle)));
    normalize(plane.normal);
    plane.anchor = add(anchor, scale(plane.normal, tr.offset));
    return plane;
  };
  std::vector<detail::Plane> planes;
  for (const Trial& tr : trials) planes.push_back(plane_of(tr));
  {
    // A tet-scale lock (at most straighten_max_blocking of the shared area
    // blocks o_i): planes through the blocking faces' area-weighted centroid,
    // normal to o_i, to the paper's normal and to the third axis, through it
    // and 2 and 4 mean edge lengths to either side. The paper's plane through
    // the part's centroid tends to leave such a lock inside one piece, which
    // is then cut again (method-extraction.md, "Local planes").
    Vec3 c{0, 0, 0};
    double w = 0, shared_area = 0;
    for (size_t f = 0; f < p.mesh.triangles.size(); ++f) {
      const int32_t nb = p.face_neighbor[f];
      if (nb < 0 || !in_r[static_cast<size_t>(nb)]) continue;
      const Tri& t = p.mesh.triangles[f];
      const Vec3& a = set.positions[p.global_vertex[t[0]]];
      const Vec3& b = set.positions[p.global_vertex[t[1]]];
      const Vec3& cc = set.positions[p.global_vertex[t[2]]];
      Vec3 n = cross(sub(b, a), sub(cc, a));
      const double l = norm(n);
      shared_area += l;
      if (!(l > 0) || -dot(o, n) / l >= opt.min_clearance) continue;
      c = add(c, scale(add(add(a, b), cc), l / 3));
      w += l;
    }
    if (w > 0 && w <= opt.straighten_max_blocking * shared_area) {
      c = scale(c, 1 / w);
      for (const Vec3& nrm : {o, n0, m0}) {
        for (double off : {0.0, 2.0, -2.0, 4.0, -4.0}) {
          detail::Plane pl;
          pl.normal = nrm;
          pl.anchor = add(c, scale(nrm, off * mean_edge));
          planes.push_back(pl);
        }
      }
    }
  }

  // The scratch copy remembers, per boundary face, the part across it
  // (BoundaryFace::input_face; cut_region splits these records with the faces).
  std::vector<uint32_t> part_of_region(region_label.size(), kOutside);
  for (const Part& q : set.parts) part_of_region[q.region] = q.index;
  std::vector<uint32_t> origin;
  TetMesh scratch = detail::region_submesh(tets, tet_region, region, &origin);
  const std::vector<uint32_t> scratch_region(scratch.tets.size(), 0);
  std::vector<double> scratch_volume(scratch.tets.size());  // once, for every plane's estimate
  for (uint32_t i = 0; i < scratch.tets.size(); ++i) {
    scratch_volume[i] = tet_volume(scratch, i);
    if (!(scratch_volume[i] > 0)) {
      out.reason = "tet " + std::to_string(origin[i]) + " of the part is inverted; it cannot be cut";
      return out;
    }
  }
  for (uint32_t i = 0; i < scratch.tets.size(); ++i)
    for (int f = 0; f < 4; ++f) {
      if (scratch.neighbors[i][f] != -1) continue;
      const int32_t nb = tets.neighbors[origin[i]][f];
      const uint32_t across =
          nb < 0 ? kOutside : part_of_region[tet_region[static_cast<size_t>(nb)]];
      scratch.boundary.push_back({i, static_cast<uint8_t>(f), across, 0});
    }

  const tet_edit::FeatureSize tol(opt.snap_rel_tol * bounding_box(set.positions).diagonal(),
                                  opt.min_feature_rel, opt.min_feature_mm);

  // One plane on the scratch copy: the pieces it leaves (after merging small
  // ones), whether each is a valid solid, and how well each could leave.
  struct Evaluation {
    bool usable = false, pinched = false;
    size_t passing = 0;
    double worst = -3;
    std::string reason;
  };
  // A usable plane's score: how many of its pieces can leave their shared
  // faces locally, and the worst of their best clearances.
  auto score = [&](Evaluation& ev, const Grouping& grp, const std::vector<std::vector<Vec3>>& normals,
                   const std::vector<Vec3>& sums) {
    ev.usable = true;
    ev.worst = 2;
    for (uint32_t root : grp.roots) {
      const double c = best_local_clearance(normals[root], sums[root], sphere);
      ev.passing += c >= opt.min_clearance ? 1 : 0;
      ev.worst = std::min(ev.worst, c);
    }
  };
  auto evaluate = [&](const detail::Plane& plane, Context& trial_ctx) -> Result<Evaluation> {
    Evaluation ev;
    TetMesh tm;  // a copy with room for the cut's new tets (a copy has none, and the cut would copy it again)
    tm.positions.reserve(scratch.positions.size() + scratch.positions.size() / 4);
    tm.tets.reserve(scratch.tets.size() + scratch.tets.size() / 4);
    tm.neighbors.reserve(scratch.tets.size() + scratch.tets.size() / 4);
    tm.boundary.reserve(scratch.boundary.size() + scratch.boundary.size() / 4);
    tm = scratch;
    std::vector<uint32_t> tr(tm.tets.size(), 0);
    auto cut = detail::cut_region(tm, tr, 0, plane, tol, trial_ctx);
    if (!cut.ok()) return cut.error();
    detail::Pieces pcs = detail::pieces_by_side(tm, tr, 0, cut->side);
    Grouping grp = group_pieces(pcs, part_volume, opt);
    if (grp.roots.size() < 2) {
      ev.reason = std::to_string(pcs.pieces.size()) + " pieces, " +
                  (grp.roots.empty() ? std::string("some too small") : std::string("one after merging"));
      return ev;
    }
    // A plane through vertices of the part's surface can pinch a piece at a
    // vertex or an edge: check each piece as a part of its own.
    std::vector<uint32_t> piece_region(tm.tets.size());
    for (uint32_t t = 0; t < tm.tets.size(); ++t) piece_region[t] = grp.group[pcs.piece_of_tet[t]];
    std::vector<uint32_t> labels(pcs.pieces.size(), 0);
    auto solids = detail::rebuild_parts(tm, piece_region, labels, trial_ctx);
    if (!solids.ok()) return solids.error();
    VerifyOptions vo;
    vo.self_intersections = false;
    for (const Part& q : solids->parts) {
      const PartCheck pc = check_part(q, vo);
      if (!valid_solid(pc)) {
        ev.pinched = true;
        ev.reason = "a piece is not a valid solid (" + pc.message + ")";
        return ev;
      }
    }
    // Each piece's faces shared with parts in place or with a sibling piece.
    std::vector<uint32_t> across(4 * tm.tets.size(), kOutside);
    for (const BoundaryFace& bf : tm.boundary) across[4 * size_t{bf.tet} + bf.local] = bf.input_face;
    std::vector<std::vector<Vec3>> normals(pcs.pieces.size());
    std::vector<Vec3> sums(pcs.pieces.size(), Vec3{0, 0, 0});
    for (uint32_t t = 0; t < tm.tets.size(); ++t) {
      const uint32_t g = piece_region[t];
      for (int f = 0; f < 4; ++f) {
        const int32_t nb = tm.neighbors[t][f];
        const uint32_t a = across[4 * size_t{t} + static_cast<size_t>(f)];
        const bool shared = nb >= 0 ? piece_region[static_cast<size_t>(nb)] != g
                                    : a != kOutside && a < in_r.size() && in_r[a];
        if (!shared) continue;
        const auto& tt = tm.tets[t];
        const Vec3& v0 = tm.positions[tt[kTetFace[f][0]]];
        Vec3 n = cross(sub(tm.positions[tt[kTetFace[f][1]]], v0),
                       sub(tm.positions[tt[kTetFace[f][2]]], v0));
        sums[g] = add(sums[g], n);
        if (normalize(n)) normals[g].push_back(n);
      }
    }
    score(ev, grp, normals, sums);
    return ev;
  };

  // The same, worked out without cutting (detail::pieces_across): the
  // pieces, their grouping and their faces' normals. Only whether a piece is
  // a valid solid needs the cut (a plane through the part's surface vertices
  // can pinch one); `exact` is false when a tet lies in the plane.
  auto estimate = [&](const detail::Plane& plane, bool& exact) -> Evaluation {
    Evaluation ev;
    const detail::PiecesAcross pa =
        detail::pieces_across(scratch, scratch_region, 0, plane, tol, &scratch_volume);
    exact = !pa.flat;
    if (pa.flat) return ev;
    const detail::Pieces& pcs = pa.pieces;
    Grouping grp = group_pieces(pcs, part_volume, opt);
    if (grp.roots.size() < 2) {
      ev.reason = std::to_string(pcs.pieces.size()) + " pieces, " +
                  (grp.roots.empty() ? std::string("some too small") : std::string("one after merging"));
      return ev;
    }
    std::vector<std::vector<Vec3>> normals(pcs.pieces.size());
    std::vector<Vec3> sums(pcs.pieces.size(), Vec3{0, 0, 0});
    auto group_of = [&](uint32_t piece) { return grp.group[piece]; };
    // Faces shared with the parts in place, clipped to each side.
    for (const BoundaryFace& bf : scratch.boundary) {
      if (!(bf.input_face < in_r.size() && in_r[bf.input_face])) continue;
      const auto& tt = scratch.tets[bf.tet];
      const Vec3& v0 = scratch.positions[tt[kTetFace[bf.local][0]]];
      Vec3 n = cross(sub(scratch.positions[tt[kTetFace[bf.local][1]]], v0),
                     sub(scratch.positions[tt[kTetFace[bf.local][2]]], v0));
      for (int sign : {1, -1}) {
        const uint32_t piece = sign > 0 ? pa.plus[bf.tet] : pa.minus[bf.tet];
        if (piece == detail::kNoPiece) continue;
        double sd[3];
        for (int k = 0; k < 3; ++k) sd[k] = sign * pa.side[tt[kTetFace[bf.local][k]]];
        const double frac = detail::fraction_above(sd, 3);
        if (!(frac > 0)) continue;
        const uint32_t g = group_of(piece);
        sums[g] = add(sums[g], scale(n, frac));
        Vec3 u = n;
        if (normalize(u)) normals[g].push_back(u);
      }
    }
    // Faces between pieces of two groups: in the plane, facing out of each.
    Vec3 pn = plane.normal;
    normalize(pn);
    for (uint32_t t = 0; t < scratch.tets.size(); ++t) {
      const uint32_t a = pa.plus[t];
      if (a == detail::kNoPiece) continue;
      auto across_plane = [&](uint32_t b, double area2) {  // area2: twice the area
        const uint32_t ga = group_of(a), gb = group_of(b);
        if (ga == gb) return;
        sums[ga] = add(sums[ga], scale(pn, -area2));
        sums[gb] = add(sums[gb], scale(pn, area2));
        normals[ga].push_back(scale(pn, -1));
        normals[gb].push_back(pn);
      };
      const auto& tt = scratch.tets[t];
      if (pa.minus[t] != detail::kNoPiece) {
        std::array<Vec3, 4> corners;
        double sd[4];
        for (int k = 0; k < 4; ++k) corners[k] = scratch.positions[tt[k]], sd[k] = pa.side[tt[k]];
        across_plane(pa.minus[t], 2 * detail::section_area(corners, sd));
      }
      int on_plane = 0;  // a face in the plane has three corners on it
      for (uint32_t v : tt) on_plane += pa.side[v] == 0 ? 1 : 0;
      if (on_plane < 3) continue;
      for (int f = 0; f < 4; ++f) {  // a face in the plane, material below it
        const int32_t nb = scratch.neighbors[t][f];
        if (nb < 0 || pa.minus[static_cast<size_t>(nb)] == detail::kNoPiece) continue;
        bool in_plane = true;
        for (int k = 0; k < 3; ++k) in_plane = in_plane && pa.side[tt[kTetFace[f][k]]] == 0;
        if (!in_plane) continue;
        const Vec3& v0 = scratch.positions[tt[kTetFace[f][0]]];
        across_plane(pa.minus[static_cast<size_t>(nb)],
                     norm(cross(sub(scratch.positions[tt[kTetFace[f][1]]], v0),
                                sub(scratch.positions[tt[kTetFace[f][2]]], v0))));
      }
    }
    score(ev, grp, normals, sums);
    return ev;
  };

  // Every plane is estimated (in parallel); then, best estimate first, the
  // planes are cut on the scratch copy until one gives valid pieces. A cut
  // evaluation costs about ten estimates (copy, cut, rebuild and check the
  // pieces), and the trials used to cut every plane. Each trial gets a quiet
  // context (extract_parts would report "parts" progress from worker
  // threads); the job's context is checked between the steps.
  std::vector<Evaluation> est(planes.size());
  std::vector<char> exact(planes.size(), 0);
  tbb::parallel_for(size_t(0), planes.size(), [&](size_t ti) {
    bool ex = false;
    est[ti] = estimate(planes[ti], ex);
    exact[ti] = ex;
  });
  if (Status s = ctx.check(); !s) return s.error();
  auto better = [](const Evaluation& x, const Evaluation& y) {  // x ranks before y
    if (x.usable != y.usable) return x.usable;
    if (x.passing != y.passing) return x.passing > y.passing;
    return x.worst > y.worst + 1e-9;
  };
  std::vector<size_t> order(planes.size());
  std::iota(order.begin(), order.end(), size_t{0});
  // Planes the estimate cannot work out go first (their cut decides); then
  // by estimate, the earlier trial winning ties (the paper's plane first).
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    if (exact[a] != exact[b]) return !exact[a];
    return exact[a] && better(est[a], est[b]);
  });
  int best = -1;
  detail::Plane best_plane;
  std::string last;
  for (size_t ti : order) {
    if (exact[ti] && !est[ti].usable) {
      last = est[ti].reason;
      continue;
    }
    if (Status s = ctx.check(); !s) return s.error();
    Context quiet;
    detail::Plane plane = planes[ti];
    auto ev = evaluate(plane, quiet);
    if (ev.ok() && ev->pinched) {
      // Off the vertices it went through: a plane in general position cuts
      // a manifold solid into manifold pieces.
      plane.anchor = add(plane.anchor, scale(plane.normal, 0.0137 * mean_edge));
      ev = evaluate(plane, quiet);
    }
    if (!ev.ok()) return ev.error();
    if (!ev->usable) {
      last = ev->reason;
      continue;
    }
    best = static_cast<int>(ti);
    best_plane = plane;
    break;
  }
  if (best < 0) {
    out.reason = "no plane of " + std::to_string(planes.size()) +
                 " gives two printable pieces (" + last + ")";
    return out;
  }

  // Cut the real mesh with the chosen plane.
  const detail::Plane plane = best_plane;
  auto real = detail::cut_region(tets, tet_region, region, plane, tol, ctx);
  if (!real.ok()) return real.error();
  detail::Pieces rp = detail::pieces_by_side(tets, tet_region, region, real->side);
  Grouping rg = group_pieces(rp, part_volume, opt);
  if (rg.roots.size() < 2) {
    // Cannot differ from the scratch copy; the refinement would stay harmless.
    return make_error(ErrorCode::kInternal, "plane cut of part " + std::to_string(part) +
                                                " gave " + std::to_string(rg.roots.size()) +
                                                " pieces on the mesh but more on its copy");
  }
  std::vector<uint32_t> region_of_root(rp.pieces.size(), region);
  for (size_t k = 1; k < rg.roots.size(); ++k) {
    region_of_root[rg.roots[k]] = static_cast<uint32_t>(region_label.size());
    region_label.push_back(label);
  }
  for (size_t i = 0; i < rp.pieces.size(); ++i)
    for (uint32_t t : rp.pieces[i].tets) tet_region[t] = region_of_root[rg.group[i]];
  out.record.anchor = plane.anchor;
  out.record.normal = plane.normal;
  out.record.plane_trial = best;
  out.record.merged_pieces = rg.merged;
  out.record.split_edges = real->split_edges;
  out.record.new_tets = real->new_tets;
  std::vector<uint32_t> piece_regions;
  for (uint32_t root : rg.roots) piece_regions.push_back(region_of_root[root]);

  auto fresh = detail::rebuild_parts(tets, tet_region, region_label, ctx);
  if (!fresh.ok()) return fresh.error();
  set = std::move(*fresh);
  for (uint32_t reg : piece_regions)
    for (const Part& q : set.parts)
      if (q.region == reg) {
        out.record.pieces.push_back(q.index);
        out.record.piece_volumes_mm3.push_back(q.volume_mm3);
      }
  out.done = true;
  return out;
}

// ---------------------------------------------------------------- peeling
//
// Interfaces from the partition are made of tet faces: a staircase whose
// faces point every way, so neighbouring parts interlock at the scale of a
// tet even where the interface as a whole would let them part. Cutting such
// a part by planes cannot help (every piece keeps the staircase). Instead,
// interior tets (no outer face, so the parts stay conforming) are moved
// across the faces that block the chosen direction, one move per face,
// the move that removes the most blocking faces first. Every round is
// validated (each touched part closed, manifold, connected) and undone if it
// breaks a part.

// The faces of `part` shared with the parts in_r_part marks, as (tet of the
// part, local face), sorted.
std::vector<std::pair<uint32_t, int>> shared_tet_faces(const TetMesh& tets, const PartSet& set,
                                                       uint32_t part,
                                                       const std::vector<char>& in_r_part) {
  std::vector<std::pair<uint32_t, int>> out;
  const Part& p = set.parts[part];
  for (size_t f = 0; f < p.mesh.triangles.size(); ++f) {
    const int32_t nb = p.face_neighbor[f];
    if (nb < 0 || static_cast<size_t>(nb) >= in_r_part.size() || !in_r_part[static_cast<size_t>(nb)])
      continue;
    const uint32_t t = p.face_tet[f];
    const Tri& lt = p.mesh.triangles[f];
    std::array<uint32_t, 3> g{p.global_vertex[lt[0]], p.global_vertex[lt[1]], p.global_vertex[lt[2]]};
    std::sort(g.begin(), g.end());
    for (int k = 0; k < 4; ++k) {
      std::array<uint32_t, 3> h{tets.tets[t][kTetFace[k][0]], tets.tets[t][kTetFace[k][1]],
                                tets.tets[t][kTetFace[k][2]]};
      std::sort(h.begin(), h.end());
      if (h == g) {
        out.emplace_back(t, k);
        break;
      }
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

// 2·area·n_out of a part's faces shared with the parts in_r marks, with their
// lengths, sum and total length (twice the shared area).
struct SharedNormals {
  std::vector<Vec3> n2;
  std::vector<double> len;
  Vec3 total{0, 0, 0};
  double area = 0;
  // Twice the shared area whose faces d leaves with clearance >= eps.
  double passing_area(const Vec3& d, double eps) const {
    double ok = 0;
    for (size_t k = 0; k < n2.size(); ++k)
      if (len[k] > 0 && -dot(d, n2[k]) / len[k] >= eps) ok += len[k];
    return ok;
  }
};
SharedNormals shared_normals(const PartSet& set, uint32_t part, const std::vector<char>& in_r) {
  SharedNormals out;
  const Part& p = set.parts[part];
  for (size_t f = 0; f < p.mesh.triangles.size(); ++f) {
    const int32_t nb = p.face_neighbor[f];
    if (nb < 0 || !in_r[static_cast<size_t>(nb)]) continue;
    const Tri& t = p.mesh.triangles[f];
    const Vec3& a = set.positions[p.global_vertex[t[0]]];
    out.n2.push_back(cross(sub(set.positions[p.global_vertex[t[1]]], a),
                           sub(set.positions[p.global_vertex[t[2]]], a)));
    out.total = add(out.total, out.n2.back());
    out.len.push_back(norm(out.n2.back()));
    out.area += out.len.back();
  }
  return out;
}

// The direction for a peel: the candidate under which the least shared area blocks.
struct PeelTarget {
  Vec3 direction{0, 0, 1};
  double blocking_fraction = 1;  // of the shared area
  std::vector<Vec3> runners_up;  // the next best directions, at least 15° apart, best first
};

PeelTarget peel_target(const PartSet& set, uint32_t part, const std::vector<char>& in_r,
                       const std::vector<Vec3>& sphere, const ExtractOptions& opt) {
  PeelTarget out;
  const SharedNormals sn = shared_normals(set, part, in_r);
  if (sn.n2.empty()) return out;
  const double area = sn.area;
  Candidates cand;
  cand.add_dir(scale(sn.total, -1));
  for (const Vec3& d : sphere) cand.add_dir(d);
  double best = -1;
  // Each candidate against every shared face: in parallel, then read in order.
  std::vector<double> ok_of(cand.dirs.size());
  tbb::parallel_for(size_t{0}, cand.dirs.size(), [&](size_t i) {
    ok_of[i] = sn.passing_area(cand.dirs[i], opt.min_clearance);
  });
  std::vector<std::pair<double, uint32_t>> passing;  // (-area passing, candidate)
  for (uint32_t i = 0; i < cand.dirs.size(); ++i) {
    const Vec3& d = cand.dirs[i];
    const double ok = ok_of[i];
    passing.emplace_back(-ok, i);
    if (ok > best + 1e-12 * area) best = ok, out.direction = d;
  }
  out.blocking_fraction = 1 - best / area;
  std::stable_sort(passing.begin(), passing.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  const double apart = std::cos(15.0 * 3.14159265358979323846 / 180);
  for (const auto& [neg, i] : passing) {
    if (out.runners_up.size() >= static_cast<size_t>(opt.straighten_directions) - 1) break;
    const Vec3& d = cand.dirs[i];
    bool far = dot(d, out.direction) < apart;
    for (const Vec3& e : out.runners_up) far = far && dot(d, e) < apart;
    if (far && 1 + neg / area <= opt.straighten_max_blocking) out.runners_up.push_back(d);
  }
  return out;
}

struct PeelResult {
  size_t moved = 0;
  size_t blocking_left = 0;  // blocking faces after the last move
  bool rejected = false;  // the final check found a broken part (the caller restores)
  bool rebuilt = false;   // `set` was replaced by the peeled partition's parts
};

Result<PeelResult> peel_part(TetMesh& tets, std::vector<uint32_t>& tet_region,
                             const std::vector<uint32_t>& region_label, PartSet& set,
                             uint32_t part, const std::vector<char>& in_r_part, const Vec3& d,
                             const ExtractOptions& opt, Context& ctx) {
  PeelResult out;
  const uint32_t rp = set.parts[part].region;
  std::vector<char> in_r(region_label.size(), 0);  // by region
  for (const Part& q : set.parts)
    if (q.index < in_r_part.size() && in_r_part[q.index]) in_r[q.region] = 1;
  const size_t nt = tets.tets.size();
  std::vector<char> forced(nt, 0);
  for (const BoundaryFace& bf : tets.boundary) forced[bf.tet] = 1;
  size_t part_tets = 0;
  for (uint32_t r : tet_region) part_tets += r == rp ? 1 : 0;
  const size_t budget = std::max<size_t>(16, static_cast<size_t>(opt.peel_max_tets * static_cast<double>(part_tets)));
  std::vector<uint8_t> moved(nt, 0);  // moves per tet, bounded so peeling cannot cycle
  constexpr uint8_t kMaxMovesPerTet = 4;

  auto clearance_of = [&](uint32_t t, int f) { return tet_face_clearance(tets, t, f, d, 1.0); };
  // Does the face between tets t and u (face f of t) block, given regions?
  auto blocks = [&](uint32_t t, int f, uint32_t u) {
    if (tet_region[t] == rp && in_r[tet_region[u]]) return clearance_of(t, f) < opt.min_clearance;
    if (tet_region[u] == rp && in_r[tet_region[t]]) return clearance_of(t, f) > -opt.min_clearance;
    return false;
  };
  // Blocking faces among the faces of the tets in `set` (each face once).
  auto blocking_in = [&](const std::vector<uint32_t>& cluster) {
    int count = 0;
    for (uint32_t t : cluster)
      for (int f = 0; f < 4; ++f) {
        const int32_t nb = tets.neighbors[t][f];
        if (nb < 0) continue;
        const auto u = static_cast<uint32_t>(nb);
        // A face between two tets of the set is seen twice: count it from the lower one.
        if (u < t && std::find(cluster.begin(), cluster.end(), u) != cluster.end()) continue;
        count += blocks(t, f, u) ? 1 : 0;
      }
    return count;
  };
  // A move of a small cluster: the seed tet to region `to`, grown along the
  // blocking faces the move itself would create (a tooth two or three tets
  // deep moves as a whole). Returns the cluster and the change in blocking faces.
  struct Cluster {
    std::vector<uint32_t> tets;
    int delta = 1;
  };
  auto grow = [&](uint32_t seed, uint32_t to, size_t max_size) {
    Cluster best;
    std::vector<uint32_t> grown{seed};
    if (forced[seed] || moved[seed] >= kMaxMovesPerTet) return best;
    for (;;) {
      const int before = blocking_in(grown);
      std::vector<uint32_t> saved;
      for (uint32_t t : grown) saved.push_back(tet_region[t]), tet_region[t] = to;
      const int after = blocking_in(grown);
      // Tets across the faces this move makes blocking: a tet of any part in
      // place when the cluster joins the part (a tooth can reach into a third
      // part where three meet), a tet of the part when it leaves it. All of
      // them join the cluster at once (breadth first).
      std::vector<uint32_t> next;
      for (uint32_t t : grown) {
        for (int f = 0; f < 4; ++f) {
          const int32_t nb = tets.neighbors[t][f];
          if (nb < 0) continue;
          const auto u = static_cast<uint32_t>(nb);
          const bool candidate = to == rp ? in_r[tet_region[u]] != 0 : tet_region[u] == rp;
          if (candidate && blocks(t, f, u) && std::find(next.begin(), next.end(), u) == next.end())
            next.push_back(u);
        }
      }
      for (size_t i = 0; i < grown.size(); ++i) tet_region[grown[i]] = saved[i];
      if (after - before < best.delta) best.delta = after - before, best.tets = grown;
      if (next.empty() || best.delta < 0 || grown.size() + next.size() > max_size) break;
      bool stuck = false;
      for (uint32_t u : next) {
        if (forced[u] || moved[u] >= kMaxMovesPerTet) stuck = true;
        grown.push_back(u);
      }
      if (stuck) break;
    }
    return best;
  };
  // Local validity after a move, at every vertex and edge of the moved tets:
  // around each, the tets of every region involved must form one fan, and so
  // must the rest (with the outside, at the surface), which is what makes a
  // part's boundary a disk there. A region that lost tets must still connect
  // the neighbours of the moved tets (searched within a bound, else refused).
  std::vector<uint32_t> region_tets(region_label.size(), 0);
  for (uint32_t r : tet_region) ++region_tets[r];
  auto contains_all = [&](uint32_t t, const uint32_t* key, int nk) {
    for (int i = 0; i < nk; ++i)
      if (std::find(tets.tets[t].begin(), tets.tets[t].end(), key[i]) == tets.tets[t].end())
        return false;
    return true;
  };
  // The tets around a vertex (nk = 1) or an edge (nk = 2), found from tet `seed`,
  // and whether each region in `regions` forms one fan there.
  std::vector<uint32_t> fan, fan_parent;
  auto fans_ok = [&](uint32_t seed, const uint32_t* key, int nk, const std::vector<uint32_t>& regions) {
    fan.assign(1, seed);
    for (size_t i = 0; i < fan.size(); ++i)
      for (int f = 0; f < 4; ++f) {
        const int32_t nb = tets.neighbors[fan[i]][f];
        if (nb < 0) continue;
        const auto u = static_cast<uint32_t>(nb);
        // Only across faces that contain the key (the face opposite vertex f).
        bool through = true;
        for (int k = 0; k < nk; ++k) through = through && tets.tets[fan[i]][f] != key[k];
        if (through && contains_all(u, key, nk) && std::find(fan.begin(), fan.end(), u) == fan.end())
          fan.push_back(u);
      }
    const auto n = static_cast<uint32_t>(fan.size());  // node n: the outside
    auto find = [&](uint32_t x) {
      while (fan_parent[x] != x) x = fan_parent[x] = fan_parent[fan_parent[x]];
      return x;
    };
    for (uint32_t x : regions) {
      fan_parent.resize(n + 1);
      for (uint32_t i = 0; i <= n; ++i) fan_parent[i] = i;
      bool outside_used = false;
      for (uint32_t i = 0; i < n; ++i)
        for (int f = 0; f < 4; ++f) {
          bool through = true;
          for (int k = 0; k < nk; ++k) through = through && tets.tets[fan[i]][f] != key[k];
          if (!through) continue;
          const int32_t nb = tets.neighbors[fan[i]][f];
          const bool in_x = tet_region[fan[i]] == x;
          uint32_t j = n;  // across a surface face: the outside, never in x
          if (nb >= 0) {
            const auto it = std::find(fan.begin(), fan.end(), static_cast<uint32_t>(nb));
            j = static_cast<uint32_t>(it - fan.begin());
            if (j == n) continue;
          }
          const bool j_in_x = j < n && tet_region[fan[j]] == x;
          if (j == n) outside_used = true;
          if (in_x == j_in_x) fan_parent[find(i)] = find(j);
        }
      std::vector<uint32_t> roots_x, roots_other;
      for (uint32_t i = 0; i < n; ++i) {
        auto& roots = tet_region[fan[i]] == x ? roots_x : roots_other;
        const uint32_t r = find(i);
        if (std::find(roots.begin(), roots.end(), r) == roots.end()) roots.push_back(r);
      }
      if (outside_used) {
        const uint32_t r = find(n);
        if (std::find(roots_other.begin(), roots_other.end(), r) == roots_other.end())
          roots_other.push_back(r);
      }
      if (roots_x.size() > 1 || roots_other.size() > 1) return false;
    }
    return true;
  };
  std::vector<uint32_t> seen_stamp(nt, 0);
  uint32_t stamp = 0;
  auto still_connected = [&](const std::vector<uint32_t>& cluster, uint32_t region) {
    // The region's tets next to the cluster, joined through the region.
    std::vector<uint32_t> ends;
    for (uint32_t t : cluster)
      for (int32_t nb : tets.neighbors[t])
        if (nb >= 0 && tet_region[static_cast<size_t>(nb)] == region) ends.push_back(static_cast<uint32_t>(nb));
    if (ends.size() < 2) return true;
    // Breadth first from the first end, within a bound; done as soon as the
    // last end is reached (the search visits what it did when it ran to the
    // bound, in the same order, up to that point).
    const uint32_t first = ends[0];
    std::sort(ends.begin(), ends.end());
    ends.erase(std::unique(ends.begin(), ends.end()), ends.end());
    size_t unreached = ends.size() - 1;
    if (unreached == 0) return true;
    ++stamp;
    std::vector<uint32_t> queue{first};
    seen_stamp[first] = stamp;
    for (size_t i = 0; i < queue.size() && queue.size() < 4000; ++i)
      for (int32_t nb : tets.neighbors[queue[i]]) {
        if (nb < 0 || tet_region[static_cast<size_t>(nb)] != region) continue;
        const auto u = static_cast<uint32_t>(nb);
        if (seen_stamp[u] == stamp) continue;
        seen_stamp[u] = stamp;
        queue.push_back(u);
        if (std::binary_search(ends.begin(), ends.end(), u) && --unreached == 0) return true;
      }
    return false;  // an end not reached, or beyond the search bound
  };
  auto move_is_valid = [&](const std::vector<uint32_t>& cluster, const std::vector<uint32_t>& from,
                           uint32_t to) {
    std::vector<uint32_t> regions{to};
    for (uint32_t r : from)
      if (std::find(regions.begin(), regions.end(), r) == regions.end()) regions.push_back(r);
    for (uint32_t r : from)
      if (region_tets[r] == 0) return false;  // a part would vanish
    for (uint32_t t : cluster) {
      const auto& tt = tets.tets[t];
      for (int k = 0; k < 4; ++k)
        if (!fans_ok(t, &tt[k], 1, regions)) return false;
      for (int i = 0; i < 4; ++i)
        for (int j = i + 1; j < 4; ++j) {
          const uint32_t key[2] = {tt[i], tt[j]};
          if (!fans_ok(t, key, 2, regions)) return false;
        }
    }
    for (uint32_t r : from)
      if (r != to && !still_connected(cluster, r)) return false;
    return true;
  };

  // The tets where a face between the part and a part in place can be: those
  // of the part's shared faces now, and every moved tet with its neighbours
  // (a face changes sides only when a tet next to it moves). Kept sorted, so
  // the faces come in the order of a pass over all tets.
  std::vector<uint32_t> frontier;
  for (const auto& tf : shared_tet_faces(tets, set, part, in_r_part)) frontier.push_back(tf.first);
  frontier.erase(std::unique(frontier.begin(), frontier.end()), frontier.end());
  auto widen = [&](const std::vector<uint32_t>& cluster) {
    for (uint32_t t : cluster) {
      frontier.push_back(t);
      for (int32_t nb : tets.neighbors[t])
        if (nb >= 0) frontier.push_back(static_cast<uint32_t>(nb));
    }
  };
  auto settle = [&] {
    std::sort(frontier.begin(), frontier.end());
    frontier.erase(std::unique(frontier.begin(), frontier.end()), frontier.end());
  };

  for (int round = 0; round < opt.peel_max_rounds; ++round) {
    if (Status s = ctx.check(); !s) return s.error();
    // Blocking faces, from the part's tets.
    struct Face {
      uint32_t a, b;
    };
    std::vector<Face> blocking;
    for (uint32_t t : frontier) {
      if (tet_region[t] != rp) continue;
      for (int f = 0; f < 4; ++f) {
        const int32_t nb = tets.neighbors[t][f];
        if (nb >= 0 && in_r[tet_region[static_cast<size_t>(nb)]] && clearance_of(t, f) < opt.min_clearance)
          blocking.push_back({t, static_cast<uint32_t>(nb)});
      }
    }
    out.blocking_left = blocking.size();
    if (blocking.empty() || out.moved >= budget) break;
    size_t moved_this_round = 0;
    for (const Face& fc : blocking) {
      if (out.moved >= budget) break;
      if (tet_region[fc.a] != rp || !in_r[tet_region[fc.b]]) continue;  // changed this round
      const uint32_t rq = tet_region[fc.b];
      // Either the neighbour's tets join the part or the part's tets join the
      // neighbour; only moves that remove blocking faces (so no cycling).
      Cluster into_part = grow(fc.b, rp, 12);
      Cluster into_neighbor = grow(fc.a, rq, 12);
      for (int attempt = 0; attempt < 2; ++attempt) {
        const bool first = (into_part.delta < into_neighbor.delta ||
                            (into_part.delta == into_neighbor.delta &&
                             into_part.tets.size() <= into_neighbor.tets.size())) == (attempt == 0);
        const Cluster& c = first ? into_part : into_neighbor;
        if (c.delta >= 0 || c.tets.empty()) continue;
        const uint32_t to = first ? rp : rq;
        std::vector<uint32_t> from;
        for (uint32_t t : c.tets) {
          from.push_back(tet_region[t]);
          --region_tets[tet_region[t]];
          tet_region[t] = to;
          ++region_tets[to];
        }
        if (move_is_valid(c.tets, from, to)) {
          for (uint32_t t : c.tets) ++moved[t];
          widen(c.tets);
          out.moved += c.tets.size();
          moved_this_round += c.tets.size();
          break;
        }
        for (size_t i = 0; i < c.tets.size(); ++i) {
          --region_tets[to];
          tet_region[c.tets[i]] = from[i];
          ++region_tets[from[i]];
        }
      }
    }
    if (moved_this_round == 0) break;
    settle();
  }
  if (out.moved == 0) return out;
  settle();
  out.blocking_left = 0;
  for (uint32_t t : frontier) {
    if (tet_region[t] != rp) continue;
    for (int f = 0; f < 4; ++f) {
      const int32_t nb = tets.neighbors[t][f];
      if (nb >= 0 && in_r[tet_region[static_cast<size_t>(nb)]] && clearance_of(t, f) < opt.min_clearance)
        ++out.blocking_left;
    }
  }
  // Faces still block d: the direction search would fail on them, so the
  // parts are not rebuilt for it (the caller restores the partition).
  if (out.blocking_left > 0) return out;
  // The local checks should have kept every part valid; confirm once.
  std::vector<uint32_t> touched;
  for (uint32_t t = 0; t < nt; ++t)
    if (moved[t]) touched.push_back(tet_region[t]);
  touched.push_back(rp);
  for (const Part& q : set.parts)
    if (q.index < in_r_part.size() && in_r_part[q.index]) touched.push_back(q.region);
  std::sort(touched.begin(), touched.end());
  touched.erase(std::unique(touched.begin(), touched.end()), touched.end());
  auto fresh = detail::rebuild_parts(tets, tet_region, region_label, ctx);
  if (!fresh.ok()) return fresh.error();
  bool ok = fresh->parts.size() == set.parts.size();
  VerifyOptions vo;
  vo.self_intersections = false;
  for (const Part& q : fresh->parts) {
    if (!ok) break;
    if (!std::binary_search(touched.begin(), touched.end(), q.region)) continue;
    ok = valid_solid(check_part(q, vo));
  }
  if (!ok) {
    out.moved = 0;
    out.rejected = true;
    return out;  // the caller restores the partition
  }
  set = std::move(*fresh);
  out.rebuilt = true;
  return out;
}

// Straightening: a smoothed interface keeps tet-scale overhangs where
// smoothing could not move its vertices (the frozen band near the outer loop,
// paper Fig. 20's thickness limit), and a single face tilted against every
// direction locks a part. Here interior interface vertices of the faces that
// block `d` slide along ±d, a fraction of their shortest edge, until those
// faces clear d. Outer-surface vertices never move (attribute conformance),
// every incident tet stays positive (no fold, no overlap), and only vertices
// of parts still in place move. The caller rebuilds the parts' geometry.
struct StraightenResult {
  size_t moved_vertices = 0;
  size_t blocking_before = 0, blocking_after = 0;  // blocking faces of the part
};

StraightenResult straighten_part(TetMesh& tets, const std::vector<uint32_t>& tet_region,
                                 detail::VertexStars& stars, const PartSet& set, uint32_t part,
                                 const std::vector<char>& in_r_part, const Vec3& d,
                                 const ExtractOptions& opt) {
  StraightenResult out;
  const uint32_t rp = set.parts[part].region;
  uint32_t regions = 0;  // every region with tets is a part
  for (const Part& q : set.parts) regions = std::max(regions, q.region + 1);
  std::vector<char> in_r(regions, 0), movable_region(regions, 0);
  for (const Part& q : set.parts) {
    if (q.region >= regions) continue;
    if (q.index < in_r_part.size() && in_r_part[q.index]) in_r[q.region] = 1;
    if (q.index == part || (q.index < in_r_part.size() && in_r_part[q.index]))
      movable_region[q.region] = 1;
  }
  const size_t nv = tets.positions.size();
  const double target = 2 * opt.min_clearance;  // a margin over the filter's ε
  auto face_clearance = [&](uint32_t t, int f) { return tet_face_clearance(tets, t, f, d, -1.0); };
  auto shared = [&](uint32_t t, int f) {  // face f of a tet of the part, against a part in place
    const int32_t nb = tets.neighbors[t][f];
    return tet_region[t] == rp && nb >= 0 && in_r[tet_region[static_cast<size_t>(nb)]];
  };
  // Blocking faces at v and their worst clearance.
  auto score = [&](const std::vector<uint32_t>& star, uint32_t v) {
    std::pair<int, double> sc{0, 1.0};
    for (const uint32_t t : star) {
      if (tet_region[t] != rp) continue;
      for (int f = 0; f < 4; ++f) {
        if (!shared(t, f)) continue;
        const auto& tt = tets.tets[t];
        if (tt[kTetFace[f][0]] != v && tt[kTetFace[f][1]] != v && tt[kTetFace[f][2]] != v) continue;
        const double c = face_clearance(t, f);
        if (c < target) ++sc.first;
        sc.second = std::min(sc.second, c);
      }
    }
    return sc;
  };
  // The part's faces against parts in place, as (tet, local face): from the
  // part's mesh, not a pass over the tets (same order as such a pass).
  const std::vector<std::pair<uint32_t, int>> faces = shared_tet_faces(tets, set, part, in_r_part);
  std::vector<uint32_t> candidates;
  std::vector<const std::vector<uint32_t>*> star_of;  // per candidate: its tets
  {
    std::vector<char> seen(nv, 0);
    for (const auto& [t, f] : faces) {
      {
        if (face_clearance(t, f) >= target) continue;
        ++out.blocking_before;
        for (int k = 0; k < 3; ++k) {
          const uint32_t v = tets.tets[t][kTetFace[f][k]];
          if (seen[v] || stars.outer(v)) continue;
          seen[v] = 1;
          const std::vector<uint32_t>& star = stars.at(tets, v, t);
          bool ok = true;  // only parts still in place may change
          for (size_t i = 0; i < star.size() && ok; ++i) ok = movable_region[tet_region[star[i]]] != 0;
          if (ok) candidates.push_back(v), star_of.push_back(&star);
        }
      }
    }
  }
  out.blocking_after = out.blocking_before;
  if (candidates.empty()) return out;
  std::vector<char> moved(nv, 0);
  for (int round = 0; round < 6; ++round) {
    bool changed = false;
    for (size_t c = 0; c < candidates.size(); ++c) {
      const uint32_t v = candidates[c];
      const std::vector<uint32_t>& star = *star_of[c];
      const auto before = score(star, v);
      if (before.first == 0) continue;
      const Vec3 x = tets.positions[v];
      double h = 1e300;
      std::vector<double> vol0;
      for (const uint32_t t : star) {
        vol0.push_back(tet_volume(tets, t));
        for (uint32_t w : tets.tets[t])
          if (w != v) h = std::min(h, norm(sub(tets.positions[w], x)));
      }
      // Move directions: along ±d, and across each blocking face at v.
      std::vector<Vec3> dirs{d, scale(d, -1)};
      for (const uint32_t t : star) {
        if (tet_region[t] != rp) continue;
        for (int f = 0; f < 4; ++f) {
          if (!shared(t, f) || face_clearance(t, f) >= target) continue;
          const auto& tt = tets.tets[t];
          if (tt[kTetFace[f][0]] != v && tt[kTetFace[f][1]] != v && tt[kTetFace[f][2]] != v) continue;
          const Vec3& a = tets.positions[tt[kTetFace[f][0]]];
          Vec3 n = cross(sub(tets.positions[tt[kTetFace[f][1]]], a), sub(tets.positions[tt[kTetFace[f][2]]], a));
          if (normalize(n)) dirs.push_back(n), dirs.push_back(scale(n, -1));
        }
      }
      Vec3 best_x = x;
      std::pair<int, double> best = before;
      for (double step : {0.05, 0.1, 0.2, 0.3, 0.45, 0.6}) {
        for (const Vec3& m : dirs) {
          tets.positions[v] = add(x, scale(m, step * h));
          bool positive = true;
          for (size_t i = 0; i < star.size() && positive; ++i)
            positive = tet_volume(tets, star[i]) > 0.05 * std::fabs(vol0[i]);
          if (positive) {
            const auto sc = score(star, v);
            if (sc.first < best.first || (sc.first == best.first && sc.second > best.second + 1e-9))
              best = sc, best_x = tets.positions[v];
          }
        }
        if (best.first == 0) break;  // the smallest move that clears every face here
      }
      tets.positions[v] = best_x;
      if (best_x != x) {
        changed = true;
        if (!moved[v]) moved[v] = 1, ++out.moved_vertices;
      }
    }
    if (!changed) break;
  }
  out.blocking_after = 0;
  for (const auto& [t, f] : faces)
    if (face_clearance(t, f) < target) ++out.blocking_after;
  return out;
}

// Directions to carve along: the least blocked ones (as for a peel), but only
// those for which every loop edge can carry an interface face that clears d.
// At a loop edge e between the part's outer face A and a remaining part's
// outer face B, the solid is a wedge of angle W between A and B. An interface
// half-plane at angle θ from A (the part on A's side) has the outward normal
// n(θ) = -sin θ u0 - cos θ n_A (u0: into A, perpendicular to e; n_A: A's
// outer normal), so its clearance is g(θ) = sin θ (d·u0) + cos θ (d·n_A).
// If g stays below 2ε over the wedge (kept a tenth of W away from A and B,
// so tets there are not flat), no interface through e clears d, and no
// carving (or anything that keeps the outer surface) can free the part.
std::vector<Vec3> carve_directions(const TetMesh& tets, const std::vector<uint32_t>& tet_region,
                                   const std::vector<uint32_t>& region_label, const PartSet& set,
                                   uint32_t part, const std::vector<char>& in_r_part,
                                   const std::vector<uint32_t>& remaining, LazyScene& scene,
                                   const std::vector<Vec3>& sphere, const ExtractOptions& opt) {
  const uint32_t rp = set.parts[part].region;
  std::vector<char> in_r(region_label.size(), 0);
  for (const Part& q : set.parts)
    if (q.index < in_r_part.size() && in_r_part[q.index] && q.region < in_r.size()) in_r[q.region] = 1;
  struct Side {
    uint32_t third, tet;
    bool mine;
  };
  // Outer edges of the part's faces and of the remaining parts' faces, by
  // key; only those with both ends on both (a loop edge's), so the sort
  // below sees the loop and not the whole outer surface.
  std::vector<uint8_t> on(tets.positions.size(), 0);  // 1: on the part's outer faces, 2: on R's
  for (const BoundaryFace& bf : tets.boundary) {
    const uint32_t r = tet_region[bf.tet];
    const uint8_t bit = r == rp ? 1 : (r < in_r.size() && in_r[r]) ? 2 : 0;
    if (bit == 0) continue;
    for (int k = 0; k < 3; ++k) on[tets.tets[bf.tet][kTetFace[bf.local][k]]] |= bit;
  }
  std::vector<std::pair<std::pair<uint32_t, uint32_t>, Side>> half;
  for (const BoundaryFace& bf : tets.boundary) {
    const uint32_t r = tet_region[bf.tet];
    if (r != rp && !(r < in_r.size() && in_r[r])) continue;
    const auto& tt = tets.tets[bf.tet];
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = tt[kTetFace[bf.local][k]], b = tt[kTetFace[bf.local][(k + 1) % 3]];
      if (on[a] != 3 || on[b] != 3) continue;
      half.push_back({{std::min(a, b), std::max(a, b)}, {tt[kTetFace[bf.local][(k + 2) % 3]], bf.tet, r == rp}});
    }
  }
  std::sort(half.begin(), half.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  std::vector<std::pair<std::pair<uint32_t, uint32_t>, std::vector<Side>>> edges;
  for (size_t i = 0; i < half.size();) {
    size_t j = i;
    std::vector<Side> sides;
    while (j < half.size() && half[j].first == half[i].first) sides.push_back(half[j++].second);
    edges.emplace_back(half[i].first, std::move(sides));
    i = j;
  }
  struct Loop {
    Vec3 u0, n_a;   // unit: into A across e, A's outer normal
    double lo, hi;  // the wedge's usable angles
  };
  std::vector<Loop> loop;
  for (const auto& [key, sides] : edges) {
    if (sides.size() != 2 || sides[0].mine == sides[1].mine) continue;
    const Side& mine = sides[0].mine ? sides[0] : sides[1];
    const Side& theirs = sides[0].mine ? sides[1] : sides[0];
    const Vec3& a = tets.positions[key.first];
    Vec3 e = sub(tets.positions[key.second], a);
    if (!normalize(e)) continue;
    auto across = [&](uint32_t third) {  // unit, perpendicular to e, towards `third`
      Vec3 w = sub(tets.positions[third], a);
      w = sub(w, scale(e, dot(w, e)));
      return normalize(w) ? w : Vec3{0, 0, 0};
    };
    Loop l;
    l.u0 = across(mine.third);
    const Vec3 ub = across(theirs.third);
    // A's outer normal: perpendicular to e and u0, pointing away from the solid,
    // which lies on B's side of A's plane... unless the wedge is reflex.
    Vec3 n = cross(e, l.u0);
    // Orient n by the wedge: B's direction seen from A, taken the short way
    // round through the inside, is a rotation of u0 towards -n_A.
    const Vec3 tet_inside = [&] {
      const auto& tt = tets.tets[mine.tet];
      Vec3 c{0, 0, 0};
      for (uint32_t v : tt) c = add(c, scale(tets.positions[v], 0.25));
      return sub(c, a);
    }();
    if (dot(n, tet_inside) > 0) n = scale(n, -1);
    l.n_a = n;
    double w = std::atan2(dot(ub, scale(n, -1)), dot(ub, l.u0));
    if (w <= 0) w += 2 * 3.14159265358979323846;
    l.lo = 0.1 * w;
    l.hi = 0.9 * w;
    loop.push_back(l);
  }
  const Part& p = set.parts[part];
  const SharedNormals sn = shared_normals(set, part, in_r_part);
  if (sn.n2.empty() || !(sn.area > 0)) return {};
  Candidates cand;
  cand.add_dir(scale(sn.total, -1));
  for (const Vec3& d : sphere) cand.add_dir(d);
  // Each candidate against the loop and the shared faces: in parallel, then
  // read in order (-1: folds at the loop).
  std::vector<double> blocked_of(cand.dirs.size(), -1);
  tbb::parallel_for(size_t{0}, cand.dirs.size(), [&](size_t i) {
    const Vec3& d = cand.dirs[i];
    bool folds = false;
    for (const Loop& l : loop) {
      const double su = dot(d, l.u0), cn = dot(d, l.n_a);
      auto g = [&](double t) { return std::sin(t) * su + std::cos(t) * cn; };
      double best = std::max(g(l.lo), g(l.hi));
      for (double t = std::atan2(su, cn); t < l.hi + 7; t += 3.14159265358979323846)
        if (t > l.lo && t < l.hi) best = std::max(best, g(t));
      if (best < 2 * opt.min_clearance) {
        folds = true;
        break;
      }
    }
    if (!folds) blocked_of[i] = 1 - sn.passing_area(d, opt.min_clearance) / sn.area;
  });
  std::vector<std::pair<double, uint32_t>> ranked;  // (blocked fraction, candidate)
  for (uint32_t i = 0; i < cand.dirs.size(); ++i) {
    const double blocked = blocked_of[i];
    if (blocked > 0 && blocked <= opt.straighten_max_blocking) ranked.emplace_back(blocked, i);
  }
  std::stable_sort(ranked.begin(), ranked.end());
  // A carving only mends tet-scale locks: a direction along which the part's
  // bulk runs into another part (vertex hits on more than 2 % of its
  // vertices) is left out. At most twice the wanted number are tested.
  const double apart = std::cos(15.0 * 3.14159265358979323846 / 180);
  std::vector<Vec3> out;
  std::optional<SweepTester> tester;
  const size_t wanted = static_cast<size_t>(opt.straighten_directions);
  size_t tested = 0;
  for (const auto& [blocked, i] : ranked) {
    if (out.size() >= wanted || tested >= 2 * wanted) break;
    bool far = true;
    for (const Vec3& e : out) far = far && dot(cand.dirs[i], e) < apart;
    if (!far) continue;
    if (!remaining.empty()) {
      if (!tester) tester.emplace(set, part, remaining, scene.get(), scene.cache());
      ++tested;
      const auto limit = static_cast<size_t>(0.02 * static_cast<double>(p.mesh.positions.size()));
      const detail::SweepHits h = tester->vertex_hits(cand.dirs[i], limit);
      if (!h.error.empty() || h.forward_hits + h.backward_hits > limit) continue;
    }
    out.push_back(cand.dirs[i]);
  }
  return out;
}

// Carving (detail/carve.h): the material of part `part` under each tet of a
// part in place across a face that blocks d goes to that tet's part, cut
// exactly. The parts are rebuilt into `fresh` when something moved and every
// touched part is still a valid solid; the mesh is changed either way, and
// the caller restores it when the carving is not kept.
struct CarveOutcome {
  size_t moved_tets = 0;
  bool rebuilt = false;
  PartSet fresh;  // when rebuilt
};

// The carving's inputs along d: its options, and the locks as pairs of a
// part tet and the tet in place across a face of it that blocks d.
struct CarvePlan {
  detail::CarveOptions options;
  std::vector<char> touched;  // by region: the part's and the locks'
  std::vector<uint32_t> locking;
  std::vector<detail::CarveSource> sources;  // one per locking tet
  std::map<uint32_t, std::vector<detail::CarveSource>> mine_by_lock;  // part tets at each lock
};

CarvePlan plan_carving(const TetMesh& tets, const std::vector<uint32_t>& tet_region,
                       const std::vector<uint32_t>& region_label, const PartSet& set, uint32_t part,
                       const std::vector<char>& in_r_part, const Vec3& d, const ExtractOptions& opt) {
  CarvePlan cp;
  const uint32_t rp = set.parts[part].region;
  std::vector<char> in_r(region_label.size(), 0);  // by region
  for (const Part& q : set.parts)
    if (q.index < in_r_part.size() && in_r_part[q.index] && q.region < in_r.size()) in_r[q.region] = 1;
  const double target = 2 * opt.min_clearance;
  detail::CarveOptions& co = cp.options;
  co.sin_tilt = 3 * opt.min_clearance;
  co.snap_tolerance = opt.snap_rel_tol * bounding_box(set.positions).diagonal();
  co.feature_rel = opt.carve_min_feature_rel;
  co.feature_mm = opt.carve_min_feature_mm;
  co.sin_tilt = std::max(co.sin_tilt, opt.carve_sin_tilt);
  co.max_volume_mm3 = opt.carve_max_volume * set.parts[part].volume_mm3;
  co.max_new_tets = static_cast<size_t>(opt.carve_max_new_tets * static_cast<double>(tets.tets.size()));
  auto source_of = [&](uint32_t t) {
    detail::CarveSource src;
    for (int k = 0; k < 4; ++k) src.corners[k] = tets.positions[tets.tets[t][k]];
    src.region = tet_region[t];
    src.tet = t;  // a cut keeps the index for one of its pieces
    return src;
  };
  cp.touched.assign(region_label.size(), 0);
  cp.touched[rp] = 1;
  // From the part's shared faces (sorted as a scan of the tets would meet them).
  std::vector<std::pair<uint32_t, uint32_t>> pairs;
  for (const auto& [t, f] : shared_tet_faces(tets, set, part, in_r_part)) {
    const int32_t nb = tets.neighbors[t][f];
    if (nb < 0 || !in_r[tet_region[static_cast<size_t>(nb)]]) continue;
    if (tet_face_clearance(tets, t, f, d, -1.0) < target) pairs.emplace_back(t, static_cast<uint32_t>(nb));
  }
  for (const auto& pr : pairs) cp.locking.push_back(pr.second);
  std::sort(cp.locking.begin(), cp.locking.end());
  cp.locking.erase(std::unique(cp.locking.begin(), cp.locking.end()), cp.locking.end());
  for (uint32_t t : cp.locking) cp.sources.push_back(source_of(t));
  for (const detail::CarveSource& src : cp.sources) cp.touched[src.region] = 1;
  for (const auto& pr : pairs) cp.mine_by_lock[pr.second].push_back(source_of(pr.first));
  return cp;
}

Result<CarveOutcome> carve_part(TetMesh& tets, std::vector<uint32_t>& tet_region,
                                const std::vector<uint32_t>& region_label, const PartSet& set,
                                uint32_t part, const CarvePlan& cp, const Vec3& d, Context& ctx,
                                detail::CarveScratch& marks) {
  CarveOutcome out;
  const uint32_t rp = set.parts[part].region;
  const uint32_t scratch = static_cast<uint32_t>(region_label.size());
  if (cp.sources.empty()) return out;
  // The part's material under each locking tet goes to the lock's part...
  auto carved = detail::carve_under(tets, tet_region, rp, scratch, cp.sources, d, cp.options, ctx, &marks);
  if (!carved.ok()) return carved.error();
  if (carved->over_budget) return out;  // the caller restores the mesh
  out.moved_tets = carved->moved_tets;
  // ... unless that would take the part's outer surface (its outer face
  // faces away from d at the loop): then the lock's material above the
  // part's tets comes to the part instead.
  std::map<uint32_t, std::vector<detail::CarveSource>> reverse;  // by the lock's region
  for (uint32_t k : carved->skipped) {
    const auto& list = cp.mine_by_lock.at(cp.locking[k]);
    auto& into = reverse[cp.sources[k].region];
    into.insert(into.end(), list.begin(), list.end());
  }
  for (auto& [q, srcs] : reverse) {
    auto back = detail::carve_under(tets, tet_region, q, scratch, srcs, scale(d, -1), cp.options, ctx, &marks);
    if (!back.ok()) return back.error();
    out.moved_tets += back->moved_tets;
  }
  if (out.moved_tets == 0) return out;
  auto fresh = detail::rebuild_parts(tets, tet_region, region_label, ctx);
  if (!fresh.ok()) return fresh.error();
  if (fresh->parts.size() != set.parts.size()) return out;
  VerifyOptions vo;
  vo.self_intersections = false;
  std::vector<uint32_t> to_check;
  for (const Part& q : fresh->parts)
    if (cp.touched[q.region]) to_check.push_back(q.index);
  std::vector<char> valid(to_check.size(), 0);
  tbb::parallel_for(size_t{0}, to_check.size(), [&](size_t i) {
    valid[i] = valid_solid(check_part(fresh->parts[to_check[i]], vo));
  });
  if (std::find(valid.begin(), valid.end(), 0) != valid.end()) return out;
  out.fresh = std::move(*fresh);
  out.rebuilt = true;
  return out;
}

Status check_options(const ExtractOptions& o) {
  auto bad = [](const std::string& what) { return make_error(ErrorCode::kInvalidOption, what); };
  if (o.direction_samples < 0 || o.direction_samples > 100000)
    return bad("direction_samples must be in [0, 100000]");
  // Sliding contact (clearance 0) is not accepted: the collision test counts
  // a ray grazing along a shared face as a hit.
  if (!(o.min_clearance > 0 && o.min_clearance < 1)) return bad("min_clearance must be in (0, 1)");
  if (o.max_global_tests < 1) return bad("max_global_tests must be >= 1");
  if (o.straighten_directions < 1) return bad("straighten_directions must be >= 1");
  if (!(o.surround_min_convexity >= 0 && o.surround_min_convexity <= 1))
    return bad("surround_min_convexity must be in [0, 1]");
  if (o.max_splits < 0) return bad("max_splits must be >= 0");
  if (!(o.min_piece_volume_mm3 >= 0) || !std::isfinite(o.min_piece_volume_mm3))
    return bad("min_piece_volume_mm3 must be >= 0");
  if (!(o.min_piece_fraction >= 0 && o.min_piece_fraction < 0.5))
    return bad("min_piece_fraction must be in [0, 0.5)");
  if (!(o.min_piece_thickness_mm >= 0) || !std::isfinite(o.min_piece_thickness_mm))
    return bad("min_piece_thickness_mm must be >= 0");
  if (o.plane_trials < 1) return bad("plane_trials must be >= 1");
  if (!(o.snap_rel_tol >= 0 && o.snap_rel_tol < 1e-3)) return bad("snap_rel_tol must be in [0, 1e-3)");
  if (!(o.min_feature_rel >= 0 && o.min_feature_rel < 0.5))
    return bad("min_feature_rel must be in [0, 0.5)");
  if (!(o.min_feature_mm >= 0) || !std::isfinite(o.min_feature_mm))
    return bad("min_feature_mm must be >= 0");
  if (!(o.carve_min_feature_rel >= 0 && o.carve_min_feature_rel < 0.5))
    return bad("carve_min_feature_rel must be in [0, 0.5)");
  if (!(o.carve_min_feature_mm >= 0) || !std::isfinite(o.carve_min_feature_mm))
    return bad("carve_min_feature_mm must be >= 0");
  if (!(o.carve_sin_tilt >= 0 && o.carve_sin_tilt < 1)) return bad("carve_sin_tilt must be in [0, 1)");
  if (!(o.peel_max_violating >= 0 && o.peel_max_violating <= 1))
    return bad("peel_max_violating must be in [0, 1]");
  if (!(o.peel_max_tets >= 0 && o.peel_max_tets <= 1)) return bad("peel_max_tets must be in [0, 1]");
  if (o.peel_max_rounds < 0) return bad("peel_max_rounds must be >= 0");
  if (!(o.carve_max_volume > 0 && o.carve_max_volume <= 1))
    return bad("carve_max_volume must be in (0, 1]");
  if (!(o.carve_max_new_tets > 0 && o.carve_max_new_tets <= 10))
    return bad("carve_max_new_tets must be in (0, 10]");
  return {};
}

}  // namespace

namespace {
ExtractabilityCheck check_extractable_with(const PartSet& set, uint32_t part, const Vec3& direction,
                                           const std::vector<uint32_t>& remaining_in,
                                           detail::PartFacesCache* cache);
}  // namespace

ExtractabilityCheck check_extractable(const PartSet& set, uint32_t part, const Vec3& direction,
                                      const std::vector<uint32_t>& remaining_in) {
  return check_extractable_with(set, part, direction, remaining_in, nullptr);
}

namespace {
// check_extractable, taking the parts' faces from `cache` (nullptr: its own).
ExtractabilityCheck check_extractable_with(const PartSet& set, uint32_t part, const Vec3& direction,
                                           const std::vector<uint32_t>& remaining_in,
                                           detail::PartFacesCache* cache) {
  ExtractabilityCheck out;
  if (part >= set.parts.size()) {
    out.message = "part " + std::to_string(part) + " out of range (" +
                  std::to_string(set.parts.size()) + " parts)";
    return out;
  }
  Vec3 d = direction;
  if (!normalize(d)) {
    out.message = "direction " + fmt(direction) + " has no length";
    return out;
  }
  std::vector<uint32_t> remaining = remaining_in;
  std::sort(remaining.begin(), remaining.end());
  remaining.erase(std::unique(remaining.begin(), remaining.end()), remaining.end());
  std::vector<char> in_r(set.parts.size(), 0);
  for (uint32_t r : remaining) {
    if (r >= set.parts.size() || r == part) {
      out.message = "remaining part " + std::to_string(r) +
                    (r == part ? " is the part itself" : " out of range");
      return out;
    }
    in_r[r] = 1;
  }
  // Shared faces must separate, recomputed here from the part's faces.
  const Part& p = set.parts[part];
  for (size_t f = 0; f < p.mesh.triangles.size(); ++f) {
    const int32_t nb = p.face_neighbor[f];
    if (nb < 0 || static_cast<size_t>(nb) >= in_r.size() || !in_r[static_cast<size_t>(nb)]) continue;
    const Tri& t = p.mesh.triangles[f];
    Vec3 n = cross(sub(set.positions[p.global_vertex[t[1]]], set.positions[p.global_vertex[t[0]]]),
                   sub(set.positions[p.global_vertex[t[2]]], set.positions[p.global_vertex[t[0]]]));
    ++out.shared_faces;
    if (!normalize(n)) continue;
    const double c = -dot(d, n);
    if (c < out.min_clearance) {
      out.min_clearance = c;
      if (c <= 0 && out.message.empty()) {
        out.message = "face " + std::to_string(f) + " shared with part " + std::to_string(nb) +
                      " does not separate: -d·n = " + std::to_string(c);
      }
    }
  }
  SweepTester tester(set, part, remaining, std::make_shared<const PartScene>(set, remaining, cache),
                     cache);
  detail::SweepHits h = tester.test(d, false);
  out.forward_rays = h.forward_rays;
  out.backward_rays = h.backward_rays;
  out.edge_pairs = h.edge_pairs;
  out.forward_hits = h.forward_hits;
  out.backward_hits = h.backward_hits;
  out.edge_hits = h.edge_hits;
  out.degenerate_faces = h.degenerate_faces;
  if (!h.error.empty()) {
    out.message = h.error;
  } else if (out.message.empty() && h.collides()) {
    out.message = std::to_string(h.forward_hits) + " vertex, " + std::to_string(h.backward_hits) +
                  " reverse-vertex and " + std::to_string(h.edge_hits) + " edge collisions; first: " +
                  h.first;
  }
  return out;
}
}  // namespace

Result<ExtractionPlan> refine_extraction(TetMesh& tets, std::vector<uint32_t>& tet_region,
                                         std::vector<uint32_t>& region_label, PartSet& set,
                                         const ExtractOptions& opt, Context& ctx) {
  const auto t_start = std::chrono::steady_clock::now();
  if (Status s = check_options(opt); !s) return s.error();
  if (set.positions.size() != tets.positions.size()) {
    return make_error(ErrorCode::kInvalidOption,
                      "part set has " + std::to_string(set.positions.size()) +
                          " positions, tet mesh " + std::to_string(tets.positions.size()));
  }
  if (tet_region.size() != tets.tets.size()) {
    return make_error(ErrorCode::kInvalidOption, "tet_region has " +
                                                     std::to_string(tet_region.size()) +
                                                     " entries for " +
                                                     std::to_string(tets.tets.size()) + " tets");
  }
  for (const Part& p : set.parts) {
    if (p.region >= region_label.size()) {
      return make_error(ErrorCode::kInvalidOption, "part " + std::to_string(p.index) +
                                                       " has region " + std::to_string(p.region) +
                                                       " without a label");
    }
  }
  // The part set carries the geometry (a smoothing stage moves its vertices).
  tets.positions = set.positions;

  ExtractionPlan plan;
  // Seconds per step, for the report: the clock runs from here to the next lap.
  auto lap_start = std::chrono::steady_clock::now();
  auto lap = [&lap_start](double& into) {
    const auto now = std::chrono::steady_clock::now();
    into += std::chrono::duration<double>(now - lap_start).count();
    lap_start = now;
  };
  const std::vector<Vec3> sphere = fibonacci_sphere(opt.direction_samples);
  detail::PartFacesCache part_faces;  // the parts' collision faces, rebuilt only where a part changed
  std::vector<uint32_t> saved_region;  // a carving attempt's undo (the mesh's: a journal)
  std::vector<char> gone(set.parts.size(), 0);
  std::vector<std::string> failure(set.parts.size());
  plan.parts.assign(set.parts.size(), {});
  int splits_left = opt.max_splits;
  // A failed peel is retried only after the part or a neighbour changed.
  uint64_t version = 1;
  std::vector<uint64_t> changed_at(set.parts.size(), 1), peel_failed_at(set.parts.size(), 0);
  std::vector<uint64_t> straighten_failed_at(set.parts.size(), 0);
  std::vector<uint64_t> carve_failed_at(set.parts.size(), 0);
  detail::CarveScratch carve_marks;  // the carvings' marks, sized for the mesh once
  // Vertex stars for straightening: they depend on the tets and the outer
  // faces only, which only carving and splits change (straightening moves
  // vertices, peeling relabels tets), so the stars found serve until then.
  uint64_t topology = 0, stars_topology = 0;
  std::optional<detail::VertexStars> stars;
  auto touch_neighbors = [&](uint32_t q) {
    ++version;
    changed_at[q] = version;
    for (const Interface& in : set.interfaces) {
      if (in.a == q) changed_at[in.b] = version;
      if (in.b == q) changed_at[in.a] = version;
    }
  };
  // After a local fix (peel, straighten) of part p: a fresh direction search
  // against the other parts in place; a verified direction is recorded.
  auto search_again = [&](uint32_t p, const std::vector<uint32_t>& remaining) {
    std::vector<uint32_t> others;
    for (uint32_t r : remaining)
      if (r != p) others.push_back(r);
    LazyScene scene(set, remaining, &part_faces);
    Search s = search_direction(set, p, others, scene, sphere, opt);
    plan.directions_tested += s.directions;
    plan.collision_tests += s.collision_tests;
    if (s.found) {
      plan.parts[p].direction = s.direction;
      plan.parts[p].clearance = s.clearance;
    }
    return s.found;
  };
  // Part p leaves next: its place in the order, and its neighbours may move now.
  auto take_off = [&](uint32_t p) {
    plan.parts[p].order = static_cast<int32_t>(plan.extraction_order.size());
    plan.extraction_order.push_back(p);
    gone[p] = 1;
    touch_neighbors(p);
  };

  for (;;) {
    if (Status s = ctx.check(); !s) return s.error();
    std::vector<uint32_t> remaining;
    for (uint32_t i = 0; i < set.parts.size(); ++i)
      if (!gone[i]) remaining.push_back(i);
    ctx.progress("extract", 1.0 - static_cast<double>(remaining.size()) /
                                      static_cast<double>(std::max<size_t>(set.parts.size(), 1)));
    if (remaining.empty()) break;

    // Processing sequence (§3.4): outermost first, the largest of a cycle.
    detail::SurroundGraph graph = detail::build_surround_graph(set, opt.surround_min_convexity);
    std::vector<double> volume(set.parts.size());
    for (const Part& p : set.parts) volume[p.index] = p.volume_mm3;
    std::vector<char> active(set.parts.size());
    for (size_t i = 0; i < active.size(); ++i) active[i] = gone[i] ? 0 : 1;
    detail::SurroundOrder order = detail::surround_order(set.parts.size(), graph.edges, volume, active);
    if (!order.cycle_breaks.empty() && order.cycle_breaks[0] == order.order[0] &&
        std::find(plan.cycle_breaks.begin(), plan.cycle_breaks.end(), order.order[0]) ==
            plan.cycle_breaks.end())
      plan.cycle_breaks.push_back(order.order[0]);

    // Any part that can leave now is taken: removing a part only removes
    // obstacles, so taking one never blocks another. The graph order is the
    // preference; a part is split only when none can leave.
    LazyScene scene(set, remaining, &part_faces);
    std::vector<Search> searches;
    int64_t taken = -1;
    for (uint32_t p : order.order) {
      if (Status s = ctx.check(); !s) return s.error();
      std::vector<uint32_t> others;
      for (uint32_t r : remaining)
        if (r != p) others.push_back(r);
      Search s = search_direction(set, p, others, scene, sphere, opt);
      plan.directions_tested += s.directions;
      plan.collision_tests += s.collision_tests;
      if (s.found) {
        taken = p;
        PartExtraction& pe = plan.parts[p];
        pe.direction = s.direction;
        pe.clearance = s.clearance;
        break;
      }
      searches.push_back(std::move(s));
    }
    lap(plan.step_seconds.search);
    if (taken >= 0) {
      take_off(static_cast<uint32_t>(taken));
      continue;
    }

    // Nothing can leave. Tet-scale interlocks first: peel, outermost first.
    if (opt.peel) {
      std::vector<char> in_r_all(set.parts.size(), 0);
      for (uint32_t r : remaining) in_r_all[r] = 1;
      for (size_t k = 0; k < order.order.size() && taken < 0; ++k) {
        const uint32_t p = order.order[k];
        if (peel_failed_at[p] >= changed_at[p]) continue;  // nothing new since it failed
        std::vector<char> in_r_p = in_r_all;
        in_r_p[p] = 0;
        const PeelTarget target = peel_target(set, p, in_r_p, sphere, opt);
        if (target.blocking_fraction > opt.peel_max_violating || target.blocking_fraction <= 0)
          continue;
        const std::vector<uint32_t> saved = tet_region;
        auto peeled = peel_part(tets, tet_region, region_label, set, p, in_r_p, target.direction,
                                opt, ctx);
        if (!peeled.ok()) return peeled.error();
        if (peeled->rebuilt && search_again(p, remaining)) {
          taken = p;
          ++plan.peeled_parts;
          plan.peeled_tets += peeled->moved;
          break;
        }
        peel_failed_at[p] = version;
        tet_region = saved;  // no use: the partition goes back as it was
        if (peeled->rebuilt) {
          auto back = detail::rebuild_parts(tets, tet_region, region_label, ctx);
          if (!back.ok()) return back.error();
          set = std::move(*back);
        }
      }
      lap(plan.step_seconds.peel);
      if (taken >= 0) {
        take_off(static_cast<uint32_t>(taken));
        continue;
      }
    }

    // Tet-scale overhangs left by smoothing: straighten, outermost first.
    if (opt.straighten) {
      std::vector<char> in_r_all(set.parts.size(), 0);
      for (uint32_t r : remaining) in_r_all[r] = 1;
      for (size_t k = 0; k < order.order.size() && taken < 0; ++k) {
        const uint32_t p = order.order[k];
        if (straighten_failed_at[p] >= changed_at[p]) continue;
        straighten_failed_at[p] = version;
        std::vector<char> in_r_p = in_r_all;
        in_r_p[p] = 0;
        const PeelTarget target = peel_target(set, p, in_r_p, sphere, opt);
        if (target.blocking_fraction > opt.straighten_max_blocking || target.blocking_fraction <= 0)
          continue;
        const std::vector<Vec3> saved = tets.positions;
        // The direction that blocks the least area may run along the loop's
        // edges, where no face can clear it: the runners-up are tried too.
        if (!stars || stars_topology != topology) {
          if (!stars) stars.emplace();
          stars->reset(tets);
        }
        stars_topology = topology;
        StraightenResult st =
            straighten_part(tets, tet_region, *stars, set, p, in_r_p, target.direction, opt);
        for (const Vec3& alt : target.runners_up) {
          if (st.blocking_after == 0) break;
          std::vector<Vec3> kept = tets.positions;
          tets.positions = saved;
          StraightenResult other = straighten_part(tets, tet_region, *stars, set, p, in_r_p, alt, opt);
          if (other.blocking_after < st.blocking_after) {
            st = other;
          } else {
            tets.positions = std::move(kept);
          }
        }
        if (st.moved_vertices == 0) continue;
        if (Status u = update_positions(set, tets.positions); !u) return u.error();
        if (search_again(p, remaining)) {
          taken = p;
          ++plan.straightened_parts;
          plan.straightened_vertices += st.moved_vertices;
          break;
        }
        tets.positions = saved;  // no use: the geometry goes back
        if (Status u = update_positions(set, tets.positions); !u) return u.error();
      }
      lap(plan.step_seconds.straighten);
      if (taken >= 0) {
        take_off(static_cast<uint32_t>(taken));
        continue;
      }
    }

    // Tet-scale locks left: carve the material under the locking tets out of
    // the part (exact cuts), outermost first.
    if (opt.carve) {
      std::vector<char> in_r_all(set.parts.size(), 0);
      for (uint32_t r : remaining) in_r_all[r] = 1;
      for (size_t k = 0; k < order.order.size() && taken < 0; ++k) {
        const uint32_t p = order.order[k];
        if (carve_failed_at[p] >= changed_at[p]) continue;
        carve_failed_at[p] = version;
        std::vector<char> in_r_p = in_r_all;
        in_r_p[p] = 0;
        std::vector<uint32_t> others;
        for (uint32_t r : remaining)
          if (r != p) others.push_back(r);
        LazyScene others_scene(set, remaining, &part_faces);
        const std::vector<Vec3> dirs = carve_directions(tets, tet_region, region_label, set, p, in_r_p,
                                                        others, others_scene, sphere, opt);
        // Cheapest first: the carvings that would clip the fewest tets.
        std::vector<CarvePlan> plans;
        std::vector<std::pair<size_t, size_t>> by_reach;  // (reach, index in dirs)
        for (size_t i = 0; i < dirs.size(); ++i) {
          plans.push_back(plan_carving(tets, tet_region, region_label, set, p, in_r_p, dirs[i], opt));
          by_reach.emplace_back(detail::carve_reach(tets, tet_region, set.parts[p].region,
                                                    plans.back().sources, dirs[i], plans.back().options,
                                                    &carve_marks.seen),
                                i);
        }
        std::stable_sort(by_reach.begin(), by_reach.end());
        for (const auto& [reach, i] : by_reach) {
          const Vec3& d = dirs[i];
          if (Status s = ctx.check(); !s) return s.error();
          ++topology;  // the cuts change it, and so does the undo
          detail::MeshJournal& journal = carve_marks.cut.journal;
          journal.begin(tets);  // the cuts log what they overwrite
          saved_region = tet_region;  // into the buffer of the attempt before
          auto carved = carve_part(tets, tet_region, region_label, set, p, plans[i], d, ctx, carve_marks);
          if (!carved.ok()) return carved.error();
          if (carved->rebuilt) {
            std::swap(set, carved->fresh);  // the old parts wait in the outcome
            if (search_again(p, remaining)) {
              journal.end();
              taken = p;
              ++plan.carved_parts;
              plan.carved_tets += carved->moved_tets;
              break;
            }
            std::swap(set, carved->fresh);
          }
          journal.restore(tets);  // back; the buffers stay for the next attempt
          std::swap(tet_region, saved_region);
        }
      }
      lap(plan.step_seconds.carve);
      if (taken >= 0) {
        take_off(static_cast<uint32_t>(taken));
        continue;
      }
    }

    // Still nothing can leave: bi-split, outermost first.
    bool split_done = false;
    std::vector<std::string> why(order.order.size());
    std::vector<char> in_r(set.parts.size(), 0);
    for (uint32_t r : remaining) in_r[r] = 1;
    for (size_t k = 0; k < order.order.size() && splits_left > 0; ++k) {
      const uint32_t p = order.order[k];
      std::vector<char> in_r_p = in_r;
      in_r_p[p] = 0;
      ++topology;
      auto attempt = split_part(tets, tet_region, region_label, set, p, in_r_p, searches[k].best,
                                sphere, opt, ctx);
      if (!attempt.ok()) return attempt.error();
      if (!attempt->done) {
        why[k] = attempt->reason;
        continue;
      }
      --splits_left;
      plan.splits.push_back(std::move(attempt->record));
      split_done = true;
      break;
    }
    lap(plan.step_seconds.split);
    if (split_done) {
      // New pieces are appended; earlier part indices are unchanged.
      gone.resize(set.parts.size(), 0);
      failure.resize(set.parts.size());
      plan.parts.resize(set.parts.size());
      changed_at.resize(set.parts.size(), version);
      peel_failed_at.resize(set.parts.size(), 0);
      straighten_failed_at.resize(set.parts.size(), 0);
      carve_failed_at.resize(set.parts.size(), 0);
      for (uint32_t piece : plan.splits.back().pieces) touch_neighbors(piece);
      continue;
    }
    // Give up on the outermost part: it goes with its best direction, unverified.
    const uint32_t p = order.order[0];
    std::string reason = searches[0].reason;
    if (splits_left <= 0) reason += "; max_splits (" + std::to_string(opt.max_splits) + ") reached";
    else if (!why[0].empty()) reason += "; split: " + why[0];
    failure[p] = reason;
    plan.unextractable.push_back(p);
    plan.parts[p].direction = searches[0].best;
    plan.parts[p].clearance = searches[0].best_clearance;
    take_off(p);
  }

  // Verification: each part against the parts after it, by the standalone
  // test on the final meshes (later splits refined some of them).
  lap_start = std::chrono::steady_clock::now();
  const auto& order = plan.extraction_order;
  size_t verified = 0;
  std::string first_problem;
  // The parts' checks are independent of each other: in parallel, then read in order.
  if (Status s = ctx.check(); !s) return s.error();
  std::vector<ExtractabilityCheck> checks(order.size());
  part_faces.prepare(set, order);
  const size_t reused_before = part_faces.reused_verdicts();
  tbb::parallel_for(size_t{0}, order.size(), [&](size_t k) {
    std::vector<uint32_t> after(order.begin() + static_cast<std::ptrdiff_t>(k) + 1, order.end());
    checks[k] = check_extractable_with(set, order[k], plan.parts[order[k]].direction, after, &part_faces);
  });
  for (size_t k = 0; k < order.size(); ++k) {
    if (Status s = ctx.check(); !s) return s.error();
    const uint32_t p = order[k];
    std::vector<uint32_t> after(order.begin() + static_cast<std::ptrdiff_t>(k) + 1, order.end());
    PartExtraction& pe = plan.parts[p];
    ExtractabilityCheck chk = std::move(checks[k]);
    if (!chk.ok() && failure[p].empty()) {
      // A later split refined the meshes: search again on the final ones.
      LazyScene scene(set, after, &part_faces);
      Search s = search_direction(set, p, after, scene, sphere, opt);
      if (s.found) {
        ExtractabilityCheck again = check_extractable_with(set, p, s.direction, after, &part_faces);
        if (again.ok()) pe.direction = s.direction, pe.clearance = s.clearance, chk = again;
      }
    }
    pe.verified = chk.ok() && failure[p].empty() && chk.min_clearance >= opt.min_clearance;
    if (pe.verified) {
      ++verified;
    } else {
      pe.problem = !failure[p].empty() ? failure[p]
                   : !chk.ok()         ? chk.message
                                       : "clearance " + std::to_string(chk.min_clearance) +
                                             " below min_clearance";
      if (failure[p].empty()) plan.unextractable.push_back(p);
      if (first_problem.empty()) first_problem = "part " + std::to_string(p) + ": " + pe.problem;
    }
  }
  plan.reused_checks = part_faces.reused_verdicts() - reused_before;
  std::sort(plan.unextractable.begin(), plan.unextractable.end());
  plan.assembly_order.assign(order.rbegin(), order.rend());
  detail::SurroundGraph final_graph = detail::build_surround_graph(set, opt.surround_min_convexity);
  for (const auto& e : final_graph.edges) plan.surround.push_back({e.outer, e.inner, e.convexity});
  plan.verified = verified == order.size() && order.size() == set.parts.size();
  plan.message = std::to_string(verified) + " of " + std::to_string(set.parts.size()) +
                 " parts verified extractable in order after " + std::to_string(plan.splits.size()) +
                 " splits";
  if (!plan.verified) {
    plan.message += "; unextractable:";
    for (uint32_t p : plan.unextractable) plan.message += " " + std::to_string(p);
    plan.message += " (" + first_problem + ")";
    ctx.warn("extraction: " + plan.message);
  }
  ctx.progress("extract", 1.0);
  lap(plan.step_seconds.verify);
  plan.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return plan;
}

std::vector<TriMesh> exploded_view(const PartSet& set, const ExtractionPlan& plan, double factor) {
  std::vector<TriMesh> out;
  out.reserve(set.parts.size());
  const double diag = bounding_box(set.positions).diagonal();
  const double n = static_cast<double>(std::max<size_t>(set.parts.size(), 1));
  for (const Part& p : set.parts) {
    TriMesh m = p.mesh;
    if (p.index < plan.parts.size() && plan.parts[p.index].order >= 0) {
      const PartExtraction& pe = plan.parts[p.index];
      const Vec3 shift = scale(pe.direction, factor * diag * (1 - pe.order / n));
      for (Vec3& x : m.positions) x = add(x, shift);
    }
    out.push_back(std::move(m));
  }
  return out;
}

}  // namespace volseg
