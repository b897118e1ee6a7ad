#include "bpql/verify/aux_delay_verify.hpp"

#include <fmt/format.h>

#include <chrono>
#include <cmath>

#include "bpql/delay/aux_belief.hpp"
#include "bpql/delay/policy.hpp"

namespace bpql {

namespace {

nlohmann::json AuxNumberOrNull(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json AuxVectorJson(const Eigen::VectorXd& v) {
  nlohmann::json a = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(AuxNumberOrNull(v[i]));
  return a;
}

nlohmann::json AuxMatrixJson(const Eigen::MatrixXd& x) {
  nlohmann::json a = nlohmann::json::array();
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index k = 0; k < x.cols(); ++k) row.push_back(AuxNumberOrNull(x(i, k)));
    a.push_back(std::move(row));
  }
  return a;
}

Status CheckFinite(const Eigen::MatrixXd& x, const char* name) {
  if (!x.allFinite()) return Status::NonFinite(fmt::format("aux_delay.{}: an entry is not finite", name));
  return Status::Ok();
}

}  // namespace

Status CheckAuxDelayRequest(const VerifyRequest& request, int aux_delay, std::int64_t dense_limit) {
  const AugmentedSpace& space = request.space();
  if (aux_delay < 0 || aux_delay > space.delay())
    return Status::InvalidArgument(
        fmt::format("--aux-delay: {} is not in 0..{} (0 <= n <= --delay)", aux_delay, space.delay()));
  if (dense_limit < 0)
    return Status::InvalidArgument(fmt::format("--aux-dense-limit: {} is negative", dense_limit));
  if (request.engine() != VerifyEngine::kExplicit)
    return Status::InvalidArgument(fmt::format(
        "--aux-delay: needs the explicit engine, and j = {} runs on the {} engine (pass --engine explicit "
        "if it fits in memory)",
        space.size(), request.engine() == VerifyEngine::kPetsc ? "petsc" : "matrix-free"));
  MemoryEstimate e = EstimateAuxDelayMemory(space, aux_delay, request.mdp().MaxBranching(), dense_limit);
  e.bytes = SaturatedBytes(static_cast<double>(e.bytes) + static_cast<double>(request.memory().bytes));
  e.breakdown = "verify: " + request.memory().breakdown + "; " + e.breakdown;
  return e.Check(request.options().memory_limit_bytes);
}

Status RunAuxDelay(const VerifyRequest& request, const VerifyResult& base, int aux_delay, std::int64_t dense_limit,
                   AuxDelayResult* result) {
  BPQL_RETURN_IF_ERROR(CheckAuxDelayRequest(request, aux_delay, dense_limit));
  const ScopedParallelThreads threads(request.options().threads);
  const auto start = std::chrono::steady_clock::now();
  const FiniteMdp& mdp = request.mdp();
  const AugmentedSpace& space = request.space();
  const RowMatrix& policy = request.policy();
  const VerifyOptions& options = request.options();
  AuxDelayResult out;
  out.aux_delay = aux_delay;
  SparseRowMatrix aux_belief;
  BPQL_RETURN_IF_ERROR(AuxBeliefMatrix(mdp, space, aux_delay, &out.aux_space, &aux_belief));
  const SparseRowMatrix chain = AugmentedChain(mdp, space, policy);
  // R̄ = B R = B_n (B^(n) R), without the dense j x n belief matrix.
  const RowMatrix aux_rewards = BeliefMatrix(mdp, out.aux_space) * mdp.rewards;
  const RowMatrix rewards = aux_belief * aux_rewards;
  const AuxProjection projection(aux_belief, out.aux_space, base.weights);
  out.gram_rank = projection.gram_inverse().rank;
  out.gram_condition = projection.gram_inverse().condition;
  BPQL_RETURN_IF_ERROR(SolveAuxBetaValues(projection, chain, mdp.discount, base.augmented.soft_reward,
                                          options.iteration, options.solve, &out.values));
  BPQL_RETURN_IF_ERROR(SolveAuxBetaQProjected(mdp, space, projection, rewards, policy, options.alpha,
                                              options.iteration, options.solve, &out.q_projected));
  BPQL_RETURN_IF_ERROR(SolveAuxBetaQSampled(mdp, space, out.aux_space, policy, base.stationary.distribution,
                                            options.alpha, options.solve, &out.q_sampled));
  out.contraction = CheckAuxContraction(projection, chain, mdp.discount, out.values.m, dense_limit);
  const Eigen::VectorXd& v = base.augmented.values;
  out.residual_w_norm = WNorm(v - aux_belief * out.values.direct, base.weights);
  out.projection_w_error = WNorm(v - projection.Apply(v), base.weights);
  const RowMatrix q_residual = base.augmented.q - RowMatrix(aux_belief * out.q_projected.direct);
  out.q_residual_w_norm = WPolicyNorm(q_residual, base.weights, policy);
  BPQL_RETURN_IF_ERROR(CheckFinite(out.values.direct, "values"));
  BPQL_RETURN_IF_ERROR(CheckFinite(out.q_projected.direct, "q_projected"));
  for (Eigen::Index y = 0; y < out.q_sampled.q.rows(); ++y)
    for (Eigen::Index a = 0; a < out.q_sampled.q.cols(); ++a)
      if (out.q_sampled.defined(y, a) && !std::isfinite(out.q_sampled.q(y, a)))
        return Status::NonFinite("aux_delay.q_sampled: an entry of positive weight is not finite");
  for (double x : {out.residual_w_norm, out.projection_w_error, out.q_residual_w_norm})
    if (!std::isfinite(x)) return Status::NonFinite("aux_delay: a residual is not finite");
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  *result = std::move(out);
  return Status::Ok();
}

