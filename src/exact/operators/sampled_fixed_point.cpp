#include "bpql/operators/sampled_fixed_point.hpp"

#include <fmt/format.h>

#include <cmath>

#include "bpql/delay/policy.hpp"

namespace bpql {

Status SolveBetaQSampled(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy,
                         const Eigen::VectorXd& stationary, double alpha, SampledBetaQ* result) {
  const int n = space.num_states(), m = space.num_actions(), d = space.delay();
  const Eigen::VectorXd entropy = PolicyEntropy(policy);
  // accumulated[a](s, a') = E[1{s_t = s, a_t = a} π̄(a'|s̄_{t+1})]
  // entropy_next[a](s)    = E[1{s_t = s, a_t = a} H(s̄_{t+1})]
  std::vector<Eigen::MatrixXd> accumulated(m, Eigen::MatrixXd::Zero(n, m));
  Eigen::MatrixXd entropy_next = Eigen::MatrixXd::Zero(n, m);
  Eigen::MatrixXd weight = Eigen::MatrixXd::Zero(n, m);
  if (d == 0) {
    // s̄_{t+1} = s_{t+1}: the plain soft Q fixed point weighted by ρ(s)π(a|s).
    for (int s = 0; s < n; ++s)
      for (int a = 0; a < m; ++a) {
        const double omega = stationary[s] * policy(s, a);
        if (omega == 0.0) continue;
        weight(s, a) += omega;
        for (SparseRowMatrix::InnerIterator it(mdp.P(a), s); it; ++it) {
          const int next = static_cast<int>(it.col());
          accumulated[a].row(s) += omega * it.value() * policy.row(next);
          entropy_next(s, a) += omega * it.value() * entropy[next];
        }
      }
  } else {
    // Partial beliefs β(x', a_2..a_d) = e_{x'} P_{a_2}..P_{a_d}: the belief matrix of delay d-1,
    // indexed x' m^{d-1} + (window mod m^{d-1}).
    AugmentedSpace shorter;
    BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(n, m, d - 1, &shorter));
    const RowMatrix partial = BeliefMatrix(mdp, shorter);
    const std::int64_t lead = shorter.num_windows();
    Eigen::VectorXd beta(n);
    for (std::int64_t i = 0; i < space.size(); ++i) {
      const double rho = stationary[i];
      if (rho == 0.0) continue;
      const int x = space.StateOf(i);
      const std::int64_t w = space.WindowOf(i);
      const int a1 = space.EffectiveAction(w, 0);
      const std::int64_t rest = w % lead;
      for (SparseRowMatrix::InnerIterator it(mdp.P(a1), x); it; ++it) {
        const int x_next = static_cast<int>(it.col());
        beta = partial.row(x_next * lead + rest).transpose();
        for (int a = 0; a < m; ++a) {
          const double omega = rho * policy(i, a) * it.value();
          if (omega == 0.0) continue;
          const std::int64_t next = space.Index(x_next, rest * m + a);  // s̄_{t+1}
          weight.col(a) += omega * beta;
          entropy_next.col(a) += (omega * entropy[next]) * beta;
          accumulated[a].noalias() += (omega * beta) * policy.row(next);
        }
      }
    }
  }
  return SolveBetaQSampledFromStatistics(mdp, d == 0, weight, accumulated, entropy_next, policy, alpha, result);
}

Status SolveBetaQSampledFromStatistics(const FiniteMdp& mdp, bool delay_zero, const Eigen::MatrixXd& weight,
                                       const std::vector<Eigen::MatrixXd>& accumulated,
                                       const Eigen::MatrixXd& entropy_next, const RowMatrix& policy, double alpha,
                                       SampledBetaQ* result) {
  const int n = mdp.num_states, m = mdp.num_actions;
  const double gamma = mdp.discount;
  const bool d0 = delay_zero;
  // Pairs with c(s, a) > 0 form a closed system (stationarity).
  SampledBetaQ out;
  out.weight = weight;
  out.defined = (weight.array() > 0.0);
  std::vector<int> pair_index(static_cast<std::size_t>(n) * m, -1);
  std::vector<std::pair<int, int>> pairs;
  for (int a = 0; a < m; ++a)
    for (int s = 0; s < n; ++s)
      if (out.defined(s, a)) {
        pair_index[a * n + s] = static_cast<int>(pairs.size());
        pairs.emplace_back(s, a);
      }
  const int k = static_cast<int>(pairs.size());
  // Row (s, a): Q(s,a) - γ sum_{s'',a'} K Q(s'',a') = R(s,a) + γ α E[H | s, a], with
  // K[(s,a),(s'',a')] = accumulated[a](s,a') P_a(s,s'') / c(s,a) for d >= 1, and for d = 0
  // the successor's policy depends on s'' itself.
  Eigen::MatrixXd system = Eigen::MatrixXd::Identity(k, k);
  Eigen::VectorXd rhs(k);
  for (int r = 0; r < k; ++r) {
    const auto [s, a] = pairs[r];
    const double c = weight(s, a);
    rhs[r] = mdp.rewards(s, a) + gamma * alpha * entropy_next(s, a) / c;
    for (SparseRowMatrix::InnerIterator it(mdp.P(a), s); it; ++it) {
      const int s2 = static_cast<int>(it.col());
      for (int a2 = 0; a2 < m; ++a2) {
        const double kernel = d0 ? it.value() * policy(s2, a2) : accumulated[a](s, a2) * it.value() / c;
        if (kernel == 0.0) continue;
        const int col = pair_index[a2 * n + s2];
        if (col < 0)
          return Status::NumericalError(fmt::format(
              "beta_q_sampled: pair (s={}, a={}) is reached from (s={}, a={}) but has no stationary weight; "
              "the weights are not stationary for this policy",
              s2, a2, s, a));
        system(r, col) -= gamma * kernel;
      }
    }
  }
  Eigen::PartialPivLU<Eigen::MatrixXd> lu(system);
  const Eigen::VectorXd q = lu.solve(rhs);
  out.bellman_residual = k > 0 ? (system * q - rhs).lpNorm<Eigen::Infinity>() : 0.0;
  out.q = Eigen::MatrixXd::Constant(n, m, std::nan(""));
  for (int r = 0; r < k; ++r) out.q(pairs[r].first, pairs[r].second) = q[r];
  *result = std::move(out);
  return Status::Ok();
}

}  // namespace bpql
