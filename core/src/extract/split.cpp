#include "extract/internal.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <sstream>

#include <tbb/parallel_for.h>

#include "detail/rebuild_parts.h"
#include "extract/piece_walls.h"
#include "extract/split_planes.h"
#include "tet_edit/plane_cut.h"

namespace volseg::extract {

// The surface a plane leaves in wedges thinner than `wall` (an estimate
// from the signed distances `side` of the corners, no cut): where the
// plane crosses a surface face at the angle a from it, the piece on the
// acute side is thinner than `wall` over a strip wall / tan a wide along
// the face (at most 20 walls, a plane nearly in the face), so the strip's
// area is the crossing's length times that width.
double thin_wedge_area(const std::array<Vec3, 3>& corner, const double* side, const Vec3& plane_normal,
                       double wall) {
  Vec3 cross_pts[2];
  int n = 0;
  for (int k = 0; k < 3 && n < 2; ++k) {
    const double a = side[k], b = side[(k + 1) % 3];
    if ((a < 0 && b > 0) || (a > 0 && b < 0)) {
      const double t = a / (a - b);
      cross_pts[n++] = add(corner[k], scale(sub(corner[(k + 1) % 3], corner[k]), t));
    } else if (a == 0 && b != 0) {
      cross_pts[n++] = corner[k];
    }
  }
  if (n < 2) return 0;
  Vec3 fn = cross(sub(corner[1], corner[0]), sub(corner[2], corner[0]));
  if (!normalize(fn)) return 0;
  const double c = std::min(1.0, std::fabs(dot(fn, plane_normal)));  // cos of the angle to the face
  const double sin_a = std::sqrt(std::max(0.0, 1 - c * c));
  const double width = sin_a * 20 > c ? wall * c / sin_a : 20 * wall;
  return norm(sub(cross_pts[1], cross_pts[0])) * width;
}

namespace {

// Which pieces of a cut become parts: components too small or too thin are
// merged into the neighbouring piece they share most faces with (all pieces
// carry the split part's label, so a merge never mixes labels).
struct Grouping {
  std::vector<uint32_t> group;  // per piece: the piece it was merged into (a root)
  std::vector<uint32_t> roots;  // surviving pieces, largest first
  uint32_t merged = 0;
  double largest_mm3 = 0;  // the largest surviving piece's volume
};

Grouping group_pieces(const tet_edit::Pieces& pcs, double part_volume, const ExtractOptions& opt) {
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
  if (!g.roots.empty()) g.largest_mm3 = vol[g.roots[0]];
  return g;
}

constexpr uint32_t kOutside = 0xFFFFFFFFu;

// One plane on the scratch copy: the pieces it leaves (after merging small
// ones), whether each is a valid solid, and how well each could leave.
struct Evaluation {
  bool usable = false, pinched = false;
  size_t passing = 0;
  double worst = -3;
  double largest = 1;  // the largest piece's share of the part's volume
  double thin_fraction = 0;  // of the part's surface, in wedges thinner than min_piece_thickness_mm (estimate)
  // From the cut (evaluate, when split_clean_tries > 0): pieces with a wall
  // below min_piece_thickness_mm at the cut, the thinnest, and the share of
  // the pieces' samples below it at the cut (piece_walls.h).
  uint32_t thin_pieces = 0;
  double thinnest_mm = std::numeric_limits<double>::infinity();
  double thin_share = 0;
  std::string reason;
};

std::string too_few_pieces(const tet_edit::Pieces& pcs, const Grouping& grp) {
  return std::to_string(pcs.pieces.size()) + " pieces, " +
         (grp.roots.empty() ? std::string("some too small") : std::string("one after merging"));
}

// The split part's tets as a mesh of their own, on which the trial planes are
// tried. It remembers, per boundary face, the part across it
// (BoundaryFace::input_face; cut_region splits these records with the faces).
class TrialMesh {
 public:
  TrialMesh(const TetMesh& tets, const std::vector<uint32_t>& tet_region,
            const std::vector<uint32_t>& region_label, const PartSet& set, uint32_t part,
            const std::vector<char>& in_r, const std::vector<Vec3>& sphere, const tet_edit::FeatureSize& tol,
            const ExtractOptions& opt);
  const std::string& problem() const { return problem_; }  // non-empty: no plane can be tried
  Result<Evaluation> evaluate(const Plane& plane, Context& trial_ctx) const;
  Evaluation estimate(const Plane& plane, bool& exact) const;

