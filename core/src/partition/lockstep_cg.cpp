#include "partition/lockstep_cg.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/partitioner.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <utility>

namespace volseg::detail {
namespace {

constexpr size_t kGrain = 4096;  // the reductions' blocks: fixed, so every sum is deterministic
constexpr size_t kGroup = 8;     // fields per lockstep group

using Range = tbb::blocked_range<size_t>;

double dot(const std::vector<double>& a, const std::vector<double>& b) {
  return tbb::parallel_deterministic_reduce(
      Range(0, a.size(), kGrain), 0.0,
      [&](const Range& r, double acc) {
        for (size_t i = r.begin(); i != r.end(); ++i) acc += a[i] * b[i];
        return acc;
      },
      std::plus<double>(), tbb::simple_partitioner());
}

void matvec(const CsrView& a, const std::vector<double>& x, std::vector<double>& y) {
  tbb::parallel_for(Range(0, a.n, kGrain), [&](const Range& r) {
    for (size_t u = r.begin(); u != r.end(); ++u) {
      double s = 0;
      for (int32_t k = a.row_start[u]; k < a.row_start[u + 1]; ++k) s += a.val[k] * x[a.col[k]];
      y[u] = s;
    }
  });
}

// One field's CG state (pcg's vectors and scalars). z = D^-1 r is not
// stored: it is recomputed where it is read (the same products), which saves
// writing and reading one vector per field and step of a memory-bound loop.
struct Solve {
  CgField* field = nullptr;
  std::vector<double> r, p, q;
  double bnorm = 0, rz = 0, rnorm = 0, alpha = 0;
};

template <size_t N>
struct Sums {
  std::array<double, N> v{};
  Sums operator+(const Sums& o) const {
    Sums s;
    for (size_t i = 0; i < N; ++i) s.v[i] = v[i] + o.v[i];
    return s;
  }
};

// Rows [begin, end) of q = A p for NF fields, adding p . q to acc: NF known
// at compile time keeps the row sums in registers.
template <size_t NF>
void rows(const CsrView& a, size_t begin, size_t end, const std::array<const double*, kGroup>& p,
          const std::array<double*, kGroup>& q, std::array<double, kGroup>& acc) {
  for (size_t u = begin; u != end; ++u) {
    std::array<double, NF> s{};
    for (int32_t k = a.row_start[u]; k < a.row_start[u + 1]; ++k) {
      const double w = a.val[k];
      const int32_t c = a.col[k];
      for (size_t f = 0; f < NF; ++f) s[f] += w * p[f][c];
    }
    for (size_t f = 0; f < NF; ++f) {
      q[f][u] = s[f];
      acc[f] += p[f][u] * s[f];
    }
  }
}

template <size_t... NF>
void rows_of(size_t nf, std::index_sequence<NF...>, const CsrView& a, size_t begin, size_t end,
             const std::array<const double*, kGroup>& p, const std::array<double*, kGroup>& q,
             std::array<double, kGroup>& acc) {
  ((nf == NF + 1 ? rows<NF + 1>(a, begin, end, p, q, acc) : void()), ...);
}

// q = A p and p . q for every running field, the matrix read once per row.
void matvec_dots(const CsrView& a, std::vector<Solve*>& run) {
  const size_t nf = run.size();
  const Sums<kGroup> pq = tbb::parallel_deterministic_reduce(
      Range(0, a.n, kGrain), Sums<kGroup>{},
      [&](const Range& r, Sums<kGroup> acc) {
        std::array<const double*, kGroup> p{};
        std::array<double*, kGroup> q{};
        for (size_t f = 0; f < nf; ++f) p[f] = run[f]->p.data(), q[f] = run[f]->q.data();
        rows_of(nf, std::make_index_sequence<kGroup>(), a, r.begin(), r.end(), p, q, acc.v);
        return acc;
      },
      std::plus<Sums<kGroup>>(), tbb::simple_partitioner());
  for (size_t f = 0; f < nf; ++f) run[f]->alpha = run[f]->rz / pq.v[f];
}

// x += alpha p, r -= alpha q, z = D^-1 r with r . z and r . r, then
// p = z + beta p (z computed again), for every running field.
void step(const CsrView& a, std::vector<Solve*>& run) {
  const size_t nf = run.size();
  const Sums<2 * kGroup> sums = tbb::parallel_deterministic_reduce(
      Range(0, a.n, kGrain), Sums<2 * kGroup>{},
      [&](const Range& rg, Sums<2 * kGroup> acc) {
        for (size_t f = 0; f < nf; ++f) {
          Solve& s = *run[f];
          double* x = s.field->x->data();
          const double alpha = s.alpha;
          for (size_t i = rg.begin(); i != rg.end(); ++i) {
            x[i] += alpha * s.p[i];
            s.r[i] -= alpha * s.q[i];
            const double z = a.inv_diag[i] * s.r[i];
            acc.v[2 * f] += s.r[i] * z;
            acc.v[2 * f + 1] += s.r[i] * s.r[i];
          }
        }
        return acc;
      },
      std::plus<Sums<2 * kGroup>>(), tbb::simple_partitioner());
  std::array<double, kGroup> beta{};
  for (size_t f = 0; f < nf; ++f) {
    Solve& s = *run[f];
    s.rnorm = std::sqrt(sums.v[2 * f + 1]);
    beta[f] = sums.v[2 * f] / s.rz;
    s.rz = sums.v[2 * f];
  }
  tbb::parallel_for(Range(0, a.n, kGrain), [&](const Range& rg) {
    for (size_t f = 0; f < nf; ++f) {
      Solve& s = *run[f];
      for (size_t i = rg.begin(); i != rg.end(); ++i) s.p[i] = a.inv_diag[i] * s.r[i] + beta[f] * s.p[i];
    }
  });
}

// r = b - A x, z = p = D^-1 r. False when b = 0 (then x = 0, nothing to run).
bool start(const CsrView& a, Solve& s) {
  const std::vector<double>& b = *s.field->b;
  std::vector<double>& x = *s.field->x;
  s.bnorm = std::sqrt(dot(b, b));
  if (s.bnorm == 0) {  // no data of this region next to the interior: the field is 0 there
    std::fill(x.begin(), x.end(), 0.0);
    return false;
  }
  s.r.resize(a.n), s.p.resize(a.n), s.q.resize(a.n);
  matvec(a, x, s.q);
  tbb::parallel_for(Range(0, a.n, kGrain), [&](const Range& rg) {
    for (size_t i = rg.begin(); i != rg.end(); ++i) {
      s.r[i] = b[i] - s.q[i];
      s.p[i] = a.inv_diag[i] * s.r[i];  // z
    }
  });
  s.rz = dot(s.r, s.p);  // r . z
  s.rnorm = std::sqrt(dot(s.r, s.r));
  return true;
}

Status solve_group(const CsrView& a, CgField* first, size_t count, double tol, uint32_t max_it, Context& ctx) {
  std::vector<Solve> solves(count);
  std::vector<Solve*> run;
  for (size_t f = 0; f < count; ++f) {
    solves[f].field = first + f;
    first[f].iterations = 0;
    first[f].relative_residual = 0;
    first[f].status = Status::Ok();
    if (start(a, solves[f])) run.push_back(&solves[f]);
  }
  for (uint32_t it = 0; !run.empty(); ++it) {
    // Converged or out of iterations: leave the group (each after its own count).
    std::erase_if(run, [&](Solve* s) {
      if (!(s->rnorm > tol * s->bnorm)) {
        s->field->iterations = it;
        s->field->relative_residual = s->rnorm / s->bnorm;
        return true;
      }
      if (it < max_it) return false;
      s->field->status = make_error(ErrorCode::kPartitionFailed,
                                    "partition: the harmonic field of region " + std::to_string(s->field->region) +
                                        " did not converge: residual " + std::to_string(s->rnorm / s->bnorm) +
                                        " after " + std::to_string(it) + " iterations");
      return true;
    });
    if (run.empty()) break;
    if (it % 16 == 0) {
      if (Status s = ctx.check(); !s) return s;
    }
    matvec_dots(a, run);
    step(a, run);
  }
  return Status::Ok();
}

}  // namespace

Status lockstep_pcg(const CsrView& a, std::vector<CgField>& fields, double tolerance, uint32_t max_iterations,
                    Context& ctx) {
  for (size_t first = 0; first < fields.size(); first += kGroup) {
    const size_t count = std::min(kGroup, fields.size() - first);
    if (Status s = solve_group(a, fields.data() + first, count, tolerance, max_iterations, ctx); !s) return s;
  }
  return Status::Ok();
}

}  // namespace volseg::detail
