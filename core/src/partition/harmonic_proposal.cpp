#include "partition/harmonic_proposal.h"

#include "partition/lockstep_cg.h"
#include "partition/soft_dirichlet.h"

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <string>

namespace volseg::detail {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
std::string str(uint64_t v) { return std::to_string(v); }

constexpr size_t kGrain = 4096;

// The reduced system L_II x = -L_IB g of the graph Laplacian: unknowns are
// the interior vertices, the surface vertices carry the Dirichlet data.
struct System {
  uint32_t n = 0;
  std::vector<int32_t> unknown;      // #V unknown index, -1 for surface / unused vertices
  std::vector<uint32_t> vertex_of;   // #n
  std::vector<int32_t> row_start, col;  // CSR of L_II (with its diagonal)
  std::vector<double> val, inv_diag;
  std::vector<uint32_t> srow_start, scol;  // per row: surface neighbours and weights
  std::vector<double> sw;
  std::vector<uint32_t> dir_start, dir_region;  // #V+1: regions around each surface vertex
  std::vector<uint32_t> nearest;     // #n nearest surface vertex in the graph (warm start)

  const std::vector<std::vector<double>>* data = nullptr;  // #regions x #V, else the indicators

  // g_r(s): shared loop vertices split the unit evenly between their regions.
  double dirichlet(uint32_t s, uint32_t r) const {
    if (data) return (*data)[r][s];
    const uint32_t k = dir_start[s + 1] - dir_start[s];
    for (uint32_t i = dir_start[s]; i < dir_start[s + 1]; ++i)
      if (dir_region[i] == r) return 1.0 / k;
    return 0;
  }
  bool on_surface(uint32_t v) const { return dir_start[v + 1] > dir_start[v]; }
};

// v's neighbours through its tets, ascending. mark (#V, per thread) is
// stamped with v + 1 for the neighbours already taken: each is sorted once,
// not once per tet it shares with v.
void star_neighbors(const TetMesh& m, const TetTopology& topo, uint32_t v, std::vector<uint32_t>& mark,
                    std::vector<uint32_t>& out) {
  out.clear();
  for (uint32_t k = topo.star_start[v]; k < topo.star_start[v + 1]; ++k)
    for (uint32_t w : m.tets[topo.star_tets[k]])
      if (w != v && mark[w] != v + 1) mark[w] = v + 1, out.push_back(w);
  std::sort(out.begin(), out.end());
}

double weight(const TetMesh& m, HarmonicWeights kind, uint32_t a, uint32_t b) {
  if (kind == HarmonicWeights::kUniform) return 1.0;
  const Vec3& p = m.positions[a];
  const Vec3& q = m.positions[b];
  const double d2 = (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) + (p[2] - q[2]) * (p[2] - q[2]);
  return d2 > 0 ? 1.0 / d2 : 1.0;
}

Result<System> build_system(const TetMesh& m, const TetTopology& topo, HarmonicWeights kind, Context& ctx) {
  System S;
  const uint32_t nv = static_cast<uint32_t>(m.positions.size());
  // Dirichlet data: the regions of the boundary faces around each vertex.
  std::vector<uint64_t> pairs;
  pairs.reserve(3 * m.boundary.size());
  for (const BoundaryFace& b : m.boundary) {
    const uint32_t r = topo.boundary_region[b.tet];
    for (int k = 0; k < 3; ++k)
      pairs.push_back((static_cast<uint64_t>(m.tets[b.tet][kTetFace[b.local][k]]) << 32) | r);
  }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  S.dir_start.assign(nv + 1, 0);
  S.dir_region.resize(pairs.size());
  for (size_t i = 0; i < pairs.size(); ++i) {
    ++S.dir_start[(pairs[i] >> 32) + 1];
    S.dir_region[i] = static_cast<uint32_t>(pairs[i]);
  }
  for (uint32_t v = 0; v < nv; ++v) S.dir_start[v + 1] += S.dir_start[v];

  S.unknown.assign(nv, -1);
  for (uint32_t v = 0; v < nv; ++v) {
    if (topo.star_size(v) > 0 && !S.on_surface(v)) {
      S.unknown[v] = static_cast<int32_t>(S.n++);
      S.vertex_of.push_back(v);
    }
  }
  if (Status s = ctx.check(); !s) return s.error();

  // Each row's neighbours once, in one buffer per block of rows, as long as
  // the block's lists (not room for 3 per star tet: 5x that, all of it paged in).
  constexpr uint32_t kBlocks = 16;
  const uint32_t step = std::max(1u, (S.n + kBlocks - 1) / kBlocks);
  std::vector<std::vector<uint32_t>> nbuf(kBlocks);
  std::vector<uint32_t> nfirst(S.n);
  std::vector<int32_t> ncount(S.n), icount(S.n), scount(S.n);
  tbb::enumerable_thread_specific<std::vector<uint32_t>> marks([nv] { return std::vector<uint32_t>(nv, 0); });
  tbb::parallel_for(uint32_t(0), kBlocks, [&](uint32_t block) {
    std::vector<uint32_t> nb;
    std::vector<uint32_t>& mark = marks.local();
    std::vector<uint32_t>& buf = nbuf[block];
    for (uint32_t u = block * step; u < std::min(S.n, (block + 1) * step); ++u) {
      star_neighbors(m, topo, S.vertex_of[u], mark, nb);
      nfirst[u] = static_cast<uint32_t>(buf.size());
      buf.insert(buf.end(), nb.begin(), nb.end());
      ncount[u] = static_cast<int32_t>(nb.size());
      int32_t ni = 1, ns = 0;  // 1: the diagonal
      for (uint32_t w : nb) (S.unknown[w] >= 0 ? ni : ns)++;
      icount[u] = ni;
      scount[u] = ns;
    }
  });
  auto for_rows = [&](auto&& body) {
    tbb::parallel_for(tbb::blocked_range<uint32_t>(0, S.n, 1024), [&](const tbb::blocked_range<uint32_t>& range) {
      for (uint32_t u = range.begin(); u != range.end(); ++u) {
        const uint32_t* first = nbuf[u / step].data() + nfirst[u];
        body(u, first, first + ncount[u]);
      }
    });
  };
  S.row_start.assign(S.n + 1, 0);
  S.srow_start.assign(S.n + 1, 0);
  for (uint32_t u = 0; u < S.n; ++u) {
    S.row_start[u + 1] = S.row_start[u] + icount[u];
    S.srow_start[u + 1] = S.srow_start[u] + scount[u];
  }
  S.col.resize(S.row_start.back());
  S.val.resize(S.row_start.back());
  S.scol.resize(S.srow_start.back());
  S.sw.resize(S.srow_start.back());
  S.inv_diag.resize(S.n);
  for_rows([&](uint32_t u, const uint32_t* first, const uint32_t* last) {
    const uint32_t v = S.vertex_of[u];
    int32_t k = S.row_start[u], ks = static_cast<int32_t>(S.srow_start[u]);
    int32_t diag_at = -1;
    double diag = 0;
    for (const uint32_t* it = first; it != last; ++it) {  // ascending vertices, so ascending unknowns
      const uint32_t w = *it;
      const double wt = weight(m, kind, v, w);
      diag += wt;
      if (S.unknown[w] >= 0) {
        if (diag_at < 0 && S.unknown[w] > static_cast<int32_t>(u)) diag_at = k++;
        S.col[k] = S.unknown[w];
        S.val[k++] = -wt;
      } else {
        S.scol[ks] = w;
        S.sw[ks++] = wt;
      }
    }
    if (diag_at < 0) diag_at = k++;
    S.col[diag_at] = static_cast<int32_t>(u);
    S.val[diag_at] = diag;
    S.inv_diag[u] = 1.0 / diag;
  });
  if (Status s = ctx.check(); !s) return s.error();

  // Warm start: breadth-first nearest surface vertex through the graph.
  S.nearest.assign(S.n, 0xFFFFFFFFu);
  std::deque<uint32_t> queue;
  for (uint32_t u = 0; u < S.n; ++u) {
    if (S.srow_start[u + 1] > S.srow_start[u]) {
      S.nearest[u] = S.scol[S.srow_start[u]];
      queue.push_back(u);
    }
  }
  while (!queue.empty()) {
    const uint32_t u = queue.front();
    queue.pop_front();
    for (int32_t k = S.row_start[u]; k < S.row_start[u + 1]; ++k) {
      const uint32_t w = static_cast<uint32_t>(S.col[k]);
      if (S.nearest[w] == 0xFFFFFFFFu) {
        S.nearest[w] = S.nearest[u];
        queue.push_back(w);
      }
    }
  }
  for (uint32_t u = 0; u < S.n; ++u) {
    if (S.nearest[u] == 0xFFFFFFFFu) {
      return make_error(ErrorCode::kInternal, "partition: interior vertex " + str(S.vertex_of[u]) +
                                                  " is not connected to the surface through tet edges");
    }
  }
  return S;
}

void rhs(const System& S, uint32_t region, std::vector<double>& b) {
  b.assign(S.n, 0.0);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, S.n, kGrain), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t u = r.begin(); u != r.end(); ++u) {
      double s = 0;
      for (uint32_t k = S.srow_start[u]; k < S.srow_start[u + 1]; ++k) s += S.sw[k] * S.dirichlet(S.scol[k], region);
      b[u] = s;
    }
  });
}

