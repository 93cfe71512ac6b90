#include "partition/topology.h"

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <string>
#include <utility>

#include "detail/huge_pages.h"
#include "partition/contacts.h"

namespace volseg::detail {
namespace {

std::string str(uint64_t v) { return std::to_string(v); }

Error internal(const std::string& what) { return make_error(ErrorCode::kInternal, "partition: " + what); }

// The tets around each vertex, ascending (CSR): each of a fixed number of
// blocks of tets counts its own, then fills its own slots, so the result is
// the serial one (block b's tets come after block b-1's at every vertex).
void build_stars(const TetMesh& m, TetTopology& topo) {
  const size_t nt = m.tets.size(), nv = m.positions.size();
  constexpr size_t kBlocks = 8;
  const size_t step = (nt + kBlocks - 1) / kBlocks;
  std::vector<std::vector<uint32_t>> at(kBlocks);  // at[b][v]: block b's first slot at v, once filled
  tbb::parallel_for(size_t(0), kBlocks, [&](size_t b) {
    at[b].assign(nv, 0);
    for (size_t t = b * step; t < std::min(nt, (b + 1) * step); ++t)
      for (uint32_t v : m.tets[t]) ++at[b][v];
  });
  topo.star_start.assign(nv + 1, 0);
  for (size_t v = 0; v < nv; ++v) {
    uint32_t slot = topo.star_start[v];
    for (size_t b = 0; b < kBlocks; ++b) {
      const uint32_t n = at[b][v];
      at[b][v] = slot;
      slot += n;
    }
    topo.star_start[v + 1] = slot;
  }
  reserve_huge(topo.star_tets, topo.star_start.back());
  topo.star_tets.resize(topo.star_start.back());
  tbb::parallel_for(size_t(0), kBlocks, [&](size_t b) {
    std::vector<uint32_t>& fill = at[b];
    for (size_t t = b * step; t < std::min(nt, (b + 1) * step); ++t)
      for (uint32_t v : m.tets[t]) topo.star_tets[fill[v]++] = static_cast<uint32_t>(t);
  });
}

}  // namespace

double tet_face_area(const TetMesh& m, uint32_t tet, int f) {
  const auto& t = m.tets[tet];
  const Vec3& a = m.positions[t[kTetFace[f][0]]];
  const Vec3& b = m.positions[t[kTetFace[f][1]]];
  const Vec3& c = m.positions[t[kTetFace[f][2]]];
  const double ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
  const double vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
  const double x = uy * vz - uz * vy, y = uz * vx - ux * vz, z = ux * vy - uy * vx;
  return 0.5 * std::sqrt(x * x + y * y + z * z);
}

Result<TetTopology> build_tet_topology(const TetMesh& m, size_t num_input_faces, const Regions& regions,
                                       AdjacencyCheck adjacency) {
  const size_t nt = m.tets.size(), nv = m.positions.size();
  if (nt == 0) return internal("the tet mesh has no tets");
  if (nt >= kOutside) return internal("too many tets (" + str(nt) + ")");
  if (m.neighbors.size() != nt) {
    return internal(str(m.neighbors.size()) + " neighbour entries for " + str(nt) + " tets");
  }
  if (regions.face_region.size() != num_input_faces || regions.regions.empty()) {
    return internal("regions cover " + str(regions.face_region.size()) + " faces, the surface has " +
                    str(num_input_faces));
  }
  TetTopology topo;
  topo.num_regions = static_cast<uint32_t>(regions.regions.size());
  // Indices and adjacency, in parallel; the first bad tet is described below.
  std::atomic<size_t> open_total{0}, first_bad{nt};
  auto tet_ok = [&](size_t t, size_t& open) {
    for (int k = 0; k < 4; ++k) {
      if (m.tets[t][k] >= nv) return false;
      const int32_t nb = m.neighbors[t][k];
      if (nb < 0) {
        ++open;
        continue;
      }
      if (static_cast<size_t>(nb) >= nt) return false;
      if (adjacency == AdjacencyCheck::kIndices) continue;
      const auto& back = m.neighbors[nb];
      if (std::find(back.begin(), back.end(), static_cast<int32_t>(t)) == back.end()) return false;
    }
    return true;
  };
  constexpr size_t kPrefetchAhead = 16;  // the mutual check's random reads, fetched ahead
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nt, 8192), [&](const tbb::blocked_range<size_t>& r) {
    size_t open = 0;
    for (size_t t = r.begin(); t != r.end(); ++t) {
      if (adjacency == AdjacencyCheck::kMutual && t + kPrefetchAhead < nt)
        for (int32_t u : m.neighbors[t + kPrefetchAhead])
          if (u >= 0 && static_cast<size_t>(u) < nt) __builtin_prefetch(&m.neighbors[u]);
      if (!tet_ok(t, open)) {
        size_t cur = first_bad.load();
        while (t < cur && !first_bad.compare_exchange_weak(cur, t)) {
        }
        break;
      }
    }
    open_total += open;
  });
  if (first_bad < nt) {
    const size_t t = first_bad;
    for (int k = 0; k < 4; ++k) {
      if (m.tets[t][k] >= nv) return internal("tet " + str(t) + " refers to vertex " + str(m.tets[t][k]));
      const int32_t nb = m.neighbors[t][k];
      if (nb >= 0 && static_cast<size_t>(nb) >= nt) return internal("tet " + str(t) + " has neighbour " + str(nb));
    }
    return internal("tet " + str(t) + " and its neighbours disagree on adjacency");
  }
  const size_t open_faces = open_total;
  if (open_faces != m.boundary.size()) {
    return internal(str(open_faces) + " open tet faces but " + str(m.boundary.size()) + " boundary faces");
  }
  topo.boundary_region.assign(nt, kNoRegion);
  // bface[4 t + f]: the boundary face on tet t's face f, or -1.
  std::vector<int32_t> bface;
  reserve_huge(bface, 4 * nt);
  bface.assign(4 * nt, -1);
  std::vector<uint32_t> face_reg(m.boundary.size());
  for (size_t i = 0; i < m.boundary.size(); ++i) {
    const BoundaryFace& b = m.boundary[i];
    if (b.tet >= nt || b.local > 3 || m.neighbors[b.tet][b.local] >= 0 || bface[4 * b.tet + b.local] >= 0) {
      return internal("boundary face " + str(i) + " (tet " + str(b.tet) + ", face " + str(b.local) +
                      ") is not a distinct open tet face");
    }
    if (b.input_face >= num_input_faces)
      return internal("boundary face " + str(i) + " lies on input face " + str(b.input_face));
    const uint32_t r = regions.face_region[b.input_face];
    if (r >= topo.num_regions) return internal("input face " + str(b.input_face) + " has region " + str(r));
    face_reg[i] = r;
    bface[4 * b.tet + b.local] = static_cast<int32_t>(i);
    topo.boundary_region[b.tet] = r;  // two different ones become a conflict below
  }
  topo.region_fixed_count.assign(topo.num_regions, 0);
  for (uint32_t r : topo.boundary_region)
    if (r != kNoRegion) ++topo.region_fixed_count[r];
  for (uint32_t r = 0; r < topo.num_regions; ++r) {
    if (topo.region_fixed_count[r] == 0)
      return internal("region " + str(r) + " has no tet with a boundary face on it");
  }

  // Surface vertices and edges inside one region's patch (kLoop: on a loop).
  SurfaceContacts surface = surface_contacts(m, std::move(face_reg));

  // Forced regions: every contact of a tet with the inside of a patch; one
  // region fixes it, two make a conflict.
  topo.fixed.assign(nt, kNoRegion);
  tbb::combinable<std::vector<Conflict>> local_conflicts;
  std::atomic<size_t> odd{nt};
  auto classify_tet = [&](uint32_t t, std::vector<Conflict>& found) {
    const int32_t* b = &bface[4 * size_t{t}];
    Conflict k;
    switch (classify_contacts(m, surface, t, {b[0], b[1], b[2], b[3]}, topo.fixed[t], k)) {
      case Contact::kConflict:
        found.push_back(k);
        return true;
      case Contact::kTwoAtOnePoint:
        return false;
      default:
        return true;
    }
  };
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, static_cast<uint32_t>(nt), 4096),
                    [&](const tbb::blocked_range<uint32_t>& r) {
                      std::vector<Conflict>& found = local_conflicts.local();
                      for (uint32_t t = r.begin(); t != r.end(); ++t) {
                        if (!classify_tet(t, found)) {
                          size_t cur = odd.load();
                          while (t < cur && !odd.compare_exchange_weak(cur, t)) {
                          }
                        }
                      }
                    });
  if (odd < nt) return internal("tet " + str(odd) + " touches two regions at one point");
  local_conflicts.combine_each([&](const std::vector<Conflict>& v) {
    topo.conflicts.insert(topo.conflicts.end(), v.begin(), v.end());
  });
  std::sort(topo.conflicts.begin(), topo.conflicts.end(),
            [](const Conflict& a, const Conflict& b) { return a.tet < b.tet; });
  topo.vertex_region = std::move(surface.vertex_region);
  topo.surface_edges = std::move(surface.edge_keys);

  build_stars(m, topo);
  return topo;
}

bool TetTopology::is_surface_edge(uint32_t a, uint32_t b) const {
  const uint64_t key = (static_cast<uint64_t>(std::min(a, b)) << 32) | std::max(a, b);
  return std::binary_search(surface_edges.begin(), surface_edges.end(), key);
}

}  // namespace volseg::detail