 private:
  void score(Evaluation& ev, const Grouping& grp, const std::vector<std::vector<Vec3>>& normals,
             const std::vector<Vec3>& sums) const;
  void add_plane_faces(const tet_edit::PiecesAcross& pa, const Grouping& grp, const Plane& plane,
                       std::vector<std::vector<Vec3>>& normals, std::vector<Vec3>& sums) const;

  const std::vector<char>& in_r_;
  const std::vector<Vec3>& sphere_;
  const tet_edit::FeatureSize& tol_;
  const ExtractOptions& opt_;
  double part_volume_;
  TetMesh scratch_;
  std::vector<uint32_t> scratch_region_;
  std::vector<double> scratch_volume_;  // once, for every plane's estimate
  double surface_area_ = 0;              // the part's whole surface, outer and shared
  std::string problem_;
};

TrialMesh::TrialMesh(const TetMesh& tets, const std::vector<uint32_t>& tet_region,
                     const std::vector<uint32_t>& region_label, const PartSet& set, uint32_t part,
                     const std::vector<char>& in_r, const std::vector<Vec3>& sphere,
                     const tet_edit::FeatureSize& tol, const ExtractOptions& opt)
    : in_r_(in_r), sphere_(sphere), tol_(tol), opt_(opt), part_volume_(set.parts[part].volume_mm3) {
  std::vector<uint32_t> part_of_region(region_label.size(), kOutside);
  for (const Part& q : set.parts) part_of_region[q.region] = q.index;
  std::vector<uint32_t> origin;
  scratch_ = tet_edit::region_submesh(tets, tet_region, set.parts[part].region, &origin);
  scratch_region_.assign(scratch_.tets.size(), 0);
  scratch_volume_.resize(scratch_.tets.size());
  for (uint32_t i = 0; i < scratch_.tets.size(); ++i) {
    scratch_volume_[i] = tet_volume(scratch_, i);
    if (!(scratch_volume_[i] > 0)) {
      problem_ = "tet " + std::to_string(origin[i]) + " of the part is inverted; it cannot be cut";
      return;
    }
  }
  for (uint32_t i = 0; i < scratch_.tets.size(); ++i)
    for (int f = 0; f < 4; ++f) {
      if (scratch_.neighbors[i][f] != -1) continue;
      const int32_t nb = tets.neighbors[origin[i]][f];
      const uint32_t across =
          nb < 0 ? kOutside : part_of_region[tet_region[static_cast<size_t>(nb)]];
      scratch_.boundary.push_back({i, static_cast<uint8_t>(f), across, 0});
      const auto& tt = scratch_.tets[i];
      const Vec3& v0 = scratch_.positions[tt[kTetFace[f][0]]];
      surface_area_ += 0.5 * norm(cross(sub(scratch_.positions[tt[kTetFace[f][1]]], v0),
                                        sub(scratch_.positions[tt[kTetFace[f][2]]], v0)));
    }
}

// A usable plane's score: how many of its pieces can leave their shared
// faces locally, and the worst of their best clearances.
void TrialMesh::score(Evaluation& ev, const Grouping& grp, const std::vector<std::vector<Vec3>>& normals,
                      const std::vector<Vec3>& sums) const {
  ev.usable = true;
  ev.worst = 2;
  ev.largest = part_volume_ > 0 ? grp.largest_mm3 / part_volume_ : 1;
  for (uint32_t root : grp.roots) {
    const double c = best_local_clearance(normals[root], sums[root], sphere_);
    ev.passing += c >= opt_.min_clearance ? 1 : 0;
    ev.worst = std::min(ev.worst, c);
  }
}

// The plane cut on a copy of the scratch mesh, its pieces rebuilt and checked.
Result<Evaluation> TrialMesh::evaluate(const Plane& plane, Context& trial_ctx) const {
  Evaluation ev;
  TetMesh tm;  // a copy with room for the cut's new tets (a copy has none, and the cut would copy it again)
  tm.positions.reserve(scratch_.positions.size() + scratch_.positions.size() / 4);
  tm.tets.reserve(scratch_.tets.size() + scratch_.tets.size() / 4);
  tm.neighbors.reserve(scratch_.tets.size() + scratch_.tets.size() / 4);
  tm.boundary.reserve(scratch_.boundary.size() + scratch_.boundary.size() / 4);
  tm = scratch_;
  std::vector<uint32_t> tr(tm.tets.size(), 0);
  auto cut = tet_edit::cut_region(tm, tr, 0, plane, tol_, trial_ctx);
  if (!cut.ok()) return cut.error();
  tet_edit::Pieces pcs = tet_edit::pieces_by_side(tm, tr, 0, cut->side);
  Grouping grp = group_pieces(pcs, part_volume_, opt_);
  if (grp.roots.size() < 2) {
    ev.reason = too_few_pieces(pcs, grp);
    return ev;
  }
  // A plane through vertices of the part's surface can pinch a piece at a
  // vertex or an edge: check each piece as a part of its own.
  std::vector<uint32_t> piece_region(tm.tets.size());
  for (uint32_t t = 0; t < tm.tets.size(); ++t) piece_region[t] = grp.group[pcs.piece_of_tet[t]];
  std::vector<uint32_t> labels(pcs.pieces.size(), 0);
  auto solids = detail::rebuild_parts(tm, piece_region, labels, trial_ctx);
  if (!solids.ok()) return solids.error();
  // Side by side; the first piece that is not a valid solid, in order, says why.
  VerifyOptions vo;
  vo.self_intersections = false;
  std::vector<PartCheck> checks(solids->parts.size());
  tbb::parallel_for(size_t{0}, checks.size(), [&](size_t i) { checks[i] = check_part(solids->parts[i], vo); });
  for (const PartCheck& pc : checks) {
    if (!valid_solid(pc)) {
      ev.pinched = true;
      ev.reason = "a piece is not a valid solid (" + pc.message + ")";
      return ev;
    }
  }
  if (opt_.split_clean_tries > 0) {
    mark_shared_faces(*solids);  // solids is not used after this
    auto walls = measure_cut_walls(*solids, plane, opt_.min_piece_thickness_mm, trial_ctx);
    if (!walls.ok()) return walls.error();
    ev.thin_pieces = walls->thin;
    ev.thinnest_mm = walls->thinnest_mm;
    if (walls->samples > 0)
      ev.thin_share = static_cast<double>(walls->thin_samples) / static_cast<double>(walls->samples);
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
                                  : a != kOutside && a < in_r_.size() && in_r_[a];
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
}

// The same, worked out without cutting (tet_edit::pieces_across): the
// pieces, their grouping and their faces' normals. Only whether a piece is
// a valid solid needs the cut (a plane through the part's surface vertices
// can pinch one); `exact` is false when a tet lies in the plane.
Evaluation TrialMesh::estimate(const Plane& plane, bool& exact) const {
  Evaluation ev;
  const tet_edit::PiecesAcross pa =
      tet_edit::pieces_across(scratch_, scratch_region_, 0, plane, tol_, &scratch_volume_);
  exact = !pa.flat;
  if (pa.flat) return ev;
  const tet_edit::Pieces& pcs = pa.pieces;
  Grouping grp = group_pieces(pcs, part_volume_, opt_);
  if (grp.roots.size() < 2) {
    ev.reason = too_few_pieces(pcs, grp);
    return ev;
  }
  std::vector<std::vector<Vec3>> normals(pcs.pieces.size());
  std::vector<Vec3> sums(pcs.pieces.size(), Vec3{0, 0, 0});
  Vec3 pn = plane.normal;
  normalize(pn);
  double thin = 0;
  // Faces shared with the parts in place, clipped to each side; the thin
  // wedges on the whole surface.
  for (const BoundaryFace& bf : scratch_.boundary) {
    if (opt_.split_max_thin_fraction < 1) {
      const auto& ft = scratch_.tets[bf.tet];
      std::array<Vec3, 3> corner;
      double sd[3];
      for (int k = 0; k < 3; ++k)
        corner[k] = scratch_.positions[ft[kTetFace[bf.local][k]]], sd[k] = pa.side[ft[kTetFace[bf.local][k]]];
      thin += thin_wedge_area(corner, sd, pn, opt_.min_piece_thickness_mm);
    }
    if (!(bf.input_face < in_r_.size() && in_r_[bf.input_face])) continue;
    const auto& tt = scratch_.tets[bf.tet];
    const Vec3& v0 = scratch_.positions[tt[kTetFace[bf.local][0]]];
    Vec3 n = cross(sub(scratch_.positions[tt[kTetFace[bf.local][1]]], v0),
                   sub(scratch_.positions[tt[kTetFace[bf.local][2]]], v0));
    for (int sign : {1, -1}) {
      const uint32_t piece = sign > 0 ? pa.plus[bf.tet] : pa.minus[bf.tet];
      if (piece == tet_edit::kNoPiece) continue;
      double sd[3];
      for (int k = 0; k < 3; ++k) sd[k] = sign * pa.side[tt[kTetFace[bf.local][k]]];
      const double frac = tet_edit::fraction_above(sd, 3);
      if (!(frac > 0)) continue;
      const uint32_t g = grp.group[piece];
      sums[g] = add(sums[g], scale(n, frac));
      Vec3 u = n;
      if (normalize(u)) normals[g].push_back(u);
    }
  }
  add_plane_faces(pa, grp, plane, normals, sums);
  score(ev, grp, normals, sums);
  ev.thin_fraction = surface_area_ > 0 ? thin / surface_area_ : 0;
  return ev;
}

// Faces between pieces of two groups: in the plane, facing out of each.
void TrialMesh::add_plane_faces(const tet_edit::PiecesAcross& pa, const Grouping& grp,
                                const Plane& plane, std::vector<std::vector<Vec3>>& normals,
                                std::vector<Vec3>& sums) const {
  Vec3 pn = plane.normal;
  normalize(pn);
  for (uint32_t t = 0; t < scratch_.tets.size(); ++t) {
    const uint32_t a = pa.plus[t];
    if (a == tet_edit::kNoPiece) continue;
    auto across_plane = [&](uint32_t b, double area2) {  // area2: twice the area
      const uint32_t ga = grp.group[a], gb = grp.group[b];
      if (ga == gb) return;
      sums[ga] = add(sums[ga], scale(pn, -area2));
      sums[gb] = add(sums[gb], scale(pn, area2));
      normals[ga].push_back(scale(pn, -1));
      normals[gb].push_back(pn);
    };
    const auto& tt = scratch_.tets[t];
    if (pa.minus[t] != tet_edit::kNoPiece) {
      std::array<Vec3, 4> corners;
      double sd[4];
      for (int k = 0; k < 4; ++k) corners[k] = scratch_.positions[tt[k]], sd[k] = pa.side[tt[k]];
      across_plane(pa.minus[t], 2 * tet_edit::section_area(corners, sd));
    }
    int on_plane = 0;  // a face in the plane has three corners on it
    for (uint32_t v : tt) on_plane += pa.side[v] == 0 ? 1 : 0;
    if (on_plane < 3) continue;
    for (int f = 0; f < 4; ++f) {  // a face in the plane, material below it
      const int32_t nb = scratch_.neighbors[t][f];
      if (nb < 0 || pa.minus[static_cast<size_t>(nb)] == tet_edit::kNoPiece) continue;
      bool in_plane = true;
      for (int k = 0; k < 3; ++k) in_plane = in_plane && pa.side[tt[kTetFace[f][k]]] == 0;
      if (!in_plane) continue;
      const Vec3& v0 = scratch_.positions[tt[kTetFace[f][0]]];
      across_plane(pa.minus[static_cast<size_t>(nb)],
                   norm(cross(sub(scratch_.positions[tt[kTetFace[f][1]]], v0),
                              sub(scratch_.positions[tt[kTetFace[f][2]]], v0))));
    }
  }
}

struct Chosen {
  int trial = -1;  // -1: none gives two printable pieces
  Plane plane;
  Evaluation ev;     // its cut's
  std::string last;  // why the last plane rejected was
};

// The trial's cut on the scratch copy, retried off the vertices once when
// it pinches a piece (a plane in general position cuts a manifold solid
// into manifold pieces).
Result<Evaluation> cut_trial(const TrialMesh& trial, Plane& plane, double mean_edge) {
  Context quiet;
  auto ev = trial.evaluate(plane, quiet);
  if (ev.ok() && ev->pinched) {
    plane.anchor = add(plane.anchor, scale(plane.normal, 0.0137 * mean_edge));
    ev = trial.evaluate(plane, quiet);
  }
  return ev;
}

// A cut is thin when the samples it leaves below min_piece_thickness_mm
// exceed this share of its pieces' samples (on its own it would take them
// below issue 21's bar, 99 % of the samples at the minimum wall) and its
// thinnest is below half the minimum (narrower than about one extrusion of
// a 0.4 mm nozzle: a wall that does not print). Wedges of a few samples, or
// walls a little under the minimum, leave the plane clean
// (method-extraction.md, "Split pieces below the printable minimum").
constexpr double kMaxThinShare = 0.01;
constexpr double kUnprintableWall = 0.5;  // of min_piece_thickness_mm

// The usable planes cut so far, best estimate first, by whether their cut
// is thin and whether they leave as well as the best one: as many passing
// pieces, and a worst clearance no lower when every piece of the best
// passes (when one does not, the worst is a failing piece's, which is
// split or carved again whatever its clearance).
class Usable {
 public:
  Usable(double min_clearance, double wall) : min_clearance_(min_clearance), wall_(wall) {}
  std::vector<Chosen> clean, thin;
  size_t size() const { return clean.size() + thin.size(); }
  void add(Chosen c) {
    if (size() == 0) best_ = c.ev;
    const bool as_well = c.ev.passing >= best_.passing &&
                         (c.ev.worst >= best_.worst - 1e-9 || best_.worst < min_clearance_);
    const bool thin_cut = c.ev.thin_share > kMaxThinShare && c.ev.thinnest_mm < kUnprintableWall * wall_;
    (!thin_cut && as_well ? clean : thin).push_back(std::move(c));
  }
  // The `skip`-th usable plane, the clean ones ranking first.
  const Chosen* at(size_t skip) const {
    if (skip < clean.size()) return &clean[skip];
    return skip < size() ? &thin[skip - clean.size()] : nullptr;
  }

 private:
  double min_clearance_, wall_;
  Evaluation best_;  // the first usable plane's: the best estimate's
};

// Every plane is estimated (in parallel); then, best estimate first, the
// planes are cut on the scratch copy until one gives valid pieces. A cut
// evaluation costs about ten estimates (copy, cut, rebuild and check the
// pieces), and the trials used to cut every plane. Each trial gets a quiet
// context (extract_parts would report "parts" progress from worker
// threads); the job's context is checked between the steps. The order is
// rank_planes' (split_planes.h), `small_lock` putting the planes that chip
// small pieces off last among those with as many passing pieces. The first
// `skip` usable planes are passed over (a retry of the plan search,
// extract_loop.cpp): the runner-up planes in the same ranking. When a
// usable plane's cut is thin (kMaxThinShare above), up to split_clean_tries
// more usable planes are cut, and those not thin that leave as well as the
// best rank first among those cut (method-extraction.md, "Split pieces
// below the printable minimum").
Result<Chosen> choose_plane(const TrialMesh& trial, const std::vector<Plane>& planes, bool small_lock,
                            double mean_edge, int skip, const ExtractOptions& opt, Context& ctx) {
  std::vector<Evaluation> est(planes.size());
  std::vector<char> exact(planes.size(), 0);
  tbb::parallel_for(size_t(0), planes.size(), [&](size_t ti) {
    bool ex = false;
    est[ti] = trial.estimate(planes[ti], ex);
    exact[ti] = ex;
  });
  if (Status s = ctx.check(); !s) return s.error();
  std::vector<PlaneScore> scores(planes.size());
  for (size_t i = 0; i < planes.size(); ++i)
    scores[i] = {exact[i] != 0, est[i].usable, est[i].passing, est[i].largest, est[i].worst};
  std::vector<size_t> order = rank_planes(scores, small_lock);
  const auto want = static_cast<size_t>(skip);
  const size_t window = want + 1 + static_cast<size_t>(std::max(opt.split_clean_tries, 0));
  Usable usable(opt.min_clearance, opt.min_piece_thickness_mm);
  std::string last;
  for (size_t ti : order) {
    if (usable.clean.size() > want || usable.size() >= window) break;
    if (exact[ti] && !est[ti].usable) {
      last = est[ti].reason;
      continue;
    }
    if (Status s = ctx.check(); !s) return s.error();
    Plane plane = planes[ti];
    auto ev = cut_trial(trial, plane, mean_edge);
    if (!ev.ok()) return ev.error();
    if (!ev->usable) {
      last = ev->reason;
      continue;
    }
    usable.add(Chosen{static_cast<int>(ti), plane, std::move(*ev), {}});
  }
  Chosen out;
  if (const Chosen* c = usable.at(want)) out = *c;
  else out.last = usable.size() > 0 ? "usable, passed over for a runner-up" : last;
  return out;
}

// The chosen plane, when it leaves more than split_max_thin_fraction of the
// part's surface in thin wedges (it meets the surface at grazing angles):
// the plane tilted by 5°, 10° and 15° either way about two axes in it, and
// moved by one and two mean edges either way, are estimated; those whose
// pieces leave at least as well (as many passing, a worst clearance no
// lower) and that leave at most 0.8 of its wedges are cut, fewest wedges
// first, and the first with valid pieces replaces it. Off by default
// (method-extraction.md, "Thin wedges at the split planes").
Result<Plane> thicken_wedges(const TrialMesh& trial, const Plane& chosen, double mean_edge,
                             const ExtractOptions& opt, Context& ctx) {
  if (!(opt.split_max_thin_fraction < 1)) return chosen;
  bool exact = false;
  const Evaluation base = trial.estimate(chosen, exact);
  if (!exact || !base.usable || base.thin_fraction <= opt.split_max_thin_fraction) return chosen;
  Vec3 n = chosen.normal;
  normalize(n);
  Vec3 u = cross(n, std::fabs(n[0]) < 0.6 ? Vec3{1, 0, 0} : Vec3{0, 1, 0});
  normalize(u);
  const Vec3 v = cross(n, u);
  std::vector<Plane> variants;
  for (const Vec3& axis : {u, v})
    for (double deg : {5.0, -5.0, 10.0, -10.0, 15.0, -15.0}) {
      const double a = deg * kPi / 180;
      Plane p{chosen.anchor, add(scale(n, std::cos(a)), scale(axis, std::sin(a)))};
      normalize(p.normal);
      variants.push_back(p);
    }
  for (double off : {1.0, -1.0, 2.0, -2.0}) variants.push_back({add(chosen.anchor, scale(n, off * mean_edge)), n});
  std::vector<Evaluation> est(variants.size());
  std::vector<char> ok(variants.size(), 0);
  tbb::parallel_for(size_t(0), variants.size(), [&](size_t i) {
    bool ex = false;
    est[i] = trial.estimate(variants[i], ex);
    ok[i] = ex && est[i].usable && est[i].passing >= base.passing && est[i].worst >= base.worst - 1e-9 &&
            est[i].thin_fraction <= 0.8 * base.thin_fraction;
  });
  std::vector<size_t> order;
  for (size_t i = 0; i < variants.size(); ++i)
    if (ok[i]) order.push_back(i);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return est[a].thin_fraction < est[b].thin_fraction; });
  for (size_t i : order) {
    if (Status s = ctx.check(); !s) return s.error();
    Context quiet;
    auto ev = trial.evaluate(variants[i], quiet);
    if (!ev.ok()) return ev.error();
    if (ev->usable) return variants[i];
  }
  return chosen;
}

// Cuts the real mesh with the chosen plane; the pieces become parts (the
// largest keeps the region) and the part set is rebuilt.
Status cut_for_real(TetMesh& tets, std::vector<uint32_t>& tet_region,
                    std::vector<uint32_t>& region_label, PartSet& set, uint32_t part,
                    const Plane& plane, const tet_edit::FeatureSize& tol, const ExtractOptions& opt,
                    Context& ctx, SplitRecord& record) {
  const uint32_t region = set.parts[part].region, label = set.parts[part].label;
  auto real = tet_edit::cut_region(tets, tet_region, region, plane, tol, ctx);
  if (!real.ok()) return real.error();
  tet_edit::Pieces rp = tet_edit::pieces_by_side(tets, tet_region, region, real->side);
  Grouping rg = group_pieces(rp, set.parts[part].volume_mm3, opt);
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
  record.anchor = plane.anchor;
  record.normal = plane.normal;
  record.merged_pieces = rg.merged;
  record.split_edges = real->split_edges;
  record.new_tets = real->new_tets;
  std::vector<uint32_t> piece_regions;
  for (uint32_t root : rg.roots) piece_regions.push_back(region_of_root[root]);

  auto fresh = detail::rebuild_parts(tets, tet_region, region_label, ctx);
  if (!fresh.ok()) return fresh.error();
  set = std::move(*fresh);
  PartSet pieces;  // the walls the cut made, as the delivered parts are measured
  for (uint32_t reg : piece_regions)
    for (const Part& q : set.parts)
      if (q.region == reg) {
        record.pieces.push_back(q.index);
        record.piece_volumes_mm3.push_back(q.volume_mm3);
        pieces.parts.push_back(q);
      }
  auto walls = measure_cut_walls(pieces, plane, opt.min_piece_thickness_mm, ctx);
  if (!walls.ok()) return walls.error();
  record.thin_pieces = walls->thin;
  record.thinnest_wall_mm = std::isfinite(walls->thinnest_mm) ? walls->thinnest_mm : -1;
  return {};
}

}  // namespace

