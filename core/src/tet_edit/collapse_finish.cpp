// The collapse step's end (tet_edit/collapse.h): the dead tets go, the
// neighbours follow and each outer face left finds its tet.
//
// The neighbours are updated, not rebuilt: a face none of whose corners is a
// corner of a changed tet (dead, rewritten, appended: the same tet ids hold
// the same corners at those vertices before and after the pass) is shared by
// the same tets as before, so it keeps its neighbour, renumbered; the faces
// at the changed tets' corners are paired again from the vertex stars. The
// same neighbours as build_neighbors on the compacted mesh
// (tests/tet_edit/collapse_finish_test.cpp), which the pass falls back to when
// the mesh came without neighbours or a face has more than two tets. On
// armadillo-1.2M the rebuild was 10 % of stage 4.
// Part of the Collapser (tet_edit/collapser.h).
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <atomic>
#include <string>

#include "tet_edit/collapser.h"

namespace volseg::tet_edit::detail {

namespace {

std::string corners(const std::array<uint32_t, 3>& v) {
  return "(" + std::to_string(v[0]) + ", " + std::to_string(v[1]) + ", " + std::to_string(v[2]) + ")";
}

}  // namespace

// Each tet's index once the dead are dropped (kPad: dead); the tets,
// tet_region and tet_labels are not moved yet.
std::vector<uint32_t> Collapser::compact_tets() {
  std::vector<uint32_t> new_index(m_.tets.size(), kPad);
  uint32_t kept = 0;
  for (uint32_t t = 0; t < m_.tets.size(); ++t)
    if (!dead_[t]) new_index[t] = kept++;
  return new_index;
}

// The neighbours of the compacted tets into `out`, from the mesh's own
// (original_tets_'s) where no corner of a face changed; false when the
// update cannot stand for build_neighbors (no neighbours came with the mesh,
// a face with three tets).
bool Collapser::update_neighbors(const std::vector<uint32_t>& new_index,
                                 std::vector<std::array<int32_t, 4>>& out) const {
  const size_t n0 = original_tets_.size(), nt = m_.tets.size();
  if (n0 == 0 || m_.neighbors.size() != n0 || nt < n0) return false;
  std::vector<char> touched(m_.positions.size(), 0);
  for (size_t t = 0; t < nt; ++t) {
    if (t < n0 && !dead_[t] && m_.tets[t] == original_tets_[t]) continue;
    for (uint32_t v : m_.tets[t]) touched[v] = 1;
    if (t < n0)
      for (uint32_t v : original_tets_[t]) touched[v] = 1;
  }
  size_t kept = 0;
  for (uint32_t i : new_index) kept += i != kPad;
  out.assign(kept, {-1, -1, -1, -1});
  std::atomic<bool> ok{true};
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nt, 4096), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t t = r.begin(); t < r.end(); ++t) {
      if (dead_[t]) continue;
      const auto& tt = m_.tets[t];
      for (int f = 0; f < 4; ++f) {
        const uint32_t x = tt[kTetFace[f][0]], y = tt[kTetFace[f][1]], z = tt[kTetFace[f][2]];
        int32_t& nb = out[new_index[t]][f];
        if (!touched[x] && !touched[y] && !touched[z]) {  // t is as it came, and the tet across
          const int32_t o = m_.neighbors[t][f];
          if (o >= 0 && (static_cast<size_t>(o) >= n0 || new_index[static_cast<size_t>(o)] == kPad)) ok = false;
          else nb = o < 0 ? -1 : static_cast<int32_t>(new_index[static_cast<size_t>(o)]);
          continue;
        }
        int found = 0;
        for (uint32_t u : star_[x])
          if (u != t && has(m_.tets[u], y) && has(m_.tets[u], z)) nb = static_cast<int32_t>(new_index[u]), ++found;
        if (found > 1) ok = false;
      }
    }
  });
  return ok;
}

// The boundary records of the outer faces left, each on the tet (the first,
// as numbered now) that has it as a face without a neighbour; the tets are
// compacted, star_ still names them as before.
Status Collapser::rebuild_boundary(const std::vector<uint32_t>& new_index) {
  std::vector<BoundaryFace> boundary;
  for (const Outer& of : outer_) {
    if (!of.alive) continue;
    uint32_t best = kPad;
    uint8_t local = 0;
    for (uint32_t u : star_[of.v[0]]) {
      const uint32_t k = new_index[u];
      const auto& tt = m_.tets[k];
      if (k >= best || !has(tt, of.v[1]) || !has(tt, of.v[2])) continue;
      int f = 0;
      while (tt[f] == of.v[0] || tt[f] == of.v[1] || tt[f] == of.v[2]) ++f;  // the corner off the face
      if (m_.neighbors[k][f] < 0) best = k, local = static_cast<uint8_t>(f);
    }
    if (best == kPad)
      return make_error(ErrorCode::kInternal,
                        "collapse: outer face " + corners(of.v) + " has no tet face without a neighbour");
    if (region_[best] != of.region)
      return make_error(ErrorCode::kInternal, "collapse: outer face " + corners(of.v) + " of region " +
                                                  std::to_string(of.region) + " is left on a tet of region " +
                                                  std::to_string(region_[best]));
    BoundaryFace bf = of.record;
    bf.tet = best;
    bf.local = local;
    boundary.push_back(bf);
  }
  const size_t open = tbb::parallel_reduce(
      tbb::blocked_range<size_t>(0, m_.neighbors.size(), 16384), size_t{0},
      [&](const tbb::blocked_range<size_t>& r, size_t n) {
        for (size_t t = r.begin(); t < r.end(); ++t)
          for (int32_t nb : m_.neighbors[t]) n += nb < 0;
        return n;
      },
      [](size_t a, size_t b) { return a + b; });
  if (boundary.size() != open)
    return make_error(ErrorCode::kInternal, "collapse: " + std::to_string(open) +
                                                " tet faces without a neighbour for " +
                                                std::to_string(boundary.size()) + " outer faces");
  m_.boundary = std::move(boundary);
  return {};
}

Status Collapser::finish() {
  const std::vector<uint32_t> new_index = compact_tets();
  std::vector<std::array<int32_t, 4>> neighbors;
  const bool updated = update_neighbors(new_index, neighbors);
  const size_t nt = m_.tets.size();
  const bool labels = m_.tet_labels.size() == nt;
  uint32_t kept = 0;
  for (uint32_t t = 0; t < nt; ++t)
    if (!dead_[t]) {
      m_.tets[kept] = m_.tets[t];
      region_[kept] = region_[t];
      if (labels) m_.tet_labels[kept] = m_.tet_labels[t];
      ++kept;
    }
  m_.tets.resize(kept);
  region_.resize(kept);
  if (labels) m_.tet_labels.resize(kept);
  if (updated) m_.neighbors = std::move(neighbors);
  else build_neighbors(m_);
  return rebuild_boundary(new_index);
}

}  // namespace volseg::tet_edit::detail
