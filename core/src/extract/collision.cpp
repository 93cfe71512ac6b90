// The collision test's driver (collision.h): a tester's parts, the kept
// verdicts, and one direction's set-up, frame and culls, before the vertex
// rays (vertex_rays.cpp) and the edge sweep (edge_sweep.cpp).
#include "extract/collision.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "extract/collision_internal.h"

namespace volseg::extract {
namespace {

// A frame across the unit direction d, from the axis least along it.
Frame frame_across(const Vec3& d, const Vec3& origin) {
  const int small = std::fabs(d[0]) <= std::fabs(d[1])
                        ? (std::fabs(d[0]) <= std::fabs(d[2]) ? 0 : 2)
                        : (std::fabs(d[1]) <= std::fabs(d[2]) ? 1 : 2);
  Vec3 axis{0, 0, 0};
  axis[small] = 1;
  Vec3 e1 = cross(d, axis);
  const double l1 = std::sqrt(dot(e1, e1));
  e1 = {e1[0] / l1, e1[1] / l1, e1[2] / l1};
  Frame frame;
  frame.o = origin;
  frame.e1 = e1, frame.e2 = cross(d, e1), frame.d = d;
  return frame;
}

// The extent of some vertices in frame coordinates, in blocks side by side
// (min and max: any order gives the same).
Range extent(const Projected& xyz, const std::vector<uint32_t>& vertices) {
  constexpr size_t kBlock = 16384;
  std::vector<Range> parts((vertices.size() + kBlock - 1) / kBlock);
  parallel_blocks(parts.size(), [&](size_t b) {
    for (size_t i = b * kBlock, end = std::min(vertices.size(), i + kBlock); i < end; ++i)
      parts[b].add(xyz.of(vertices[i]));
  });
  Range all;
  for (const Range& r : parts) all.add(r);
  return all;
}

}  // namespace

SweepTester::SweepTester(const PartSet& set, uint32_t part, const std::vector<uint32_t>& remaining,
                         std::shared_ptr<const PartScene> scene, PartFacesCache* cache)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.set = &set;
  m.part = part;
  m.cache = cache;
  m.scene = std::move(scene);
  if (part >= set.parts.size()) {
    m.error = "part " + std::to_string(part) + " out of range (" +
              std::to_string(set.parts.size()) + " parts)";
    return;
  }
  m.in_r.assign(set.parts.size(), 0);
  for (uint32_t r : remaining) {
    if (r >= set.parts.size() || r == part) {
      m.error = "remaining part " + std::to_string(r) + " is " +
                (r == part ? "the part itself" : "out of range");
      return;
    }
    m.in_r[r] = 1;
  }
  m.p_faces = cache ? cache->get(set, part) : std::make_shared<const PartFaces>(set, part);
  m.p_vertices = set.parts[part].global_vertex;
  if (!m.scene) {
    m.error = "no scene";
    return;
  }
  const auto& by_part = m.scene->impl().by_part;
  std::vector<char> seen(set.positions.size(), 0);
  for (uint32_t r = 0; r < set.parts.size(); ++r) {
    if (!m.in_r[r]) continue;
    if (r >= by_part.size() || !by_part[r]) {
      m.error = "remaining part " + std::to_string(r) + " is not in the scene";
      return;
    }
    m.r_faces.push_back(by_part[r].get());
    m.r_owned.push_back(by_part[r]);
    m.r_degenerate += by_part[r]->degenerate;
    for (uint32_t g : set.parts[r].global_vertex)
      if (!seen[g]) seen[g] = 1, m.r_vertices.push_back(g);
  }
  m.slot_of.assign(set.positions.size(), Impl::kNoSlot);
  for (const std::vector<uint32_t>* list : {&m.p_vertices, &m.r_vertices})
    for (uint32_t g : *list)
      if (m.slot_of[g] == Impl::kNoSlot) {
        m.slot_of[g] = static_cast<uint32_t>(m.slot_vertex.size());
        m.slot_vertex.push_back(g);
        const Vec3& x = set.positions[g];
        m.far = std::max({m.far, std::fabs(x[0]), std::fabs(x[1]), std::fabs(x[2])});
      }
}
SweepTester::~SweepTester() = default;

