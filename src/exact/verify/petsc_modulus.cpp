// The petsc engine's contraction phase: the W-norm modulus by the power method (the matrix-free
// engine's, same start vector) or by a SLEPc SVD (petsc_slepc.cpp).
#include <petscksp.h>

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>

#include "bpql/support/random.hpp"
#include "support/seconds.hpp"
#include "verify/petsc_engine_class.hpp"
#include "verify/power_modulus.hpp"
#include "verify/petsc_slepc.hpp"


namespace bpql::petsc_engine_detail {

Status PetscEngine::Contraction(VerifyResult* r) {
  const double gamma = gamma_;
  const Eigen::VectorXd& w = *weights_;
  r->contraction.gamma = gamma;
  r->contraction.spectral_radius = ProjectedSpectralRadius(r->beta_values.m, gamma);
  const auto modulus_start = std::chrono::steady_clock::now();
  Eigen::VectorXd x(jl_);
  Rng rng(12345);
  for (std::int64_t c = 0; c < j_; ++c) {  // drawn in the contract's order, as the matrix-free engine draws
    const double u = rng.Uniform(0.5, 1.5);
    const std::int64_t p = PetscLayoutIndex(space_, c);
    if (p >= lo_ && p < hi_) x[p - lo_] = u;
  }
  if (options_.petsc_modulus == PetscModulus::kSlepc) {
    BPQL_RETURN_IF_ERROR(SlepcModulus(&x, r));
    r->seconds_modulus = Seconds(modulus_start);
    return Status::Ok();
  }
  Eigen::VectorXd y(jl_), scratch(jl_), coeff;
  const auto wnorm = [&](const Eigen::VectorXd& v) { return std::sqrt(std::max(0.0, GlobalSum(v.dot(w.cwiseProduct(v))))); };
  WrappedVec xv(x.data(), jl_, j_), yv(y.data(), jl_, j_), sv(scratch.data(), jl_, j_);
  const auto forward = [&](const Eigen::VectorXd&, double* ax) -> Status {
    BPQL_PETSC_TRY(Chain(xv, yv));
    scratch = w.cwiseProduct(y);
    coeff = r->gram.inverse * BeliefTranspose(scratch);
    const Eigen::VectorXd fitted = Belief(coeff);
    BPQL_RETURN_IF_ERROR(AssembledStatus());
    y = fitted;  // a copy into y's storage, which yv wraps (a move would swap it away)
    *ax = wnorm(y);
    return Status::Ok();
  };
  const auto adjoint = [&](Eigen::VectorXd* v) -> Status {
    scratch = w.cwiseProduct(y);
    BPQL_PETSC_TRY(ChainTranspose(sv, xv));
    for (std::int64_t i = 0; i < jl_; ++i) (*v)[i] = w[i] > 0.0 ? (*v)[i] / w[i] : 0.0;
    return Status::Ok();
  };
  const auto divide = [](Eigen::VectorXd* v, double by) { *v /= by; };
  BPQL_RETURN_IF_ERROR(PowerMethodModulus(options_, gamma, x, forward, adjoint, wnorm, divide, r));
  r->seconds_modulus = Seconds(modulus_start);
  return Status::Ok();
}

Status PetscEngine::SlepcModulus(Eigen::VectorXd* start, VerifyResult* r) {
  const Eigen::VectorXd& w = *weights_;
  const Eigen::MatrixXd& gram_inverse = r->gram.inverse;
  const double gamma = gamma_;
  Eigen::VectorXd root(jl_), root_inverse(jl_), u(jl_), t(jl_);
  for (std::int64_t i = 0; i < jl_; ++i) {
    root[i] = std::sqrt(std::max(0.0, w[i]));
    root_inverse[i] = w[i] > 0.0 ? 1.0 / root[i] : 0.0;
  }
  *start = start->cwiseProduct(root);
  WrappedVec uv(u.data(), jl_, j_), tv(t.data(), jl_, j_);
  const auto mult = [&](Vec z, Vec y) -> PetscErrorCode {  // y = C z
    const PetscScalar* in = nullptr;
    PetscCall(VecGetArrayRead(z, &in));
    for (std::int64_t i = 0; i < jl_; ++i) u[i] = root_inverse[i] * in[i];
    PetscCall(VecRestoreArrayRead(z, &in));
    PetscCall(Chain(uv, tv));
    t = w.cwiseProduct(t);
    const Eigen::VectorXd fitted = Belief(gram_inverse * BeliefTranspose(t));
    PetscScalar* out = nullptr;
    PetscCall(VecGetArray(y, &out));
    for (std::int64_t i = 0; i < jl_; ++i) out[i] = gamma * root[i] * fitted[i];
    PetscCall(VecRestoreArray(y, &out));
    return 0;
  };
  const auto transpose = [&](Vec y, Vec z) -> PetscErrorCode {  // z = Cᵀ y
    const PetscScalar* in = nullptr;
    PetscCall(VecGetArrayRead(y, &in));
    for (std::int64_t i = 0; i < jl_; ++i) u[i] = root[i] * in[i];
    PetscCall(VecRestoreArrayRead(y, &in));
    const Eigen::VectorXd fitted = Belief(gram_inverse * BeliefTranspose(u));
    t = w.cwiseProduct(fitted);
    PetscCall(ChainTranspose(tv, uv));
    PetscScalar* out = nullptr;
    PetscCall(VecGetArray(z, &out));
    for (std::int64_t i = 0; i < jl_; ++i) out[i] = gamma * root_inverse[i] * u[i];
    PetscCall(VecRestoreArray(z, &out));
    return 0;
  };
  SlepcSingularValue found;
  BPQL_RETURN_IF_ERROR(
      SlepcLargestSingularValue(jl_, j_, mult, transpose, start->data(), options_.slepc_tolerance, &found));
  r->contraction.modulus = found.value;
  r->contraction.bounded = true;
  r->modulus_exact = false;
  r->modulus_method = found.method;
  r->modulus_iterations = found.iterations;
  r->modulus_change = found.tolerance;
  if (rank_ == 0 && std::getenv("BPQL_VERIFY_TIMING") != nullptr)
    fmt::print(stderr, "petsc modulus: {}, {} iterations, {} products with C and C^T, tolerance {:.1e}\n",
               found.method, found.iterations, found.products, found.tolerance);
  return Status::Ok();
}

}  // namespace bpql::petsc_engine_detail
