// Exact (soft) policy evaluation on the augmented MDP: V̄ and Q̄ of the contract.
#pragma once

#include "bpql/delay/augmented.hpp"
#include "bpql/operators/stationary.hpp"

namespace bpql {

struct LinearSolveOptions {
  SolveMethod method = SolveMethod::kAuto;
  std::int64_t direct_limit = 1000;    // kAuto factorises up to this many unknowns (LU fill grows fast on augmented chains)
  double tolerance = 1e-14;            // iterative: relative residual ||b - Ax|| / ||b||
  int max_iterations = 100000;
};

struct AugmentedEvaluation {
  Eigen::VectorXd values;      // V̄ (j)
  RowMatrix q;                 // Q̄ (j x m)
  Eigen::VectorXd soft_reward; // R̄_π^soft (j)
  SolveMethod method_used = SolveMethod::kDirect;
  int iterations = 0;
  double bellman_residual = 0.0;  // ||V̄ - (R̄_π^soft + γ P̄_π V̄)||_∞
};

/// R̄_π^soft(s̄) = sum_a π̄(a|s̄) (R̄(s̄, a) - alpha log π̄(a|s̄)).
Eigen::VectorXd SoftPolicyReward(const RowMatrix& augmented_rewards, const RowMatrix& policy, double alpha);

/// Solves (I - γ P̄_π) V̄ = R̄_π^soft and sets Q̄(s̄, a) = R̄(s̄, a) + γ (P̄_a V̄)(s̄), so that
/// V̄(s̄) = sum_a π̄(a|s̄)(Q̄(s̄, a) - alpha log π̄(a|s̄)). alpha = 0 is ordinary evaluation.
Status EvaluateAugmentedPolicy(const FiniteMdp& mdp, const AugmentedSpace& space, const SparseRowMatrix& chain,
                               const RowMatrix& augmented_rewards, const RowMatrix& policy, double alpha,
                               const LinearSolveOptions& options, AugmentedEvaluation* result);

/// Solves (I - γ P) x = b for a row-stochastic sparse P, by UMFPACK or BiCGSTAB.
Status SolveDiscountedSystem(const SparseRowMatrix& p, double gamma, const Eigen::VectorXd& b,
                             const LinearSolveOptions& options, Eigen::VectorXd* x, SolveMethod* used,
                             int* iterations);

}  // namespace bpql
