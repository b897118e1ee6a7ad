// The petsc engine's SLEPc side (`bpql verify --engine petsc --petsc-modulus slepc`,
// docs/distributed.md, "Modulus"): the largest singular value of a shell operator given by its
// two products, by a SLEPc SVD. In a build without SLEPc (BPQL_SLEPC off) the same entry points
// refuse, so the engine and the CLI are built alike either way.
#include "verify/petsc_slepc.hpp"

#include <fmt/format.h>

#if BPQL_SLEPC
#include <slepcsvd.h>
#endif

#include "bpql/verify/petsc_runtime.hpp"
#include "verify/petsc_try.hpp"

namespace bpql {

int SlepcBasisColumns() {
  PetscBool initialized = PETSC_FALSE;
  PetscInitialized(&initialized);
  PetscInt ncv = kSlepcBasisColumns;
  PetscBool set = PETSC_FALSE;
  if (initialized && PetscOptionsGetInt(nullptr, nullptr, "-svd_ncv", &ncv, &set) == 0 && set && ncv > 0)
    return static_cast<int>(ncv);
  return kSlepcBasisColumns;
}

#if BPQL_SLEPC

bool PetscEngineHasSlepc() { return true; }

namespace {

#define BPQL_SLEPC_TRY(call) BPQL_PETSC_TRY_IN("--petsc-modulus slepc", call)

// The shell's context: the two products, and how many SLEPc asked for.
struct SvdShell {
  const std::function<PetscErrorCode(Vec, Vec)>* mult;
  const std::function<PetscErrorCode(Vec, Vec)>* transpose;
  std::int64_t products = 0;
};

// MATOP_MULT (Product = &SvdShell::mult) and MATOP_MULT_TRANSPOSE (&SvdShell::transpose).
template <const std::function<PetscErrorCode(Vec, Vec)>* SvdShell::*Product>
PetscErrorCode SvdProduct(Mat a, Vec x, Vec y) {
  void* context = nullptr;
  PetscCall(MatShellGetContext(a, &context));
  auto* shell = static_cast<SvdShell*>(context);
  ++shell->products;
  return (*(shell->*Product))(x, y);
}
constexpr auto SvdMult = &SvdProduct<&SvdShell::mult>;
constexpr auto SvdMultTranspose = &SvdProduct<&SvdShell::transpose>;

}  // namespace

Status SlepcLargestSingularValue(std::int64_t local, std::int64_t global,
                                 const std::function<PetscErrorCode(Vec, Vec)>& mult,
                                 const std::function<PetscErrorCode(Vec, Vec)>& transpose, double* start,
                                 double tolerance, SlepcSingularValue* out) {
  SvdShell shell{&mult, &transpose, 0};
  Mat c = nullptr;
  Vec initial = nullptr;
  SVD svd = nullptr;
  Status status = [&]() -> Status {
    BPQL_SLEPC_TRY(MatCreateShell(PETSC_COMM_WORLD, static_cast<PetscInt>(local), static_cast<PetscInt>(local),
                                  static_cast<PetscInt>(global), static_cast<PetscInt>(global), &shell, &c));
    BPQL_SLEPC_TRY(MatShellSetOperation(c, MATOP_MULT, reinterpret_cast<void (*)(void)>(SvdMult)));
    BPQL_SLEPC_TRY(MatShellSetOperation(c, MATOP_MULT_TRANSPOSE, reinterpret_cast<void (*)(void)>(SvdMultTranspose)));
    // Real scalars: the Hermitian transpose is the transpose (SLEPc asks for either).
    BPQL_SLEPC_TRY(
        MatShellSetOperation(c, MATOP_MULT_HERMITIAN_TRANSPOSE, reinterpret_cast<void (*)(void)>(SvdMultTranspose)));
    BPQL_SLEPC_TRY(VecCreateMPIWithArray(PETSC_COMM_WORLD, 1, static_cast<PetscInt>(local),
                                         static_cast<PetscInt>(global), start, &initial));
    BPQL_SLEPC_TRY(SVDCreate(PETSC_COMM_WORLD, &svd));
    BPQL_SLEPC_TRY(SVDSetOperators(svd, c, nullptr));
    // A shell has no transpose to form: Cᵀ is applied through its product.
    BPQL_SLEPC_TRY(SVDSetImplicitTranspose(svd, PETSC_TRUE));
    BPQL_SLEPC_TRY(SVDSetWhichSingularTriplets(svd, SVD_LARGEST));
    BPQL_SLEPC_TRY(SVDSetDimensions(svd, 1, kSlepcBasisColumns, PETSC_DEFAULT));
    BPQL_SLEPC_TRY(SVDSetTolerances(svd, tolerance, PETSC_DEFAULT));
    BPQL_SLEPC_TRY(SVDSetInitialSpaces(svd, 1, &initial, 0, nullptr));
    BPQL_SLEPC_TRY(SVDSetFromOptions(svd));
    BPQL_SLEPC_TRY(SVDSolve(svd));
    PetscInt converged = 0, iterations = 0, max_iterations = 0;
    PetscReal tol = 0.0;
    SVDConvergedReason reason = SVD_CONVERGED_ITERATING;
    SVDType type = nullptr;
    BPQL_SLEPC_TRY(SVDGetConverged(svd, &converged));
    BPQL_SLEPC_TRY(SVDGetIterationNumber(svd, &iterations));
    BPQL_SLEPC_TRY(SVDGetConvergedReason(svd, &reason));
    BPQL_SLEPC_TRY(SVDGetTolerances(svd, &tol, &max_iterations));
    BPQL_SLEPC_TRY(SVDGetType(svd, &type));
    out->method = fmt::format("slepc svd {}", type != nullptr ? type : "?");
    out->iterations = static_cast<int>(iterations);
    out->tolerance = tol;
    if (converged < 1)
      return Status::NotConverged(fmt::format(
          "--petsc-modulus slepc: the SVD ({}) found no singular value in {} iterations of at most {} ({})", out->method,
          static_cast<long long>(iterations), static_cast<long long>(max_iterations), SVDConvergedReasons[reason]));
    PetscReal sigma = 0.0;
    // No singular vectors asked for: SLEPc then forms no left basis.
    BPQL_SLEPC_TRY(SVDGetSingularTriplet(svd, 0, &sigma, nullptr, nullptr));
    out->value = sigma;
    return Status::Ok();
  }();
  out->products = shell.products;
  SVDDestroy(&svd);
  VecDestroy(&initial);
  MatDestroy(&c);
  return status;
}

#else  // no SLEPc in this build

bool PetscEngineHasSlepc() { return false; }

Status SlepcLargestSingularValue(std::int64_t, std::int64_t, const std::function<PetscErrorCode(Vec, Vec)>&,
                                 const std::function<PetscErrorCode(Vec, Vec)>&, double*, double,
                                 SlepcSingularValue*) {
  return Status::InvalidArgument(kNoSlepcMessage);
}

#endif

}  // namespace bpql