SweepHits SweepTester::test(const Vec3& dir, bool stop_at_first) const {
  const Impl& m = *impl_;
  const double len = std::sqrt(dot(dir, dir));
  if (!m.cache || !m.error.empty() || !(len > 0) || !std::isfinite(len))
    return run(dir, stop_at_first ? 0 : std::numeric_limits<size_t>::max(), true);
  const Vec3 d{dir[0] / len, dir[1] / len, dir[2] / len};
  using Verdict = PartFacesCache::Impl::Verdict;
  auto same = [&](const Verdict& v) {
    if (v.part != m.part || v.d != d || v.in_r != m.in_r || v.r_faces.size() != m.r_faces.size())
      return false;
    if (v.p_faces.lock().get() != m.p_faces.get()) return false;
    for (size_t k = 0; k < m.r_faces.size(); ++k)
      if (v.r_faces[k].lock().get() != m.r_faces[k]) return false;
    return true;
  };
  PartFacesCache::Impl& c = *m.cache->impl_;
  {
    std::lock_guard<std::mutex> lock(c.mutex);
    for (const Verdict& v : c.verdicts)
      if (same(v)) {
        ++c.reused;
        return v.hits;
      }
  }
  // A passing test ran every ray and pair whether or not it was to stop at
  // the first hit, so its counts are those of a full test.
  SweepHits h = run(dir, stop_at_first ? 0 : std::numeric_limits<size_t>::max(), true);
  if (h.collides()) return h;
  Verdict v;
  v.part = m.part;
  v.in_r = m.in_r;
  v.d = d;
  v.p_faces = m.p_faces;
  v.r_faces = m.r_owned;
  v.hits = h;
  std::lock_guard<std::mutex> lock(c.mutex);
  constexpr size_t kKept = 256;
  if (c.verdicts.size() >= kKept) c.verdicts.erase(c.verdicts.begin());
  c.verdicts.push_back(std::move(v));
  return h;
}

SweepHits SweepTester::vertex_hits(const Vec3& dir, size_t give_up_after) const {
  return run(dir, give_up_after, false);
}

namespace {

// One direction: the frame, every vertex of P and R in it (the grids, the
// rays and the edges read them from there), the extents and tolerances.
void set_up(SweepSetup& s) {
  const SweepTester::Impl& m = s.m;
  s.frame = frame_across(s.d, s.set.positions[m.p_vertices[0]]);
  s.xyz.slot_of = &m.slot_of;
  s.xyz.at.resize(m.slot_vertex.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, s.xyz.at.size(), 8192), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i != r.end(); ++i)
      s.frame.of(s.set.positions[m.slot_vertex[i]], s.xyz.at[i].data());
  });
  s.far = m.far;
  s.pr = extent(s.xyz, m.p_vertices);
  s.rr = extent(s.xyz, m.r_vertices);
  s.scale = 1;
  for (int k = 0; k < 3; ++k)
    s.scale = std::max(s.scale, std::max(s.pr.hi[k], s.rr.hi[k]) - std::min(s.pr.lo[k], s.rr.lo[k]));
  s.tol = 1e-9 * s.scale;
  // What the shadow grids grow the faces' boxes by: the tolerance, which
  // also covers the rounding of a ray's second point, far along d, and the
  // rounding of the coordinates' differences from the frame's origin.
  s.margin = s.tol + 1e-12 * s.far;
}

}  // namespace

SweepHits SweepTester::run(const Vec3& dir, size_t give_up_after, bool edges) const {
  const Impl& m = *impl_;
  SweepHits out;
  if (!m.error.empty()) {
    out.error = m.error;
    return out;
  }
  const double len = std::sqrt(dot(dir, dir));
  if (!(len > 0) || !std::isfinite(len)) {
    out.error = "direction has no length";
    return out;
  }
  out.degenerate_faces = m.p_faces->degenerate + m.r_degenerate;
  if (m.r_vertices.empty() || m.p_vertices.empty()) return out;
  SweepSetup s{*m.set, m, {dir[0] / len, dir[1] / len, dir[2] / len}, {}, {}, {}, {}};
  set_up(s);
  const Range &pr = s.pr, &rr = s.rr;
  const double tol = s.tol;
  // Nothing of R ahead of P along d, or their shadows across d apart: no contact.
  if (rr.hi[2] < pr.lo[2] - tol) return out;
  if (rr.hi[0] < pr.lo[0] - tol || pr.hi[0] < rr.lo[0] - tol || rr.hi[1] < pr.lo[1] - tol ||
      pr.hi[1] < rr.lo[1] - tol)
    return out;
  try {
    if (cast_vertex_rays(s, give_up_after, out) || !edges) return out;
    sweep_edges(s, out);
  } catch (const std::exception& e) {
    out.error = std::string("CGAL: ") + e.what();
  }
  return out;
}

}  // namespace volseg::extract
