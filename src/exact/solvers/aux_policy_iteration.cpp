#include "bpql/solvers/aux_policy_iteration.hpp"

#include <fmt/format.h>

#include <cmath>

#include "bpql/delay/aux_belief.hpp"
#include "bpql/delay/policy.hpp"
#include "bpql/delay/simulator.hpp"
#include "bpql/operators/aux_delay.hpp"
#include "bpql/operators/stationary.hpp"

namespace bpql {

namespace {

// Rows of exp(z/α) normalised (α > 0), or uniform over each row's maximisers (α = 0).
RowMatrix ImprovedPolicy(const RowMatrix& z, double alpha) {
  RowMatrix out(z.rows(), z.cols());
  for (Eigen::Index i = 0; i < z.rows(); ++i) {
    const double top = z.row(i).maxCoeff();
    if (alpha > 0.0) {
      out.row(i) = ((z.row(i).array() - top) / alpha).exp().matrix();
    } else {
      for (Eigen::Index a = 0; a < z.cols(); ++a) out(i, a) = z(i, a) >= top - 1e-12 * (1.0 + std::abs(top)) ? 1.0 : 0.0;
    }
    out.row(i) /= out.row(i).sum();
  }
  return out;
}

}  // namespace

Status AuxPolicyIteration(const FiniteMdp& mdp, const AugmentedSpace& space, const AuxPolicyIterationOptions& options,
                          AuxPolicyIterationResult* result) {
  if (!(options.alpha >= 0.0) || !std::isfinite(options.alpha))
    return Status::InvalidArgument(fmt::format("--pi-alpha: {} must be finite and >= 0", options.alpha));
  AugmentedSpace aux;
  SparseRowMatrix aux_belief;
  BPQL_RETURN_IF_ERROR(AuxBeliefMatrix(mdp, space, options.aux_delay, &aux, &aux_belief));
  const Eigen::VectorXd law =
      options.initial_law.size() == 0 ? InitialAugmentedLaw(mdp, space, -1) : options.initial_law;
  const RowMatrix rewards = aux_belief * RowMatrix(BeliefMatrix(mdp, aux) * mdp.rewards);
  ProjectedIterationOptions iteration;
  iteration.run_iteration = false;  // the direct solves are exact
  const LinearSolveOptions solve;
  AuxPolicyIterationResult out;
  RowMatrix policy = UniformPolicy(space);
  for (int k = 1; k <= options.max_iterations; ++k) {
    const SparseRowMatrix chain = AugmentedChain(mdp, space, policy);
    StationaryResult stationary;
    BPQL_RETURN_IF_ERROR(StationaryDistribution(chain, {}, &stationary));
    Eigen::MatrixXd q;
    if (options.critic == BetaCritic::kProjected) {
      const AuxProjection projection(aux_belief, aux, stationary.distribution);
      AuxBetaQ projected;
      BPQL_RETURN_IF_ERROR(SolveAuxBetaQProjected(mdp, space, projection, rewards, policy, options.alpha, iteration,
                                                  solve, &projected));
      q = projected.direct;
    } else {
      AuxSampledQ sampled;
      BPQL_RETURN_IF_ERROR(
          SolveAuxBetaQSampled(mdp, space, aux, policy, stationary.distribution, options.alpha, solve, &sampled));
      q = sampled.q.unaryExpr([](double x) { return std::isfinite(x) ? x : 0.0; });
    }
    const RowMatrix improved = ImprovedPolicy(RowMatrix(aux_belief * q), options.alpha);
    const double change = (improved - policy).cwiseAbs().maxCoeff();
    policy = improved;
    out.iterations = k;
    if (change <= options.tolerance) {
      out.converged = true;
      break;
    }
  }
  BPQL_RETURN_IF_ERROR(ExactReturn(mdp, space, policy, options.alpha, law, &out.soft_return));
  BPQL_RETURN_IF_ERROR(ExactReturn(mdp, space, policy, 0.0, law, &out.plain_return));
  out.policy = std::move(policy);
  *result = std::move(out);
  return Status::Ok();
}

}  // namespace bpql
