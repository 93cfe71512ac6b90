// The collision test's vertex rays (collision_internal.h): from P's vertices
// along d against R's faces, then from R's along -d against P's, each ray
// through a shadow grid and the exact test on what the grid lists.
#include <optional>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "extract/collision_internal.h"
#include "extract/exact_tests.h"
#include "extract/internal.h"
#include "extract/shadow_grid.h"

namespace volseg::extract {
namespace {

// What the rays one way are cast against: the grid of the faces they can
// enter through and which vertices are open (prepare), then, for the
// deferred rays, the grid of the others (prepare_rest).
struct Target {
  const std::vector<const PartFaces*>& faces;
  const std::vector<const PartFaces*>& from;  // the parts the rays start from
  bool ahead;      // rays along +d
  double z_limit;  // ShadowGrid's
  std::optional<ShadowGrid> front, back;
  std::vector<char> open;
};

// shoot() may defer a ray (kDeferred) that needs the grid prepare_rest
// builds: those rays run after all the others, so that a test which gives
// up early (or stops at a hit) need not build it.
constexpr int64_t kDeferred = -2;

class RayCaster {
 public:
  RayCaster(const SweepSetup& s, size_t give_up_after, SweepHits& out);
  // The rays from `from` that `wanted` keeps, against t, counted in rays
  // and hits; true when the test is to stop.
  template <class Wanted, class Describe>
  bool cast(const std::vector<uint32_t>& from, Wanted&& wanted, Target& t, size_t& rays,
            size_t& hits, size_t& contacts, Describe&& describe);

 private:
  void prepare(Target& t) const;
  void prepare_rest(Target& t) const;
  int64_t shoot(const Target& t, uint32_t g, bool with_back, char& touched) const;
  bool only_touches(const Target& t, uint32_t g, const Vec3& far, const Tri& v,
                    const RayMeeting& at) const;
  bool enough() const { return out_.forward_hits + out_.backward_hits > give_up_after_; }