void initial_guess(const System& S, uint32_t region, bool warm, std::vector<double>& x) {
  x.assign(S.n, 0.0);
  if (!warm) return;
  for (uint32_t u = 0; u < S.n; ++u) x[u] = S.dirichlet(S.nearest[u], region);
}

struct SolveReport {
  uint32_t iterations = 0;
  double relative_residual = 0;
};

CsrView csr(const System& S) { return {S.n, S.row_start.data(), S.col.data(), S.val.data(), S.inv_diag.data()}; }

using EigenMatrix = Eigen::SparseMatrix<double, Eigen::ColMajor, int>;

EigenMatrix to_eigen(const System& S) {
  // L_II is symmetric, so its CSR arrays read as CSC of the same matrix.
  EigenMatrix A(S.n, S.n);
  A.resizeNonZeros(static_cast<Eigen::Index>(S.col.size()));
  std::copy(S.row_start.begin(), S.row_start.end(), A.outerIndexPtr());
  std::copy(S.col.begin(), S.col.end(), A.innerIndexPtr());
  std::copy(S.val.begin(), S.val.end(), A.valuePtr());
  return A;
}

Status eigen_solve(const System& S, const std::vector<double>& b, std::vector<double>& x, const PartitionOptions& o,
                   FieldSolver solver, SolveReport& rep, double& factor_seconds) {
  const EigenMatrix A = to_eigen(S);
  Eigen::Map<const Eigen::VectorXd> bb(b.data(), S.n);
  Eigen::Map<Eigen::VectorXd> xx(x.data(), S.n);
  const auto t0 = Clock::now();
  try {
    if (solver == FieldSolver::kEigenLdlt) {
      Eigen::SimplicialLDLT<EigenMatrix> ldlt(A);
      factor_seconds = seconds_since(t0);
      if (ldlt.info() != Eigen::Success) return make_error(ErrorCode::kInternal, "partition: LDLT failed");
      xx = ldlt.solve(bb);
    } else if (solver == FieldSolver::kEigenCg) {
      Eigen::ConjugateGradient<EigenMatrix, Eigen::Lower | Eigen::Upper> cg(A);
      cg.setTolerance(o.solver_tolerance);
      cg.setMaxIterations(o.solver_max_iterations);
      factor_seconds = seconds_since(t0);
      xx = cg.solveWithGuess(bb, Eigen::VectorXd(xx));
      rep.iterations = static_cast<uint32_t>(cg.iterations());
    } else {
      Eigen::ConjugateGradient<EigenMatrix, Eigen::Lower | Eigen::Upper, Eigen::IncompleteCholesky<double>> cg(A);
      cg.setTolerance(o.solver_tolerance);
      cg.setMaxIterations(o.solver_max_iterations);
      factor_seconds = seconds_since(t0);
      xx = cg.solveWithGuess(bb, Eigen::VectorXd(xx));
      rep.iterations = static_cast<uint32_t>(cg.iterations());
    }
  } catch (const std::exception& e) {
    return make_error(ErrorCode::kInternal, std::string("partition: Eigen failed: ") + e.what());
  }
  Eigen::VectorXd res = bb - A * xx;
  rep.relative_residual = bb.norm() > 0 ? res.norm() / bb.norm() : 0;
  return Status::Ok();
}