// §3.4 division plane: anchor at the centroid of the part's interface
// vertices, normal o_i × r_i. Variants rotate the normal about o_i and move
// the anchor; each is tried on a scratch copy of the part, and the one whose
// pieces can best leave their shared faces (the paper: "extractability is
// optimized") is cut for real, the paper's plane winning ties; `skip`
// usable planes are passed over first (0: the best one is cut).
Result<SplitAttempt> split_part(TetMesh& tets, std::vector<uint32_t>& tet_region,
                                std::vector<uint32_t>& region_label, PartSet& set, uint32_t part,
                                const std::vector<char>& in_r, const Vec3& o,
                                const std::vector<Vec3>& sphere, const ExtractOptions& opt,
                                int skip, Context& ctx) {
  SplitAttempt out;
  const Part& p = set.parts[part];
  // Two printable pieces need twice the smallest printable volume: no trial cut can help.
  if (p.volume_mm3 < 2 * opt.min_piece_volume_mm3) {
    std::ostringstream why;
    why << "part volume " << p.volume_mm3 << " mm^3 is below two printable pieces (2 x "
        << opt.min_piece_volume_mm3 << " mm^3)";
    out.reason = why.str();
    return out;
  }
  const PaperPlane pp = paper_plane(interface_points(set, p, in_r), o);
  out.record.part = part;
  out.record.region = p.region;
  out.record.label = p.label;
  out.record.blocked_direction = o;
  out.record.diameter = pp.r;
  const double mean_edge = mean_edge_length(p.mesh);
  std::vector<Plane> planes = trial_planes(set, p, pp, opt);
  const bool small_lock = add_local_planes(set, p, in_r, o, pp, mean_edge, opt, planes);

  const tet_edit::FeatureSize tol(opt.snap_rel_tol * bounding_box(set.positions).diagonal(),
                                  opt.min_feature_rel, opt.min_feature_mm);
  const TrialMesh trial(tets, tet_region, region_label, set, part, in_r, sphere, tol, opt);
  if (!trial.problem().empty()) {
    out.reason = trial.problem();
    return out;
  }
  auto chosen = choose_plane(trial, planes, small_lock, mean_edge, skip, opt, ctx);
  if (!chosen.ok()) return chosen.error();
  if (chosen->trial < 0) {
    out.reason = "no plane of " + std::to_string(planes.size()) +
                 " gives two printable pieces (" + chosen->last + ")";
    return out;
  }
  out.record.plane_trial = chosen->trial;
  auto plane = thicken_wedges(trial, chosen->plane, mean_edge, opt, ctx);
  if (!plane.ok()) return plane.error();
  if (Status s = cut_for_real(tets, tet_region, region_label, set, part, *plane, tol, opt,
                              ctx, out.record);
      !s)
    return s.error();
  out.done = true;
  return out;
}

}  // namespace volseg::extract
