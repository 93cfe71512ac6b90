#include "partition/contacts.h"

#include <algorithm>
#include <utility>

namespace volseg::detail {

uint32_t SurfaceContacts::edge_region(uint32_t a, uint32_t c) const {
  const uint64_t key = (static_cast<uint64_t>(std::min(a, c)) << 32) | std::max(a, c);
  auto it = std::lower_bound(edge_keys.begin(), edge_keys.end(), key);
  return it != edge_keys.end() && *it == key ? edge_regions[it - edge_keys.begin()] : kNoRegion;
}

SurfaceContacts surface_contacts(const TetMesh& m, std::vector<uint32_t> face_region) {
  SurfaceContacts s;
  s.face_region = std::move(face_region);
  const size_t nv = m.positions.size(), nb = m.boundary.size();
  std::vector<uint32_t>& vreg = s.vertex_region;
  vreg.assign(nv, kNoRegion);
  // The faces' edges (a < c) bucketed by a, each bucket sorted by c: the
  // keys (a << 32 | c) in ascending order without sorting them all.
  std::vector<uint32_t> edge_start(nv + 1, 0);
  std::vector<std::array<uint32_t, 3>> face_vertices(nb);
  for (size_t i = 0; i < nb; ++i) {
    const BoundaryFace& b = m.boundary[i];
    const uint32_t r = s.face_region[i];
    uint32_t* fv = face_vertices[i].data();
    for (int k = 0; k < 3; ++k) fv[k] = m.tets[b.tet][kTetFace[b.local][k]];
    for (int k = 0; k < 3; ++k) {
      uint32_t& vr = vreg[fv[k]];
      vr = vr == kNoRegion || vr == r ? r : kLoop;
      ++edge_start[std::min(fv[k], fv[(k + 1) % 3]) + 1];
    }
  }
  for (size_t v = 0; v < nv; ++v) edge_start[v + 1] += edge_start[v];
  std::vector<std::pair<uint32_t, uint32_t>> far_end(edge_start.back());  // (c, region) per face edge
  {
    std::vector<uint32_t> fill(edge_start.begin(), edge_start.end() - 1);
    for (size_t i = 0; i < nb; ++i) {
      const auto& fv = face_vertices[i];
      for (int k = 0; k < 3; ++k) {
        const uint32_t a = std::min(fv[k], fv[(k + 1) % 3]), c = std::max(fv[k], fv[(k + 1) % 3]);
        far_end[fill[a]++] = {c, s.face_region[i]};
      }
    }
  }
  s.edge_keys.reserve(far_end.size() / 2 + 1);
  s.edge_regions.reserve(far_end.size() / 2 + 1);
  for (uint32_t a = 0; a < nv; ++a) {
    const auto b = far_end.begin() + edge_start[a], e = far_end.begin() + edge_start[a + 1];
    std::sort(b, e);
    for (auto it = b; it != e; ++it) {
      const uint64_t key = (static_cast<uint64_t>(a) << 32) | it->first;
      if (!s.edge_keys.empty() && s.edge_keys.back() == key) {
        if (s.edge_regions.back() != it->second) s.edge_regions.back() = kLoop;
      } else {
        s.edge_keys.push_back(key);
        s.edge_regions.push_back(it->second);
      }
    }
  }
  return s;
}

namespace {

// One contact of a tet with the inside of a patch: a face, an edge or a vertex.
struct Touch {
  uint32_t region;
  std::array<uint32_t, 3> v;
  int n;
};

// The edge to bisect: x touching only region a's contacts, y only b's.
// Avoid surface edges (their midpoint would be a new point of the same
// patch, and the conflict would creep along the surface), and prefer
// endpoints inside their patch. False if no corner pair separates them.
bool conflict_edge(const std::array<uint32_t, 4>& q, const Touch* touches, int count, const SurfaceContacts& s,
                   Conflict& k) {
  const std::vector<uint32_t>& vreg = s.vertex_region;
  std::array<uint32_t, 4> in_a{}, in_b{};
  for (int c = 0; c < count; ++c) {
    const Touch& touch = touches[c];
    for (int i = 0; i < touch.n; ++i) {
      const int slot = static_cast<int>(std::find(q.begin(), q.end(), touch.v[i]) - q.begin());
      if (touch.region == k.region_a) in_a[slot] = 1;
      if (touch.region == k.region_b) in_b[slot] = 1;
    }
  }
  int best = -1;
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) {
      if (i == j || !in_a[i] || in_b[i] || !in_b[j] || in_a[j]) continue;
      const bool surface_edge =
          vreg[q[i]] != kNoRegion && vreg[q[j]] != kNoRegion && s.edge_region(q[i], q[j]) != kNoRegion;
      const int penalty = 4 * surface_edge + (vreg[q[i]] != k.region_a) + (vreg[q[j]] != k.region_b);
      if (best < 0 || penalty < best) best = penalty, k.a = q[i], k.b = q[j];
    }
  }
  return best >= 0;
}

}  // namespace

Contact classify_contacts(const TetMesh& m, const SurfaceContacts& s, uint32_t t, const std::array<int32_t, 4>& bface,
                          uint32_t& region, Conflict& conflict) {
  const std::vector<uint32_t>& vreg = s.vertex_region;
  const auto& q = m.tets[t];
  int on_surface = 0;
  for (uint32_t v : q) on_surface += vreg[v] != kNoRegion;
  if (on_surface == 0) return Contact::kFree;
  std::array<Touch, 14> touches;  // at most 4 faces, 4 vertices and 6 edges
  int count = 0;
  for (int f = 0; f < 4; ++f) {
    if (bface[f] < 0) continue;
    touches[count++] = {s.face_region[bface[f]], {q[kTetFace[f][0]], q[kTetFace[f][1]], q[kTetFace[f][2]]}, 3};
  }
  for (uint32_t v : q)
    if (vreg[v] != kNoRegion && vreg[v] != kLoop) touches[count++] = {vreg[v], {v, 0, 0}, 1};
  if (on_surface >= 2) {
    for (int i = 0; i < 4; ++i)
      for (int j = i + 1; j < 4; ++j) {
        if (vreg[q[i]] == kNoRegion || vreg[q[j]] == kNoRegion) continue;
        const uint32_t r = s.edge_region(q[i], q[j]);
        if (r != kNoRegion && r != kLoop) touches[count++] = {r, {q[i], q[j], 0}, 2};
      }
  }
  if (count == 0) return Contact::kFree;
  const uint32_t first = touches[0].region;
  const Touch* other = std::find_if(touches.data(), touches.data() + count,
                                    [&](const Touch& c) { return c.region != first; });
  if (other == touches.data() + count) {
    region = first;
    return Contact::kFixed;
  }
  conflict = Conflict{t, 0, 0, first, other->region};
  return conflict_edge(q, touches.data(), count, s, conflict) ? Contact::kConflict : Contact::kTwoAtOnePoint;
}

}  // namespace volseg::detail
