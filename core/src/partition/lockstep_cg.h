// Jacobi-preconditioned conjugate gradients for several right-hand sides of
// one symmetric matrix, stepped in lockstep: each step reads the matrix once
// for every field still running (the solve is bound by memory traffic, and
// the matrix is most of it). Each field's arithmetic, and the blocks and
// order of each of its sums, are those of a solve of that field alone, so a
// field's result does not depend on which others run beside it, nor on the
// thread count (deterministic reductions over fixed blocks).
#pragma once

#include <cstdint>
#include <vector>

#include "volseg/context.h"
#include "volseg/result.h"

namespace volseg::detail {

// CSR rows of a symmetric positive definite matrix and its inverse diagonal.
struct CsrView {
  uint32_t n = 0;
  const int32_t* row_start = nullptr;  // n + 1
  const int32_t* col = nullptr;
  const double* val = nullptr;
  const double* inv_diag = nullptr;  // n
};

struct CgField {
  const std::vector<double>* b = nullptr;  // n
  std::vector<double>* x = nullptr;        // n: the initial guess in, the solution out
  uint32_t region = 0;                     // named in the error message
  uint32_t iterations = 0;                 // out
  double relative_residual = 0;            // out
  Status status;                           // out: kPartitionFailed if it did not converge
};

// Solves every field to |r| <= tolerance |b| (a field with b = 0 gets x = 0).
// Returns the context's status when cancelled; a field that does not converge
// within max_iterations gets its own error status and the others go on.
Status lockstep_pcg(const CsrView& a, std::vector<CgField>& fields, double tolerance, uint32_t max_iterations,
                    Context& ctx);

}  // namespace volseg::detail
