#include "partition/rbf_proposal.h"

#include <CGAL/Orthogonal_k_neighbor_search.h>
#include <CGAL/Search_traits_3.h>
#include <CGAL/Simple_cartesian.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <string>

namespace volseg::detail {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
std::string str(uint64_t v) { return std::to_string(v); }

using Kernel = CGAL::Simple_cartesian<double>;
using Point = Kernel::Point_3;
using Traits = CGAL::Search_traits_3<Kernel>;
using Search = CGAL::Orthogonal_k_neighbor_search<Traits>;
using Tree = Search::Tree;

double dist(const Vec3& a, const Vec3& b) {
  const double x = a[0] - b[0], y = a[1] - b[1], z = a[2] - b[2];
  return std::sqrt(x * x + y * y + z * z);
}

// Points spaced evenly by arc length along one closed loop (all its vertices
// when it has no more than `count`).
std::vector<Vec3> sample_loop(const TriMesh& m, const std::vector<uint32_t>& loop, size_t count) {
  std::vector<Vec3> out;
  const size_t n = loop.size();
  if (count >= n) {
    for (uint32_t v : loop) out.push_back(m.positions[v]);
    return out;
  }
  std::vector<double> cum(n + 1, 0);
  for (size_t i = 0; i < n; ++i) cum[i + 1] = cum[i] + dist(m.positions[loop[i]], m.positions[loop[(i + 1) % n]]);
  const double total = cum[n];
  size_t seg = 0;
  for (size_t k = 0; k < count; ++k) {
    const double s = total * static_cast<double>(k) / static_cast<double>(count);
    while (seg + 1 < n && cum[seg + 1] <= s) ++seg;
    const double len = cum[seg + 1] - cum[seg];
    const double t = len > 0 ? (s - cum[seg]) / len : 0;
    const Vec3& a = m.positions[loop[seg]];
    const Vec3& b = m.positions[loop[(seg + 1) % n]];
    out.push_back({a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2])});
  }
  return out;
}

}  // namespace

double RbfFit::operator()(const Vec3& p) const {
  const double x = (p[0] - origin[0]) / scale, y = (p[1] - origin[1]) / scale, z = (p[2] - origin[2]) / scale;
  double f = g0 + g1[0] * x + g1[1] * y + g1[2] * z;
  for (size_t i = 0; i < centers.size(); ++i) {
    const double dx = x - centers[i][0], dy = y - centers[i][1], dz = z - centers[i][2];
    f += lambda[i] * std::sqrt(dx * dx + dy * dy + dz * dz);
  }
  return f;
}

