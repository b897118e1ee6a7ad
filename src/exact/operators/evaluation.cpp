#include "bpql/operators/evaluation.hpp"

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/UmfPackSupport>
#include <fmt/format.h>

#include <cmath>

#include "support/parallel_ranges.hpp"

namespace bpql {

Eigen::VectorXd SoftPolicyReward(const RowMatrix& augmented_rewards, const RowMatrix& policy, double alpha) {
  Eigen::VectorXd r(policy.rows());
  // j x m logarithms: threaded, since at large d this pass is as long as a Krylov iteration.
  // Each entry is summed in one order, so the result does not depend on the threads.
  ElementwiseFor(policy.rows(), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i) {
      double v = 0.0;
      for (Eigen::Index a = 0; a < policy.cols(); ++a) {
        const double p = policy(i, a);
        if (p > 0.0) v += p * (augmented_rewards(i, a) - alpha * std::log(p));
      }
      r[i] = v;
    }
  });
  return r;
}

Status SolveDiscountedSystem(const SparseRowMatrix& p, double gamma, const Eigen::VectorXd& b,
                             const LinearSolveOptions& options, Eigen::VectorXd* x, SolveMethod* used,
                             int* iterations) {
  const Eigen::Index j = p.rows();
  SolveMethod method = options.method;
  if (method == SolveMethod::kAuto) method = j <= options.direct_limit ? SolveMethod::kDirect : SolveMethod::kIterative;
  *used = method;
  *iterations = 0;
  SparseRowMatrix identity(j, j);
  identity.setIdentity();
  if (method == SolveMethod::kDirect) {
    const Eigen::SparseMatrix<double, Eigen::ColMajor, int> a = identity - gamma * p;
    Eigen::UmfPackLU<Eigen::SparseMatrix<double, Eigen::ColMajor, int>> lu;
    lu.compute(a);
    if (lu.info() != Eigen::Success) return Status::NumericalError("(I - γP̄)V = R: sparse LU factorisation failed");
    *x = lu.solve(b);
    if (lu.info() != Eigen::Success) return Status::NumericalError("(I - γP̄)V = R: sparse solve failed");
    return Status::Ok();
  }
  const SparseRowMatrix a = identity - gamma * p;
  Eigen::BiCGSTAB<SparseRowMatrix, Eigen::DiagonalPreconditioner<double>> solver;
  solver.setTolerance(options.tolerance);
  solver.setMaxIterations(options.max_iterations);
  solver.compute(a);
  *x = solver.solve(b);
  *iterations = static_cast<int>(solver.iterations());
  if (solver.info() != Eigen::Success)
    return Status::NotConverged(fmt::format("(I - γP̄)V = R: BiCGSTAB reached {:.3g} after {} iterations (asked {:g})",
                                            solver.error(), solver.iterations(), options.tolerance));
  return Status::Ok();
}

Status EvaluateAugmentedPolicy(const FiniteMdp& mdp, const AugmentedSpace& space, const SparseRowMatrix& chain,
                               const RowMatrix& augmented_rewards, const RowMatrix& policy, double alpha,
                               const LinearSolveOptions& options, AugmentedEvaluation* result) {
  AugmentedEvaluation out;
  const double gamma = mdp.discount;
  out.soft_reward = SoftPolicyReward(augmented_rewards, policy, alpha);
  BPQL_RETURN_IF_ERROR(
      SolveDiscountedSystem(chain, gamma, out.soft_reward, options, &out.values, &out.method_used, &out.iterations));
  const Eigen::VectorXd backup = out.soft_reward + gamma * (chain * out.values);
  out.bellman_residual = (out.values - backup).lpNorm<Eigen::Infinity>();
  const int m = space.num_actions();
  out.q.resize(space.size(), m);
  RowMatrix v = out.values;  // j x 1
  RowMatrix next;
  for (int a = 0; a < m; ++a) {
    ApplyAugmentedActionTransition(mdp, space, a, v, &next);
    out.q.col(a) = augmented_rewards.col(a) + gamma * next.col(0);
  }
  *result = std::move(out);
  return Status::Ok();
}

}  // namespace bpql