nlohmann::json AuxDelayJson(const AuxDelayResult& r) {
  const AuxContraction& c = r.contraction;
  nlohmann::json contraction = {{"gamma", c.check.gamma},
                                {"computed", c.computed},
                                {"modulus", c.computed ? AuxNumberOrNull(c.check.modulus) : nlohmann::json(nullptr)},
                                {"spectral_radius", c.computed ? AuxNumberOrNull(c.check.spectral_radius) : nlohmann::json(nullptr)},
                                {"bounded", c.check.bounded}};
  if (!c.computed) contraction["skipped"] = c.skipped_reason;
  return {{"aux_delay", r.aux_delay},
          {"augmented_states", r.aux_space.size()},
          {"values", AuxVectorJson(r.values.direct)},
          {"values_iterated", AuxVectorJson(r.values.iterated)},
          {"q_projected", AuxMatrixJson(r.q_projected.direct)},
          {"q_sampled", AuxMatrixJson(r.q_sampled.q)},
          {"q_sampled_weight", AuxMatrixJson(r.q_sampled.weight)},
          {"residual_w_norm", r.residual_w_norm},
          {"projection_w_error", r.projection_w_error},
          {"q_residual_w_norm", r.q_residual_w_norm},
          {"contraction", contraction},
          {"diagnostics",
           {{"gram_rank", r.gram_rank},
            {"gram_condition", AuxNumberOrNull(r.gram_condition)},
            {"values_method", SolveMethodName(r.values.method_used)},
            {"values_iterations", r.values.iterations},
            {"values_iteration_converged", r.values.converged},
            {"values_iteration_difference", AuxNumberOrNull(r.values.max_difference)},
            {"q_method", SolveMethodName(r.q_projected.method_used)},
            {"q_iterations", r.q_projected.iterations},
            {"q_iteration_converged", r.q_projected.converged},
            {"q_iteration_difference", AuxNumberOrNull(r.q_projected.max_difference)},
            {"q_sampled_residual", r.q_sampled.bellman_residual},
            {"seconds", r.seconds}}}};
}

std::string AuxDelayReport(const AuxDelayResult& r, double gamma) {
  std::string o;
  const AuxContraction& c = r.contraction;
  o += fmt::format("\nAuxiliary delay n = {}: critic on (s_(t-n), a_(t-n..t-1)), j_n = {} states (docs/aux-delay.md)\n",
                   r.aux_delay, r.aux_space.size());
  o += fmt::format("  Gram B_n'DB_n rank {} of {}, condition {:.3g}\n", r.gram_rank, r.aux_space.size(),
                   r.gram_condition);
  if (c.computed) {
    o += fmt::format("  ||Pi_n gamma P-bar||_W = {} (gamma = {}): {}; spectral radius {:.12g}\n",
                     c.check.bounded ? fmt::format("{:.12g}", c.check.modulus) : std::string("unbounded"), gamma,
                     c.check.bounded && c.check.modulus <= gamma * (1 + 1e-10) ? "a gamma-contraction"
                                                                               : "NOT a gamma-contraction",
                     c.check.spectral_radius);
  } else {
    o += fmt::format("  contraction not computed: {}\n", c.skipped_reason);
  }
  o += fmt::format("  projected iteration (V): {} after {} iterations, |iterated - direct| = {:.2e}\n",
                   r.values.converged ? "converged" : "did NOT converge", r.values.iterations, r.values.max_difference);
  o += fmt::format("  projected iteration (Q): {} after {} iterations, |iterated - direct| = {:.2e}\n",
                   r.q_projected.converged ? "converged" : "did NOT converge", r.q_projected.iterations,
                   r.q_projected.max_difference);
  double max_diff = 0.0;
  for (Eigen::Index y = 0; y < r.q_sampled.q.rows(); ++y)
    for (Eigen::Index a = 0; a < r.q_sampled.q.cols(); ++a)
      if (r.q_sampled.defined(y, a))
        max_diff = std::max(max_diff, std::abs(r.q_sampled.q(y, a) - r.q_projected.direct(y, a)));
  o += fmt::format("  largest |sampled - projected| n-beta Q difference: {:.3e}\n", max_diff);
  o += fmt::format("  ||V-bar - B_n V_n||_W = {:.6e}, ||V-bar - Pi_n V-bar||_W = {:.6e}, ||Q-bar - B_n Q_n||_(W pi) = {:.6e}\n",
                   r.residual_w_norm, r.projection_w_error, r.q_residual_w_norm);
  return o;
}

}  // namespace bpql
