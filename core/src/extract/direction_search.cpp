#include "extract/internal.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>

namespace volseg::extract {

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

// CAD parts slide along their flat faces (a pin in a slot touches it on two
// opposite sides): the pulls (negated mean normals) projected onto the plane
// of each axis-square shared face, which then slide on it exactly.
static void add_sliding_pulls(const SharedFaces& sf, Candidates& cand) {
  bool square[3] = {false, false, false};
  for (const Vec3& n : sf.normals)
    for (int k = 0; k < 3; ++k) square[k] |= n[(k + 1) % 3] == 0 && n[(k + 2) % 3] == 0;
  for (int k = 0; k < 3; ++k) {
    if (!square[k]) continue;
    auto flat = [&](Vec3 v) {
      v[k] = 0;
      cand.add_dir(scale(v, -1));
    };
    flat(sf.total);
    for (const auto& [r, n] : sf.per_neighbor) flat(n);
  }
}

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
  add_sliding_pulls(sf, cand);
  for (const Vec3& d : sphere) cand.add_dir(d);
  out.directions = cand.dirs.size();

  // A direction that slides on shared faces ranks after every one that
  // leaves all of them strictly: sliding is for parts that have no other way.
  std::vector<double> cl(cand.dirs.size()), key(cand.dirs.size());
  for (size_t i = 0; i < cand.dirs.size(); ++i) {
    bool slides = false;
    cl[i] = clearance(sf, cand.dirs[i], &slides);
    key[i] = slides ? cl[i] - 2 : cl[i];
  }
  std::vector<uint32_t> rank(cand.dirs.size());
  std::iota(rank.begin(), rank.end(), 0u);
  std::stable_sort(rank.begin(), rank.end(),
                   [&](uint32_t a, uint32_t b) { return key[a] > key[b] + 1e-12; });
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
    if (out.collision_tests >= static_cast<size_t>(opt.max_global_tests)) break;
    if (cl[i] < opt.min_clearance) continue;  // a sliding one may follow
    ++out.collision_tests;
    SweepHits h = tester.test(cand.dirs[i], true);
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

}  // namespace volseg::extract
