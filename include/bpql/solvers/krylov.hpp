// Matrix-free BiCGSTAB for the nonsymmetric systems of the augmented chain,
// (I - γP̄_π)V = R and (I - P̄_πᵀ + 11ᵀ/j)ρ = 1/j, with a fixed set of work vectors
// (8 of length j) allocated once per solve.
#pragma once

#include <Eigen/Dense>
#include <functional>

#include "bpql/support/status.hpp"

namespace bpql {

using LinearOperator = std::function<void(const Eigen::VectorXd& in, Eigen::VectorXd* out)>;

struct KrylovReport {
  int iterations = 0;         // operator applications are twice this
  double relative_residual = 0.0;  // ||b - Ax|| / ||b||, recomputed at the end
};

/// Solves A x = b to relative residual `tolerance`, starting from *x (resized to b if
/// empty). Returns NotConverged with the residual reached if max_iterations run out.
Status BiCgStab(const LinearOperator& apply, const Eigen::VectorXd& b, double tolerance, int max_iterations,
                Eigen::VectorXd* x, KrylovReport* report);

/// Full (unrestarted) GMRES for small systems whose operator is expensive: one application
/// per iteration, Krylov basis of max_iterations vectors of b's size. Solves A x = b to
/// relative residual `tolerance` from *x (zero if empty).
Status Gmres(const LinearOperator& apply, const Eigen::VectorXd& b, double tolerance, int max_iterations,
             Eigen::VectorXd* x, KrylovReport* report);

}  // namespace bpql
