// Private (bpql_petsc): the petsc engine's SLEPc side (`--petsc-modulus slepc`), compiled with
// SLEPc when the build found it (BPQL_SLEPC) and as a refusal otherwise.
#pragma once

#include <petscmat.h>

#include <cstdint>
#include <functional>
#include <string>

#include "bpql/support/status.hpp"

namespace bpql {

/// The bases SLEPc's SVD keeps unless PETSC_OPTIONS says otherwise (-svd_ncv): ncv = 8 columns
/// of the local length in each of its two bases (SVDSetDimensions). Counted by the engine's
/// memory estimate.
inline constexpr int kSlepcBasisColumns = 8;
/// The basis columns in effect: -svd_ncv from PETSc's options when PETSc is started and it is
/// set, else kSlepcBasisColumns.
int SlepcBasisColumns();

/// What SlepcLargestSingularValue found.
struct SlepcSingularValue {
  double value = 0.0;         // the largest singular value
  std::string method;         // "slepc svd TYPE" (SVDGetType: cross unless -svd_type says otherwise)
  int iterations = 0;         // SVDGetIterationNumber (restarts of the Krylov method for cross)
  std::int64_t products = 0;  // products with C and with Cᵀ together
  double tolerance = 0.0;     // SVDGetTolerances: relative, SLEPc's convergence test
};

/// The largest singular value of the square operator C over PETSC_COMM_WORLD (this rank's rows
/// `local` of `global`) given by its products y = C x (`mult`) and y = Cᵀ x (`transpose`), both
/// collective: a SLEPc SVD on a MATSHELL with MATOP_MULT and MATOP_MULT_TRANSPOSE, one singular
/// triplet, the largest, relative tolerance `tolerance` and kSlepcBasisColumns basis columns,
/// started from `start` (this rank's rows; its direction only), then SVDSetFromOptions (so
/// -svd_type, -svd_tol, -svd_max_it, -svd_ncv and -svd_monitor in PETSC_OPTIONS apply).
/// NotConverged with SLEPc's reason when no triplet converged; NumericalError naming the SLEPc
/// call that failed; InvalidArgument in a build without SLEPc (collective: alike on every rank).
[[nodiscard]] Status SlepcLargestSingularValue(std::int64_t local, std::int64_t global,
                                               const std::function<PetscErrorCode(Vec, Vec)>& mult,
                                               const std::function<PetscErrorCode(Vec, Vec)>& transpose, double* start,
                                               double tolerance, SlepcSingularValue* out);

}  // namespace bpql