  const SweepSetup& s_;
  const size_t give_up_after_;
  SweepHits& out_;
  double window_[4];
  double ray_tol_;
  // Rays run in chunks: a chunk's rays are cast in parallel, then read in
  // order, so the counts, where the test stops and the first hit reported
  // are exactly those of one ray after the other.
  static constexpr size_t kChunk = 4096;
  std::vector<int64_t> hit_;  // per ray of a chunk: -1, or what it hit
  std::vector<char> touched_;  // per ray of a chunk: it met a face's border in sliding contact
};

RayCaster::RayCaster(const SweepSetup& s, size_t give_up_after, SweepHits& out)
    : s_(s), give_up_after_(give_up_after), out_(out), hit_(kChunk), touched_(kChunk) {
  // Rays start where both shadows are.
  const Range &pr = s.pr, &rr = s.rr;
  const double tol = s.tol;
  window_[0] = std::max(pr.lo[0], rr.lo[0]) - tol, window_[1] = std::max(pr.lo[1], rr.lo[1]) - tol;
  window_[2] = std::min(pr.hi[0], rr.hi[0]) + tol, window_[3] = std::min(pr.hi[1], rr.hi[1]) + tol;
  // Only faces a ray can enter through (`faces`) are cast against, since
  // a ray that enters the other side anywhere past its start meets one;
  // the tolerance also covers the turn that the rounding of the ray's far
  // point gives it. A ray that may enter at its very start, where it skips
  // the faces at its vertex, is one from a vertex with such a face of the
  // other side at it ("open"): that ray is cast against every face, as it
  // leaves through one that is not at its vertex.
  ray_tol_ = 1e-8 + 1e-15 * (s.far + s.scale) / s.scale;
}

void RayCaster::prepare(Target& t) const {
  t.front.emplace(t.faces, s_.frame, s_.xyz, window_, t.ahead, t.z_limit, s_.margin,
                  Facing::kFront, ray_tol_);
  // The open vertices a ray can start from: those of the front grid's
  // faces. A face at a ray's start reaches the start's depth and its
  // box holds the start, which lies in the window, so the grid kept it.
  // A face the rays slide on (d exactly in its plane, a CAD face) opens no
  // vertex, and a ray that starts along such a face, into its corner, runs
  // on the surface and is not open either (ray_runs_in_corner), whatever
  // faces its vertex has: the pin sliding out of its slot.
  t.open.assign(s_.m.slot_vertex.size(), 0);  // by slot
  const PartSet& set = s_.set;
  const double reach = t.ahead ? s_.scale : -s_.scale;
  std::vector<uint32_t> on_surface;
  t.front->each_face([&](const Tri& v) {
    const Vec3 &a = set.positions[v[0]], &b = set.positions[v[1]], &c = set.positions[v[2]];
    Vec3 n = cross(sub(b, a), sub(c, a));
    const bool square = normalize(n) && slides_on(a, b, c, s_.d, dot(n, s_.d));
    if (!square) {
      for (uint32_t g : v) t.open[s_.m.slot_of[g]] = 1;
      return;
    }
    for (int k = 0; k < 3; ++k) {
      const Vec3& g = set.positions[v[k]];
      if (ray_runs_in_corner(g, set.positions[v[(k + 1) % 3]], set.positions[v[(k + 2) % 3]],
                             axpy(g, reach, s_.d)))
        on_surface.push_back(v[k]);
    }
  });
  for (uint32_t g : on_surface) t.open[s_.m.slot_of[g]] = 0;
}

void RayCaster::prepare_rest(Target& t) const {
  t.back.emplace(t.faces, s_.frame, s_.xyz, window_, t.ahead, t.z_limit, s_.margin, Facing::kBack,
                 ray_tol_);
}

// Whether the ray from g that meets face v on its border (`at`) only touches
// the target there (touches_only, with the faces of every target part at
// the met edge or corner and those of every part it starts from at g).
bool RayCaster::only_touches(const Target& t, uint32_t g, const Vec3& far, const Tri& v,
                             const RayMeeting& at) const {
  const uint32_t a = v[at.k], b = at.kind == RayMeeting::kEdge ? v[(at.k + 1) % 3] : PartFaces::kNoVertex;
  const PartSet& set = s_.set;
  std::vector<Tri> tris;
  auto cones = [&](const std::vector<const PartFaces*>& parts, uint32_t x, uint32_t y) {
    std::vector<Cone> out;
    for (const PartFaces* pf : parts) {
      tris.clear();
      pf->faces_at(x, y, tris);
      if (tris.empty()) continue;
      Cone& c = out.emplace_back();
      for (const Tri& f : tris) c.push_back({set.positions[f[0]], set.positions[f[1]], set.positions[f[2]]});
    }
    return out;
  };
  std::vector<Vec3> met{set.positions[a]};
  if (b != PartFaces::kNoVertex) met.push_back(set.positions[b]);
  return touches_only(set.positions[g], far, cones(t.faces, a, b), met,
                      cones(t.from, g, PartFaces::kNoVertex));
}

// The ray from vertex g along d (or -d: the target's way) against the faces
// the target's grids list (the back grid too when g is open; before that
// grid is made, an open ray that meets no facing face is deferred): (part
// slot << 32 | face) of the first it meets, skipping those at g, or -1. A
// meeting on a face's border where the ray only touches (only_touches) is
// no hit; `touched` says there was one.
int64_t RayCaster::shoot(const Target& t, uint32_t g, bool with_back, char& touched) const {
  const PartSet& set = s_.set;
  const double reach = t.ahead ? s_.scale : -s_.scale;
  const Vec3& x = set.positions[g];
  const double* cg = s_.xyz.of(g);
  std::optional<Vec3> far;
  int64_t found = -1;
  auto meets = [&](uint32_t k, uint32_t i) {
    const PartFaces* pf = t.faces[k];
    if (incident(pf->verts[i], g)) return false;
    if (!far) far = axpy(x, reach, s_.d);
    const Tri& v = pf->verts[i];
    const RayMeeting at =
        ray_meeting(x, *far, set.positions[v[0]], set.positions[v[1]], set.positions[v[2]]);
    if (at.kind == RayMeeting::kNone) return false;
    if (at.kind != RayMeeting::kInside && only_touches(t, g, *far, v, at)) {
      touched = 1;
      return false;
    }
    found = static_cast<int64_t>((uint64_t{k} << 32) | i);
    return true;
  };
  if (!t.front->visit(cg, meets) && t.open[s_.m.slot_of[g]]) {
    if (!with_back) return kDeferred;
    t.back->visit(cg, meets);
  }
  return found;
}

template <class Wanted, class Describe>
bool RayCaster::cast(const std::vector<uint32_t>& from, Wanted&& wanted, Target& t, size_t& rays,
                     size_t& hits, size_t& contacts, Describe&& describe) {
  const std::vector<uint32_t> todo = filter_in_order<uint32_t>(
      from.size(), [&](size_t i) { return wanted(from[i]); }, [&](size_t i) { return from[i]; });
  if (todo.empty()) return false;
  prepare(t);
  std::vector<uint32_t> deferred;
  for (bool rest : {false, true}) {
    const std::vector<uint32_t>& list = rest ? deferred : todo;
    if (list.empty()) break;
    if (rest) prepare_rest(t);
    for (size_t c0 = 0; c0 < list.size(); c0 += kChunk) {
      const size_t n = std::min(kChunk, list.size() - c0);
      tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 256), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
          touched_[i] = 0;
          hit_[i] = shoot(t, list[c0 + i], rest, touched_[i]);
        }
      });
      for (size_t i = 0; i < n; ++i) {
        if (hit_[i] == kDeferred) {
          deferred.push_back(list[c0 + i]);
          continue;
        }
        ++rays;
        if (hit_[i] < 0) {
          contacts += touched_[i] != 0;
          continue;
        }
        if (out_.first.empty()) out_.first = describe(list[c0 + i], hit_[i]);
        ++hits;
        if (enough()) return true;
      }
    }
  }
  return false;
}

}  // namespace