// Field values at every vertex: Dirichlet data on the surface, x inside.
void scatter(const System& S, uint32_t region, const std::vector<double>& x, std::vector<double>& phi) {
  const size_t nv = S.unknown.size();
  phi.assign(nv, 0.0);
  for (size_t v = 0; v < nv; ++v)
    phi[v] = S.unknown[v] >= 0 ? x[S.unknown[v]] : S.dirichlet(static_cast<uint32_t>(v), region);
}

}  // namespace

Result<FieldResult> harmonic_field(const TetMesh& m, const TetTopology& topo, const PartitionOptions& o,
                                   uint32_t region, FieldSolver solver, Context& ctx) {
  auto sys = build_system(m, topo, o.weights, ctx);
  if (!sys.ok()) return sys.error();
  const System& S = *sys;
  FieldResult out;
  std::vector<double> b, x;
  rhs(S, region, b);
  initial_guess(S, region, o.warm_start, x);
  SolveReport rep;
  const auto t0 = Clock::now();
  if (solver == FieldSolver::kPcg) {
    std::vector<CgField> one{{&b, &x, region, 0, 0, {}}};
    if (Status s = lockstep_pcg(csr(S), one, o.solver_tolerance, o.solver_max_iterations, ctx); !s) return s.error();
    if (!one[0].status) return one[0].status.error();
    rep = {one[0].iterations, one[0].relative_residual};
  } else if (Status s = eigen_solve(S, b, x, o, solver, rep, out.factor_seconds); !s) {
    return s.error();
  }
  out.solve_seconds = seconds_since(t0) - out.factor_seconds;
  out.iterations = rep.iterations;
  out.relative_residual = rep.relative_residual;
  scatter(S, region, x, out.values);
  return out;
}

