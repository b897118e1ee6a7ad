#include "bpql/solvers/policy_iteration.hpp"

#include <fmt/format.h>

#include <cmath>

#include "bpql/operators/evaluation.hpp"
#include "bpql/delay/policy.hpp"
#include "bpql/operators/projection.hpp"
#include "bpql/operators/sampled_fixed_point.hpp"
#include "bpql/delay/simulator.hpp"
#include "bpql/operators/stationary.hpp"

namespace bpql {

Status ExactReturn(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy, double alpha,
                   const Eigen::VectorXd& initial_law, double* value) {
  BPQL_RETURN_IF_ERROR(ValidatePolicy(policy, space, "policy"));
  if (initial_law.size() != space.size())
    return Status::InvalidArgument(fmt::format("initial law has {} entries, not j = {}", initial_law.size(), space.size()));
  const RowMatrix belief = BeliefMatrix(mdp, space);
  const RowMatrix rewards = AugmentedRewards(mdp, belief);
  const SparseRowMatrix chain = AugmentedChain(mdp, space, policy);
  AugmentedEvaluation eval;
  BPQL_RETURN_IF_ERROR(EvaluateAugmentedPolicy(mdp, space, chain, rewards, policy, alpha, {}, &eval));
  *value = initial_law.dot(eval.values);
  return Status::Ok();
}

double FillerReturn(const FiniteMdp& mdp, int delay, int filler_action) {
  const int n = mdp.num_states, m = mdp.num_actions;
  Eigen::VectorXd law = mdp.initial, next(n);
  double total = 0.0, discount = 1.0;
  for (int k = 0; k < delay; ++k) {
    next.setZero();
    for (int a = 0; a < m; ++a) {
      const double f = filler_action < 0 ? 1.0 / m : (a == filler_action ? 1.0 : 0.0);
      if (f == 0.0) continue;
      total += discount * f * law.dot(mdp.rewards.col(a));
      next += f * (mdp.P(a).transpose() * law);
    }
    law.swap(next);
    discount *= mdp.discount;
  }
  return total;
}

Status ReturnFromStart(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy, double alpha,
                       int filler_action, double* value) {
  double j = 0.0;
  BPQL_RETURN_IF_ERROR(ExactReturn(mdp, space, policy, alpha, InitialAugmentedLaw(mdp, space, filler_action), &j));
  *value = FillerReturn(mdp, space.delay(), filler_action) + std::pow(mdp.discount, space.delay()) * j;
  return Status::Ok();
}

namespace {

// Row-wise softmax(z/α), or uniform over the maximisers when α = 0.
RowMatrix SoftmaxRows(const RowMatrix& z, double alpha) {
  RowMatrix p(z.rows(), z.cols());
  for (Eigen::Index i = 0; i < z.rows(); ++i) {
    const double top = z.row(i).maxCoeff();
    if (alpha <= 0.0) {
      // A relative tie tolerance keeps rounding from breaking symmetric ties differently.
      const double tie = 1e-12 * (1.0 + std::abs(top));
      double ties = 0.0;
      for (Eigen::Index a = 0; a < z.cols(); ++a) ties += z(i, a) >= top - tie;
      for (Eigen::Index a = 0; a < z.cols(); ++a) p(i, a) = z(i, a) >= top - tie ? 1.0 / ties : 0.0;
      continue;
    }
    double total = 0.0;
    for (Eigen::Index a = 0; a < z.cols(); ++a) total += (p(i, a) = std::exp((z(i, a) - top) / alpha));
    p.row(i) /= total;
  }
  return p;
}

}  // namespace

Status OptimalAugmentedPolicy(const FiniteMdp& mdp, const AugmentedSpace& space, double alpha,
                              const ValueIterationOptions& options, OptimalAugmented* result) {
  if (!(alpha >= 0.0) || !std::isfinite(alpha))
    return Status::InvalidArgument(fmt::format("--alpha: {} must be finite and >= 0", alpha));
  const double gamma = mdp.discount;
  const int m = space.num_actions();
  const RowMatrix belief = BeliefMatrix(mdp, space);
  const RowMatrix rewards = AugmentedRewards(mdp, belief);
  RowMatrix v = RowMatrix::Zero(space.size(), 1), next(space.size(), 1), q(space.size(), m);
  OptimalAugmented out;
  for (int k = 1; k <= options.max_iterations; ++k) {
    for (int a = 0; a < m; ++a) {
      ApplyAugmentedActionTransition(mdp, space, a, v, &next);
      q.col(a) = rewards.col(a) + gamma * next.col(0);
    }
    double change = 0.0;
    for (Eigen::Index i = 0; i < q.rows(); ++i) {
      const double top = q.row(i).maxCoeff();
      double value = top;
      if (alpha > 0.0) value = top + alpha * std::log((q.row(i).array() - top).unaryExpr([alpha](double x) {
                                                       return std::exp(x / alpha);
                                                     }).sum());
      change = std::max(change, std::abs(value - v(i, 0)));
      v(i, 0) = value;
    }
    out.iterations = k;
    out.error_bound = change * gamma / (1.0 - gamma);
    if (out.error_bound <= options.tolerance) break;
  }
  if (out.error_bound > options.tolerance)
    return Status::NotConverged(fmt::format("value iteration: error bound {:.3g} after {} iterations",
                                            out.error_bound, out.iterations));
  for (int a = 0; a < m; ++a) {
    ApplyAugmentedActionTransition(mdp, space, a, v, &next);
    q.col(a) = rewards.col(a) + gamma * next.col(0);
  }
  out.values = v.col(0);
  out.q = q;
  out.policy = SoftmaxRows(q, alpha);
  *result = std::move(out);
  return Status::Ok();
}

const char* BetaCriticName(BetaCritic critic) {
  return critic == BetaCritic::kProjected ? "projected" : "sampled";
}

Status BpqlPolicyIteration(const FiniteMdp& mdp, const AugmentedSpace& space,
                           const BpqlPolicyIterationOptions& options, BpqlPolicyIterationResult* result) {
  if (!(options.alpha >= 0.0) || !std::isfinite(options.alpha))
    return Status::InvalidArgument(fmt::format("--alpha: {} must be finite and >= 0", options.alpha));
  RowMatrix policy = options.initial_policy.size() == 0 ? UniformPolicy(space) : options.initial_policy;
  BPQL_RETURN_IF_ERROR(ValidatePolicy(policy, space, "initial policy"));
  const Eigen::VectorXd law =
      options.initial_law.size() == 0 ? InitialAugmentedLaw(mdp, space, -1) : options.initial_law;
  const RowMatrix belief = BeliefMatrix(mdp, space);
  const RowMatrix rewards = AugmentedRewards(mdp, belief);
  BpqlPolicyIterationResult out;
  OptimalAugmented optimal;
  BPQL_RETURN_IF_ERROR(OptimalAugmentedPolicy(mdp, space, options.alpha, {}, &optimal));
  out.optimal_return = law.dot(optimal.values);

  auto evaluate = [&](const RowMatrix& pi, const SparseRowMatrix& chain, double* value) {
    AugmentedEvaluation eval;
    BPQL_RETURN_IF_ERROR(EvaluateAugmentedPolicy(mdp, space, chain, rewards, pi, options.alpha, {}, &eval));
    *value = law.dot(eval.values);
    return Status::Ok();
  };
  SparseRowMatrix chain = AugmentedChain(mdp, space, policy);
  double value = 0.0;
  BPQL_RETURN_IF_ERROR(evaluate(policy, chain, &value));
  out.returns.push_back(value);
  for (int k = 1; k <= options.max_iterations; ++k) {
    StationaryResult stationary;
    BPQL_RETURN_IF_ERROR(StationaryDistribution(chain, {}, &stationary));
    Eigen::MatrixXd beta_q;
    if (options.critic == BetaCritic::kProjected) {
      ProjectedIterationOptions iteration;
      iteration.run_iteration = false;  // the direct solve is exact
      BetaQValues projected;
      BPQL_RETURN_IF_ERROR(SolveBetaQProjected(mdp, space, belief, rewards, policy, stationary.distribution,
                                               options.alpha, iteration, &projected));
      beta_q = projected.direct;
    } else {
      SampledBetaQ sampled;
      BPQL_RETURN_IF_ERROR(
          SolveBetaQSampled(mdp, space, policy, stationary.distribution, options.alpha, &sampled));
      beta_q = sampled.q.unaryExpr([](double x) { return std::isfinite(x) ? x : 0.0; });
    }
    // Equation (23) solved exactly: π̄(·|s̄) ∝ exp(E_{b(s̄)}[Q_β(s, ·)]/α).
    const RowMatrix improved = SoftmaxRows(belief * beta_q, options.alpha);
    const double change = (improved - policy).cwiseAbs().maxCoeff();
    policy = improved;
    out.beta_q = beta_q;
    out.iterations = k;
    chain = AugmentedChain(mdp, space, policy);
    BPQL_RETURN_IF_ERROR(evaluate(policy, chain, &value));
    out.returns.push_back(value);
    if (change <= options.tolerance) {
      out.converged = true;
      break;
    }
  }
  out.policy = policy;
  out.final_return = out.returns.back();
  *result = std::move(out);
  return Status::Ok();
}

Status BpqlPolicyIterationReturn(const FiniteMdp& mdp, const AugmentedSpace& space, BetaCritic critic, double alpha,
                                 const Eigen::VectorXd& law, double* value, int* iterations) {
  BpqlPolicyIterationOptions options;
  options.critic = critic;
  options.alpha = alpha;
  options.initial_law = law;
  options.max_iterations = 100;
  BpqlPolicyIterationResult result;
  BPQL_RETURN_IF_ERROR(BpqlPolicyIteration(mdp, space, options, &result));
  if (iterations != nullptr) *iterations = result.iterations;
  return ExactReturn(mdp, space, result.policy, 0.0, law, value);
}

}  // namespace bpql