bool cast_vertex_rays(const SweepSetup& s, size_t give_up_after, SweepHits& out) {
  RayCaster caster(s, give_up_after, out);
  const Range &pr = s.pr, &rr = s.rr;
  const double tol = s.tol;
  // Rays from P's vertices along d against R's faces.
  const std::vector<const PartFaces*> p_only{s.m.p_faces.get()};
  Target r_target{s.m.r_faces, p_only, true, pr.lo[2] - tol, {}, {}, {}};
  const bool stop_forward = caster.cast(
      s.m.p_vertices,
      [&](uint32_t g) {
        const double* cg = s.xyz.of(g);
        return !(cg[2] > rr.hi[2] + tol || !rr.covers2(cg, tol));
      },
      r_target, out.forward_rays, out.forward_hits, out.forward_contacts, [&](uint32_t g, int64_t h) {
        const PartFaces* rf = s.m.r_faces[static_cast<uint64_t>(h) >> 32];
        const auto face = static_cast<uint32_t>(h & 0xFFFFFFFF);
        return "vertex " + std::to_string(g) + " of part " + std::to_string(s.m.part) +
               " moving along d hits face " + std::to_string(rf->face[face]) + " of part " +
               std::to_string(rf->part);
      });
  if (stop_forward) return true;
  // Rays from R's vertices along -d against P's faces.
  Target p_target{p_only, s.m.r_faces, false, rr.hi[2] + tol, {}, {}, {}};
  return caster.cast(
      s.m.r_vertices,
      [&](uint32_t g) {
        const double* cg = s.xyz.of(g);
        return !(cg[2] < pr.lo[2] - tol || !pr.covers2(cg, tol));
      },
      p_target, out.backward_rays, out.backward_hits, out.backward_contacts, [&](uint32_t g, int64_t h) {
        return "face " + std::to_string(s.m.p_faces->face[static_cast<size_t>(h)]) + " of part " +
               std::to_string(s.m.part) + " moving along d hits vertex " + std::to_string(g) +
               " of a remaining part";
      });
}

}  // namespace volseg::extract