Result<RbfRegionFit> fit_region_rbf(const TriMesh& m, const Region& region, const PartitionOptions& o,
                                    double offset) {
  if (region.loops.empty())
    return make_error(ErrorCode::kInvalidOption, "region " + str(region.id) + " has no boundary loop");
  RbfRegionFit out;
  // Control points: the cap shared between loops by length, at least 3 each.
  size_t total_vertices = 0;
  double total_length = 0;
  std::vector<double> lengths;
  for (const auto& loop : region.loops) {
    total_vertices += loop.size();
    double len = 0;
    for (size_t i = 0; i < loop.size(); ++i)
      len += dist(m.positions[loop[i]], m.positions[loop[(i + 1) % loop.size()]]);
    lengths.push_back(len);
    total_length += len;
  }
  const size_t cap = std::max<size_t>(3 * region.loops.size(), o.rbf_max_control_points);
  std::vector<std::vector<Vec3>> samples;
  for (size_t j = 0; j < region.loops.size(); ++j) {
    size_t count = region.loops[j].size();
    if (total_vertices > cap) {
      count = std::max<size_t>(3, static_cast<size_t>(std::floor(cap * lengths[j] / total_length)));
    }
    samples.push_back(sample_loop(m, region.loops[j], count));
    out.samples += static_cast<uint32_t>(samples.back().size());
  }

  // Eq. (5): minimise sum_i sum_k ((p_ik - p_i) · (p_i - c))² over c, with
  // p_ik the two loop neighbours of p_i. The gradient gives A c = b with
  // A = sum d dᵀ, b = sum d dᵀ p_i, d = p_ik - p_i.
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const auto& loop : samples) {
    const size_t n = loop.size();
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d p(loop[i][0], loop[i][1], loop[i][2]);
      for (size_t k : {(i + n - 1) % n, (i + 1) % n}) {
        const Eigen::Vector3d d = Eigen::Vector3d(loop[k][0], loop[k][1], loop[k][2]) - p;
        const Eigen::Matrix3d ddt = d * d.transpose();
        A += ddt;
        b += ddt * p;
      }
    }
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(A);
  const Eigen::Vector3d ev = eig.eigenvalues();
  out.condition = ev[0] > 0 ? ev[2] / ev[0] : std::numeric_limits<double>::infinity();
  if (std::isfinite(out.condition) && out.condition <= o.rbf_max_condition) {
    const Eigen::Vector3d c = A.ldlt().solve(b);
    out.c = {c[0], c[1], c[2]};
  } else {
    // The paper's fallback: the centroid of the region's surface points.
    out.fallback = true;
    std::vector<uint32_t> verts;
    for (uint32_t f : region.faces)
      for (uint32_t v : m.triangles[f]) verts.push_back(v);
    std::sort(verts.begin(), verts.end());
    verts.erase(std::unique(verts.begin(), verts.end()), verts.end());
    Vec3 c{0, 0, 0};
    for (uint32_t v : verts)
      for (int k = 0; k < 3; ++k) c[k] += m.positions[v][k] / static_cast<double>(verts.size());
    out.c = c;
  }

  // Eq. (3): f = 0 at the loop samples; Eq. (6): f = s at p_i + s (p_i - c)/|p_i - c|.
  std::vector<Vec3> pts;
  std::vector<double> values;
  for (const auto& loop : samples)
    for (const Vec3& p : loop) pts.push_back(p), values.push_back(0);
  const size_t n_on = pts.size();
  for (size_t i = 0; i < n_on; ++i) {
    const double len = dist(pts[i], out.c);
    if (len <= 1e-12) continue;  // p_i at c: no normal
    Vec3 q;
    for (int k = 0; k < 3; ++k) q[k] = pts[i][k] + offset * (pts[i][k] - out.c[k]) / len;
    pts.push_back(q);
    values.push_back(offset);
  }
  // Normalise for conditioning (the interpolant is affine invariant).
  RbfFit& f = out.f;
  for (const Vec3& p : pts)
    for (int k = 0; k < 3; ++k) f.origin[k] += p[k] / static_cast<double>(pts.size());
  f.scale = 0;
  for (const Vec3& p : pts) f.scale = std::max(f.scale, dist(p, f.origin));
  if (!(f.scale > 0)) f.scale = 1;
  const size_t N = pts.size();
  f.centers.resize(N);
  for (size_t i = 0; i < N; ++i)
    for (int k = 0; k < 3; ++k) f.centers[i][k] = (pts[i][k] - f.origin[k]) / f.scale;
  // Eq. (2) with the linear kernel: [Φ P; Pᵀ 0] [λ; g] = [d; 0].
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(N + 4, N + 4);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(N + 4);
  for (size_t i = 0; i < N; ++i) {
    for (size_t j = 0; j < N; ++j) M(i, j) = dist(f.centers[i], f.centers[j]);
    M(i, N) = M(N, i) = 1;
    for (int k = 0; k < 3; ++k) M(i, N + 1 + k) = M(N + 1 + k, i) = f.centers[i][k];
    rhs[i] = values[i] / f.scale;
  }
  Eigen::VectorXd sol = M.partialPivLu().solve(rhs);
  double res = (M * sol - rhs).cwiseAbs().maxCoeff();
  if (!std::isfinite(res) || res > 1e-6 * (offset / f.scale)) {
    sol = M.colPivHouseholderQr().solve(rhs);
    res = (M * sol - rhs).cwiseAbs().maxCoeff();
  }
  if (!std::isfinite(res)) {
    return make_error(ErrorCode::kPartitionFailed,
                      "partition: the RBF system of region " + str(region.id) + " is singular");
  }
  out.residual = res / (offset / f.scale);
  f.lambda.assign(sol.data(), sol.data() + N);
  f.g0 = sol[N];
  f.g1 = {sol[N + 1], sol[N + 2], sol[N + 3]};
  return out;
}