Status harmonic_proposal(const TetMesh& m, const TetTopology& topo, const PartitionOptions& o,
                         std::vector<uint32_t>& reg, HarmonicStats& st, Context& ctx,
                         std::vector<std::vector<double>>* fields, const std::vector<PatchHull>* hulls) {
  if (fields) fields->clear();
  const uint32_t nt = static_cast<uint32_t>(m.tets.size());
  const uint32_t K = topo.num_regions;
  reg = topo.fixed;
  st.region_iterations.assign(K, 0);
  if (K == 1) {
    std::fill(reg.begin(), reg.end(), 0u);
    return Status::Ok();
  }
  auto t0 = Clock::now();
  auto sys = build_system(m, topo, o.weights, ctx);
  if (!sys.ok()) return sys.error();
  std::vector<std::vector<double>> soft;
  if (o.interface == InterfaceMethod::kLevelSet && o.level_set_data_mm > 0) {
    soft = soft_region_data(m, topo, o.level_set_data_mm);
    sys->data = &soft;
  }
  const System& S = *sys;
  st.unknowns = S.n;
  st.nonzeros = S.col.size();
  st.build_seconds = seconds_since(t0);
  ctx.progress("partition", 0.1);

  // The fields sum to one (the data do, and the system is linear), so the
  // region with most boundary tets gets 1 - sum of the others.
  uint32_t derived = 0;
  for (uint32_t r = 1; r < K; ++r)
    if (topo.region_fixed_count[r] > topo.region_fixed_count[derived]) derived = r;
  std::vector<uint32_t> solved;
  for (uint32_t r = 0; r < K; ++r)
    if (r != derived) solved.push_back(r);

  t0 = Clock::now();
  // Every field solved in lockstep (lockstep_cg.h: each as it would come out
  // alone), then merged in region order.
  std::vector<std::vector<double>> bs(solved.size()), xs(solved.size());
  std::vector<CgField> cg(solved.size());
  for (size_t i = 0; i < solved.size(); ++i) {
    rhs(S, solved[i], bs[i]);
    initial_guess(S, solved[i], o.warm_start, xs[i]);
    cg[i] = {&bs[i], &xs[i], solved[i], 0, 0, {}};
  }
  if (Status s = lockstep_pcg(csr(S), cg, o.solver_tolerance, o.solver_max_iterations, ctx); !s) return s;
  const double solve_s = seconds_since(t0);
  ctx.progress("partition", 0.8);
  t0 = Clock::now();
  // A small patch's region stays in its hull (patch_hulls.h): a tet outside
  // takes the best region that admits it or, admitted by none, the best of
  // all (any_best, any_reg).
  const bool bounded = hulls && std::any_of(hulls->begin(), hulls->end(), [](const PatchHull& h) { return h.bounded; });
  std::vector<double> any_best;
  std::vector<uint32_t> any_reg;
  if (bounded) any_best.assign(nt, -1.0), any_reg.assign(nt, kNoRegion);
  std::vector<double> best(nt, -1.0), sum(m.positions.size(), 0.0), phi;
  auto merge = [&](uint32_t r, const std::vector<double>& f) {
    tbb::parallel_for(tbb::blocked_range<uint32_t>(0, nt, kGrain), [&](const tbb::blocked_range<uint32_t>& rg) {
      for (uint32_t t = rg.begin(); t != rg.end(); ++t) {
        if (topo.fixed[t] != kNoRegion) continue;
        const auto& tv = m.tets[t];
        const double mean = (f[tv[0]] + f[tv[1]] + f[tv[2]] + f[tv[3]]) * 0.25;
        if (bounded && (mean > any_best[t] || (mean == any_best[t] && r < any_reg[t]))) any_best[t] = mean, any_reg[t] = r;
        if (!(mean > best[t] || (mean == best[t] && r < reg[t]))) continue;
        if (bounded && !admits(hulls, r, m, t)) continue;
        best[t] = mean, reg[t] = r;
      }
    });
  };
  for (size_t i = 0; i < solved.size(); ++i) {
    if (!cg[i].status) return cg[i].status;
    const uint32_t r = solved[i];
    st.region_iterations[r] = cg[i].iterations;
    st.iterations += cg[i].iterations;
    st.max_residual = std::max(st.max_residual, cg[i].relative_residual);
    ++st.fields_solved;
    scatter(S, r, xs[i], phi);
    for (size_t v = 0; v < sum.size(); ++v) sum[v] += phi[v];
    merge(r, phi);
    if (fields) fields->resize(K), (*fields)[r] = phi;
  }
  double assign_s = seconds_since(t0);
  auto ts = Clock::now();
  for (double& s : sum) s = 1.0 - s;
  merge(derived, sum);
  if (fields) fields->resize(K), (*fields)[derived] = std::move(sum);
  assign_s += seconds_since(ts);
  st.solve_seconds = solve_s;
  st.assign_seconds = assign_s;
  for (uint32_t t = 0; bounded && t < nt; ++t) {
    if (reg[t] == kNoRegion) reg[t] = any_reg[t];
    st.hull_bounded_tets += topo.fixed[t] == kNoRegion && reg[t] != any_reg[t];
  }
  for (uint32_t t = 0; t < nt; ++t) {
    if (reg[t] >= K) return make_error(ErrorCode::kInternal, "partition: tet " + str(t) + " got no region");
  }
  return Status::Ok();
}

}  // namespace volseg::detail
