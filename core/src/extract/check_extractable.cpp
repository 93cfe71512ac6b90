#include "extract/internal.h"

#include <algorithm>
#include <memory>

namespace volseg::extract {

// check_extractable, taking the parts' faces from `cache` (nullptr: its own).
ExtractabilityCheck check_extractable_with(const PartSet& set, uint32_t part, const Vec3& direction,
                                           const std::vector<uint32_t>& remaining_in,
                                           PartFacesCache* cache) {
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
    const Vec3& a = set.positions[p.global_vertex[t[0]]];
    const Vec3& b = set.positions[p.global_vertex[t[1]]];
    const Vec3& c2 = set.positions[p.global_vertex[t[2]]];
    Vec3 n = cross(sub(b, a), sub(c2, a));
    ++out.shared_faces;
    if (!normalize(n)) continue;
    const double c = -dot(d, n);
    if (slides_on(a, b, c2, d, c)) {
      ++out.sliding_faces;  // moving along its plane: contact, no collision
      continue;
    }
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
  SweepHits h = tester.test(d, false);
  out.forward_rays = h.forward_rays;
  out.backward_rays = h.backward_rays;
  out.edge_pairs = h.edge_pairs;
  out.forward_hits = h.forward_hits;
  out.backward_hits = h.backward_hits;
  out.edge_hits = h.edge_hits;
  out.degenerate_faces = h.degenerate_faces;
  out.contact_rays = h.forward_contacts + h.backward_contacts;
  if (!h.error.empty()) {
    out.message = h.error;
  } else if (out.message.empty() && h.collides()) {
    out.message = std::to_string(h.forward_hits) + " vertex, " + std::to_string(h.backward_hits) +
                  " reverse-vertex and " + std::to_string(h.edge_hits) + " edge collisions; first: " +
                  h.first;
  }
  return out;
}

}  // namespace volseg::extract

namespace volseg {

ExtractabilityCheck check_extractable(const PartSet& set, uint32_t part, const Vec3& direction,
                                      const std::vector<uint32_t>& remaining_in) {
  return extract::check_extractable_with(set, part, direction, remaining_in, nullptr);
}

}  // namespace volseg::extract