Status rbf_proposal(const TetMesh& m, const TetTopology& topo, const TriMesh& surface, const Regions& regions,
                    const PartitionOptions& o, std::vector<uint32_t>& reg, RbfStats& st,
                    std::vector<RegionProposalStats>& per_region, Context& ctx) {
  const uint32_t nt = static_cast<uint32_t>(m.tets.size());
  const uint32_t nv = static_cast<uint32_t>(m.positions.size());
  const uint32_t K = topo.num_regions;
  const double offset = o.rbf_offset_mm > 0 ? o.rbf_offset_mm : o.rbf_offset_rel * bounding_box(surface.positions).diagonal();
  if (!(offset > 0)) return make_error(ErrorCode::kInvalidOption, "partition: the RBF offset must be positive");
  reg = topo.fixed;
  per_region.assign(K, {});

  std::vector<std::vector<uint32_t>> fixed_of(K);
  for (uint32_t t = 0; t < nt; ++t)
    if (topo.fixed[t] != kNoRegion) fixed_of[topo.fixed[t]].push_back(t);

  std::vector<std::vector<uint32_t>> claims(K);
  std::vector<double> fv(nv);
  std::vector<uint8_t> inner(nt), in_part(nt);
  std::vector<uint32_t> stack;
  // Non-fixed tets of one side reachable from the region's boundary tets;
  // returns their interface area with everything else.
  auto flood = [&](uint32_t r, int side, std::vector<uint32_t>& part) {
    part.clear();
    std::fill(in_part.begin(), in_part.end(), 0);
    stack = fixed_of[r];
    for (uint32_t t : stack) in_part[t] = 1;
    while (!stack.empty()) {
      const uint32_t t = stack.back();
      stack.pop_back();
      for (int f = 0; f < 4; ++f) {
        const int32_t nb = m.neighbors[t][f];
        if (nb < 0 || in_part[nb] || topo.fixed[nb] != kNoRegion) continue;
        if (side >= 0 && inner[nb] != side) continue;
        in_part[nb] = 1;
        part.push_back(static_cast<uint32_t>(nb));
        stack.push_back(static_cast<uint32_t>(nb));
      }
    }
    double area = 0;
    auto add = [&](uint32_t t) {
      for (int f = 0; f < 4; ++f) {
        const int32_t nb = m.neighbors[t][f];
        if (nb >= 0 && !in_part[nb]) area += tet_face_area(m, t, f);
      }
    };
    for (uint32_t t : fixed_of[r]) add(t);
    for (uint32_t t : part) add(t);
    return area;
  };

  for (uint32_t r = 0; r < K; ++r) {
    if (Status s = ctx.check(); !s) return s;
    RegionProposalStats& ps = per_region[r];
    ps.region = r;
    const Region& region = regions.regions[r];
    if (region.loops.empty()) {  // a whole closed component: everything it reaches
      flood(r, -1, claims[r]);
      ps.claimed_tets = claims[r].size();
      continue;
    }
    auto t0 = Clock::now();
    auto fit = fit_region_rbf(surface, region, o, offset);
    if (!fit.ok()) return fit.error();
    st.fit_seconds += seconds_since(t0);
    t0 = Clock::now();
    ps.control_points = fit->samples;
    ps.eq5_condition = fit->condition;
    ps.eq5_fallback = fit->fallback;
    ps.fixed_point = fit->c;
    ps.rbf_residual = fit->residual;
    const RbfFit& f = fit->f;
    tbb::parallel_for(tbb::blocked_range<uint32_t>(0, nv, 512), [&](const tbb::blocked_range<uint32_t>& rg) {
      for (uint32_t v = rg.begin(); v != rg.end(); ++v) fv[v] = topo.star_size(v) ? f(m.positions[v]) : 0;
    });
    // Inner if the function is negative at one of the tet's vertices.
    for (uint32_t t = 0; t < nt; ++t) {
      const auto& tv = m.tets[t];
      inner[t] = fv[tv[0]] < 0 || fv[tv[1]] < 0 || fv[tv[2]] < 0 || fv[tv[3]] < 0;
    }
    std::vector<uint32_t> part_in, part_out;
    ps.inner_interface_mm2 = flood(r, 1, part_in);
    ps.outer_interface_mm2 = flood(r, 0, part_out);
    // The side with the smaller interface area is the region's.
    ps.chose_inner = ps.inner_interface_mm2 <= ps.outer_interface_mm2;
    claims[r] = ps.chose_inner ? std::move(part_in) : std::move(part_out);
    ps.claimed_tets = claims[r].size();
    st.classify_seconds += seconds_since(t0);
    ctx.progress("partition", 0.1 + 0.6 * (r + 1) / K);
  }

  // Eq. (7): Score = d² / A', d the distance from the tet to the region's
  // nearest surface vertex, A' the region's area. The paper says the higher
  // score wins, but the score grows with distance: the lowest wins here.
  auto t0 = Clock::now();
  std::vector<uint32_t> count(nt, 0), owner(nt, kNoRegion);
  for (uint32_t r = 0; r < K; ++r) {
    for (uint32_t t : claims[r]) {
      ++count[t];
      owner[t] = r;
    }
  }
  std::vector<std::unique_ptr<Tree>> trees(K);
  for (uint32_t r = 0; r < K; ++r) {
    std::vector<uint32_t> verts;
    for (uint32_t f : regions.regions[r].faces)
      for (uint32_t v : surface.triangles[f]) verts.push_back(v);
    std::sort(verts.begin(), verts.end());
    verts.erase(std::unique(verts.begin(), verts.end()), verts.end());
    std::vector<Point> pts;
    for (uint32_t v : verts) pts.emplace_back(surface.positions[v][0], surface.positions[v][1], surface.positions[v][2]);
    trees[r] = std::make_unique<Tree>(pts.begin(), pts.end());
    trees[r]->build();
  }
  // Claimants of each tet, in region order.
  std::vector<uint32_t> cstart(nt + 1, 0), clist;
  for (uint32_t t = 0; t < nt; ++t) cstart[t + 1] = cstart[t] + (count[t] > 1 ? count[t] : 0);
  clist.resize(cstart[nt]);
  {
    std::vector<uint32_t> fill(cstart.begin(), cstart.end() - 1);
    for (uint32_t r = 0; r < K; ++r)
      for (uint32_t t : claims[r])
        if (count[t] > 1) clist[fill[t]++] = r;
  }
  std::vector<uint32_t> todo;
  for (uint32_t t = 0; t < nt; ++t) {
    if (topo.fixed[t] != kNoRegion) continue;
    if (count[t] == 1) {
      reg[t] = owner[t];
    } else {
      todo.push_back(t);
      (count[t] == 0 ? st.unclaimed_tets : st.conflict_tets)++;
    }
  }
  std::vector<double> area(K);
  for (uint32_t r = 0; r < K; ++r) area[r] = regions.regions[r].area > 0 ? regions.regions[r].area : 1e-300;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, todo.size(), 256), [&](const tbb::blocked_range<size_t>& rg) {
    for (size_t i = rg.begin(); i != rg.end(); ++i) {
      const uint32_t t = todo[i];
      const auto& tv = m.tets[t];
      Point c(0, 0, 0);
      double x = 0, y = 0, z = 0;
      for (uint32_t v : tv) x += m.positions[v][0] / 4, y += m.positions[v][1] / 4, z += m.positions[v][2] / 4;
      c = Point(x, y, z);
      double best = std::numeric_limits<double>::infinity();
      uint32_t winner = kNoRegion;
      auto score = [&](uint32_t r) {
        Search search(*trees[r], c, 1);
        const double d2 = search.begin()->second;  // squared distance
        const double s = d2 / area[r];
        if (s < best) best = s, winner = r;
      };
      if (count[t] > 1) {
        for (uint32_t k = cstart[t]; k < cstart[t + 1]; ++k) score(clist[k]);
      } else {
        for (uint32_t r = 0; r < K; ++r) score(r);
      }
      reg[t] = winner;
    }
  });
  st.resolve_seconds = seconds_since(t0);
  return ctx.check();
}

}  // namespace volseg::detail
