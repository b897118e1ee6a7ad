#include "bpql/verify/verify.hpp"
#include "bpql/support/file_io.hpp"

#include <fmt/format.h>

#include <chrono>
#include <cmath>

#include "bpql/support/json_stream.hpp"
#include "bpql/io/mdp_io.hpp"
#include "bpql/support/parallel.hpp"
#include "bpql/delay/policy.hpp"
#include "support/seconds.hpp"

namespace bpql {

namespace {


nlohmann::json VectorJson(const Eigen::VectorXd& v) {
  nlohmann::json a = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

template <typename Matrix>
nlohmann::json MatrixJson(const Matrix& x) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index k = 0; k < x.cols(); ++k) {
      const double v = x(i, k);
      if (std::isfinite(v)) row.push_back(v);
      else row.push_back(nullptr);
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

nlohmann::json NumberOrNull(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

}  // namespace

VerifyEngine ChooseVerifyEngine(const AugmentedSpace& space, const VerifyOptions& options) {
  if (options.engine != VerifyEngine::kAuto) return options.engine;
  return space.delay() >= 1 && space.size() > options.explicit_limit ? VerifyEngine::kMatrixFree
                                                                      : VerifyEngine::kExplicit;
}

MemoryEstimate EstimateVerifyMemory(const FiniteMdp& mdp, const AugmentedSpace& space, VerifyEngine engine) {
  return EstimateVerifyMemory(mdp.MaxBranching(), space, engine);
}

MemoryEstimate EstimateVerifyMemory(int max_branching, const AugmentedSpace& space, VerifyEngine engine) {
  const double j = static_cast<double>(space.size());
  const double n = space.num_states(), m = space.num_actions();
  const double threads = std::max(1, ParallelThreads());
  // Dense n x n work, alive together at the peak: the Gram matrix G and the m blocks G_a,
  // their pseudo-inverses (G⁺, (G⁺)^½, the eigen-solver's vectors and workspace: 4 n² each),
  // the LU of I - γ G⁺M and M itself, the modulus' eigen-solver (complex, 4 n²); the
  // matrix-free belief stream adds one partial G_a per action and thread.
  const double dense_nn = 8.0 * n * n * (5.0 + 5.0 * m + 3.0 + 4.0 + (engine == VerifyEngine::kMatrixFree ? threads * m : 0.0));
  if (engine == VerifyEngine::kMatrixFree) {
    // Bytes per augmented state at the peak (the projected beta-Q solve): j x m arrays for the
    // policy, R̄, Q̄, one work array and the k-column trees (2m), j-vectors for ρ, the weights,
    // H, R̄soft, V̄, V_Q, the two one-column trees and the class labels (4 bytes).
    const double per_state = 8.0 * (6.0 * m + 8.0) + 4.0;
    MemoryEstimate e;
    e.bytes = SaturatedBytes(j * per_state + dense_nn);
    e.breakdown = fmt::format("matrix-free, j = {} augmented states at {:.0f} bytes each, dense n x n work {}", space.size(),
                              per_state, FormatBytes(SaturatedBytes(dense_nn)));
    return e;
  }
  const double b = std::max(1, max_branching);
  const double nnz = j * m * b;
  const double dense_jn = j * n * 8.0;
  const double belief = dense_jn;
  const double chain = nnz * 12.0 + j * 4.0;
  const double per_action = 3.0 * j * m * 8.0;            // policy, R̄, Q̄
  const double work = 5.0 * dense_jn + m * dense_jn;      // P̄B, Y, DB, moved/πB and the m weighted solves
  const double lu = nnz * 16.0 * 30.0;                    // sparse LU with a 30x fill allowance
  MemoryEstimate e;
  e.bytes = SaturatedBytes(belief + chain + per_action + work + lu + dense_nn);
  e.breakdown = fmt::format(
      "j = {} augmented states: belief matrix {}, augmented chain {}, work arrays {}, sparse LU {}, dense n x n work {}",
      space.size(), FormatBytes(SaturatedBytes(belief)), FormatBytes(SaturatedBytes(chain)),
      FormatBytes(SaturatedBytes(per_action + work)), FormatBytes(SaturatedBytes(lu)), FormatBytes(SaturatedBytes(dense_nn)));
  return e;
}

Status ValidateVerifyOptions(const VerifyOptions& o) {
  auto unit_interval = [](double x) { return std::isfinite(x) && x > 0.0 && x < 1.0; };
  if (o.delay < 0) return Status::InvalidArgument(fmt::format("--delay: {} is negative", o.delay));
  if (!std::isfinite(o.alpha) || o.alpha < 0.0)
    return Status::InvalidArgument(fmt::format("--alpha: {} must be finite and >= 0", o.alpha));
  if (!unit_interval(o.iteration.tolerance))
    return Status::InvalidArgument(fmt::format("--tolerance: {} is not in (0, 1)", o.iteration.tolerance));
  if (o.iteration.max_iterations <= 0)
    return Status::InvalidArgument(fmt::format("--max-iterations: {} must be positive", o.iteration.max_iterations));
  if (!unit_interval(o.krylov_tolerance))
    return Status::InvalidArgument(fmt::format("--krylov-tolerance: {} is not in (0, 1)", o.krylov_tolerance));
  if (o.krylov_max_iterations <= 0)
    return Status::InvalidArgument(fmt::format("Krylov iteration cap {} must be positive", o.krylov_max_iterations));
  if (o.modulus_iterations <= 0)
    return Status::InvalidArgument(fmt::format("--modulus-iterations: {} must be positive", o.modulus_iterations));
  if (!unit_interval(o.modulus_tolerance))
    return Status::InvalidArgument(fmt::format("modulus tolerance {} is not in (0, 1)", o.modulus_tolerance));
  if (o.explicit_limit < 0)
    return Status::InvalidArgument(fmt::format("--explicit-limit: {} is negative", o.explicit_limit));
  if (o.solve.direct_limit < 0)
    return Status::InvalidArgument(fmt::format("--direct-limit: {} is negative", o.solve.direct_limit));
  if (o.stationary.direct_limit < 0)
    return Status::InvalidArgument(fmt::format("--direct-limit: {} is negative", o.stationary.direct_limit));
  return Status::Ok();
}

namespace {

// NonFinite naming the first non-finite entry of `x`, if any.
template <typename Matrix>
Status FirstNonFinite(const Matrix& x, const char* name) {
  for (Eigen::Index i = 0; i < x.rows(); ++i)
    for (Eigen::Index k = 0; k < x.cols(); ++k)
      if (!std::isfinite(x(i, k)))
        return Status::NonFinite(x.cols() == 1 ? fmt::format("{}[{}] is {} (not finite)", name, i, x(i, k))
                                               : fmt::format("{}[{}][{}] is {} (not finite)", name, i, k, x(i, k)));
  return Status::Ok();
}

Status CheckScalar(double x, const char* name) {
  return std::isfinite(x) ? Status::Ok() : Status::NonFinite(fmt::format("{} is {} (not finite)", name, x));
}

// Values are bounded by (max |R| + α log m) / (1 - γ): refuse before computing when that
// bound overflows a double, rather than after producing infinities.
Status CheckValueRange(const FiniteMdp& mdp, double alpha) {
  const double reward_bound = mdp.rewards.size() > 0 ? mdp.rewards.cwiseAbs().maxCoeff() : 0.0;
  const double bound = (reward_bound + alpha * std::log(static_cast<double>(mdp.num_actions))) / (1.0 - mdp.discount);
  if (!(bound < 1e300))
    return Status::NonFinite(fmt::format(
        "values would overflow: (max |R| = {:.3g} + alpha log m = {:.3g}) / (1 - gamma = {:.3g}) is not a representable "
        "magnitude; rescale the rewards or alpha",
        reward_bound, alpha * std::log(static_cast<double>(mdp.num_actions)), 1.0 - mdp.discount));
  return Status::Ok();
}

}  // namespace

Status CheckVerifyResultFinite(const VerifyResult& r) {
  BPQL_RETURN_IF_ERROR(FirstNonFinite(r.stationary.distribution, "stationary"));
  BPQL_RETURN_IF_ERROR(FirstNonFinite(r.weights, "weights"));
  BPQL_RETURN_IF_ERROR(FirstNonFinite(r.augmented.values, "augmented_values"));
  BPQL_RETURN_IF_ERROR(FirstNonFinite(r.augmented.q, "augmented_q"));
  BPQL_RETURN_IF_ERROR(FirstNonFinite(r.beta_values.direct, "beta_values"));
  BPQL_RETURN_IF_ERROR(FirstNonFinite(r.beta_q_projected.direct, "beta_q_projected"));
  const SampledBetaQ& sq = r.beta_q_sampled;
  for (Eigen::Index s = 0; s < sq.q.rows(); ++s)
    for (Eigen::Index a = 0; a < sq.q.cols(); ++a)
      if (sq.weight(s, a) > 0.0 && !std::isfinite(sq.q(s, a)))
        return Status::NonFinite(fmt::format("beta_q_sampled[{}][{}] is {} (not finite) where its weight is {}", s, a,
                                             sq.q(s, a), sq.weight(s, a)));
  BPQL_RETURN_IF_ERROR(CheckScalar(r.residual_w_norm, "residual_w_norm"));
  BPQL_RETURN_IF_ERROR(CheckScalar(r.projection_w_error, "projection_w_error"));
  BPQL_RETURN_IF_ERROR(CheckScalar(r.contraction.spectral_radius, "contraction.spectral_radius"));
  // An unbounded modulus (weights with zeros) is a finding, reported as such, not a failure.
  if (r.contraction.bounded) BPQL_RETURN_IF_ERROR(CheckScalar(r.contraction.modulus, "contraction.modulus"));
  return Status::Ok();
}

Status RunVerify(const FiniteMdp& mdp, const RowMatrix& policy, const VerifyOptions& options, VerifyResult* result) {
  const auto start = std::chrono::steady_clock::now();
  ParallelThreads();  // settles the thread count (and keeps Eigen's own threads off) up front
  VerifyResult out;
  BPQL_RETURN_IF_ERROR(ValidateVerifyOptions(options));
  BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, options.delay, &out.space));
  BPQL_RETURN_IF_ERROR(CheckValueRange(mdp, options.alpha));
  const VerifyEngine engine = ChooseVerifyEngine(out.space, options);
  if (engine == VerifyEngine::kMatrixFree) {
    BPQL_RETURN_IF_ERROR(RunVerifyMatrixFree(mdp, policy, options, result));
    return CheckVerifyResultFinite(*result);
  }
  BPQL_RETURN_IF_ERROR(EstimateVerifyMemory(mdp, out.space, engine).Check(options.memory_limit_bytes));
  BPQL_RETURN_IF_ERROR(ValidatePolicy(policy, out.space, "policy"));
  if (!(options.alpha >= 0.0) || !std::isfinite(options.alpha))
    return Status::InvalidArgument(fmt::format("--alpha: {} must be finite and >= 0", options.alpha));
  const AugmentedSpace& space = out.space;
  out.gamma = mdp.discount;
  out.alpha = options.alpha;

  const RowMatrix belief = BeliefMatrix(mdp, space);
  const RowMatrix rewards = AugmentedRewards(mdp, belief);
  const SparseRowMatrix chain = AugmentedChain(mdp, space, policy);
  BPQL_RETURN_IF_ERROR(StationaryDistribution(chain, options.stationary, &out.stationary));

  switch (options.weight_kind) {
    case WeightKind::kStationary: out.weights = out.stationary.distribution; break;
    case WeightKind::kUniform: out.weights = Eigen::VectorXd::Constant(space.size(), 1.0 / static_cast<double>(space.size())); break;
    case WeightKind::kFile:
      if (options.file_weights.size() != space.size())
        return Status::InvalidArgument(fmt::format("{}: {} weights for {} augmented states", options.weight_source,
                                                   options.file_weights.size(), space.size()));
      out.weights = options.file_weights;
      break;
  }
  out.weight_source = options.weight_source;

  BPQL_RETURN_IF_ERROR(
      EvaluateAugmentedPolicy(mdp, space, chain, rewards, policy, options.alpha, options.solve, &out.augmented));

  const BeliefProjection projection(belief, out.weights);
  out.gram = projection.gram_inverse();
  BPQL_RETURN_IF_ERROR(SolveBetaValues(projection, chain, mdp.discount, out.augmented.soft_reward, options.iteration,
                                       &out.beta_values));
  out.beta_values_least_squares = projection.Coefficients(out.augmented.values);
  BPQL_RETURN_IF_ERROR(SolveBetaQProjected(mdp, space, belief, rewards, policy, out.weights, options.alpha,
                                           options.iteration, &out.beta_q_projected));
  const auto sampled_start = std::chrono::steady_clock::now();
  BPQL_RETURN_IF_ERROR(
      SolveBetaQSampled(mdp, space, policy, out.stationary.distribution, options.alpha, &out.beta_q_sampled));
  out.seconds_sampled = Seconds(sampled_start);
  out.contraction = CheckContraction(projection, chain, mdp.discount, out.beta_values.m);

  out.residual_w_norm = projection.WNorm(out.augmented.values - belief * out.beta_values.direct);
  out.projection_w_error = projection.WNorm(out.augmented.values - projection.Apply(out.augmented.values));
  const RowMatrix q_residual = out.augmented.q - belief * out.beta_q_projected.direct;
  double q_sq = 0.0;
  for (Eigen::Index i = 0; i < q_residual.rows(); ++i)
    for (Eigen::Index a = 0; a < q_residual.cols(); ++a)
      q_sq += out.weights[i] * policy(i, a) * q_residual(i, a) * q_residual(i, a);
  out.q_residual_w_norm = std::sqrt(q_sq);
  out.seconds_total = Seconds(start);
  BPQL_RETURN_IF_ERROR(CheckVerifyResultFinite(out));
  *result = std::move(out);
  return Status::Ok();
}

namespace {

// Every key of the document but its arrays.
nlohmann::json VerifyScalarsJson(const FiniteMdp& mdp, const VerifyResult& r) {
  nlohmann::json doc;
  doc["format"] = "bpql-verify/1";
  doc["mdp_name"] = mdp.name;
  doc["num_states"] = r.space.num_states();
  doc["num_actions"] = r.space.num_actions();
  doc["delay"] = r.space.delay();
  doc["discount"] = r.gamma;
  doc["alpha"] = r.alpha;
  doc["augmented_states"] = r.space.size();
  doc["weights"] = r.weight_source;
  doc["irreducible"] = r.stationary.irreducible;
  doc["residual_w_norm"] = r.residual_w_norm;
  doc["projection_w_error"] = r.projection_w_error;
  doc["contraction"] = {{"gamma", r.gamma},
                        {"modulus", NumberOrNull(r.contraction.modulus)},
                        {"spectral_radius", r.contraction.spectral_radius},
                        {"bounded", r.contraction.bounded}};
  // Additions beyond the contract's minimum.
  doc["q_residual_w_norm"] = r.q_residual_w_norm;
  nlohmann::json phases = nlohmann::json::object();
  for (const auto& [name, seconds] : r.phase_seconds) phases[name] = seconds;
  doc["diagnostics"] = {
      {"seconds_by_phase", phases},
      {"engine", r.engine},
      {"modulus_exact", r.modulus_exact},
      {"modulus_power_iterations", r.modulus_iterations},
      {"modulus_last_relative_change", r.modulus_change},
      {"seconds_modulus", r.seconds_modulus},
      {"krylov_iterations", {{"stationary", r.krylov_iterations_stationary}, {"values", r.krylov_iterations_values},
                             {"beta_q_projected", r.krylov_iterations_beta_q}}},
      {"stationary_method", SolveMethodName(r.stationary.method_used)},
      {"stationary_residual_l1", r.stationary.residual_l1},
      {"closed_classes", r.stationary.classes.num_closed_classes()},
      {"transient_states", r.stationary.classes.num_transient},
      {"value_method", SolveMethodName(r.augmented.method_used)},
      {"value_bellman_residual", r.augmented.bellman_residual},
      {"gram_rank", r.gram.rank},
      {"gram_condition", NumberOrNull(r.gram.condition)},
      {"beta_values_iterations", r.beta_values.iterations},
      {"beta_values_iteration_converged", r.beta_values.converged},
      {"beta_values_iteration_difference", NumberOrNull(r.beta_values.max_difference)},
      {"beta_q_iterations", r.beta_q_projected.iterations},
      {"beta_q_iteration_converged", r.beta_q_projected.converged},
      {"beta_q_iteration_difference", NumberOrNull(r.beta_q_projected.max_difference)},
      {"beta_q_sampled_residual", r.beta_q_sampled.bellman_residual},
      {"seconds_total", r.seconds_total},
      {"seconds_beta_q_sampled", r.seconds_sampled}};
  return doc;
}

// The arrays of the document, in the order they are written.
std::vector<JsonMemberWriter> VerifyArrayWriters(const VerifyResult& r) {
  const auto numbers = [](const Eigen::VectorXd& v) { return [&v](std::ostream& o) { WriteJsonNumbers(o, v); }; };
  const auto rows = [](const auto& x) { return [&x](std::ostream& o) { WriteJsonRows(o, x); }; };
  return {{"beta_values", numbers(r.beta_values.direct)},
          {"beta_values_least_squares", numbers(r.beta_values_least_squares)},
          {"beta_q_projected", rows(r.beta_q_projected.direct)},
          {"beta_q_sampled", rows(r.beta_q_sampled.q)},
          {"beta_q_sampled_weight", rows(r.beta_q_sampled.weight)},
          {"stationary", numbers(r.stationary.distribution)},
          {"augmented_values", numbers(r.augmented.values)},
          {"augmented_q", rows(r.augmented.q)}};
}

}  // namespace

nlohmann::json VerifyResultToJson(const FiniteMdp& mdp, const VerifyResult& r) {
  nlohmann::json doc = VerifyScalarsJson(mdp, r);
  doc["stationary"] = VectorJson(r.stationary.distribution);
  doc["augmented_values"] = VectorJson(r.augmented.values);
  doc["augmented_q"] = MatrixJson(r.augmented.q);
  doc["beta_values"] = VectorJson(r.beta_values.direct);
  doc["beta_q_projected"] = MatrixJson(r.beta_q_projected.direct);
  doc["beta_q_sampled"] = MatrixJson(r.beta_q_sampled.q);
  doc["beta_values_least_squares"] = VectorJson(r.beta_values_least_squares);
  doc["beta_q_sampled_weight"] = MatrixJson(r.beta_q_sampled.weight);
  return doc;
}

Status StageVerifyResult(StagedOutputs* outputs, const std::string& path, const FiniteMdp& mdp, const VerifyResult& r) {
  BPQL_RETURN_IF_ERROR(CheckVerifyResultFinite(r));
  // Captured by value: standard output is written only at Commit.
  return outputs->Stage(path, [head = VerifyScalarsJson(mdp, r), tail = VerifyArrayWriters(r)](std::ostream& out) {
    WriteJsonObject(out, head, tail);
  });
}

Status WriteVerifyResultFile(const std::string& path, const FiniteMdp& mdp, const VerifyResult& r) {
  StagedOutputs outputs;
  BPQL_RETURN_IF_ERROR(StageVerifyResult(&outputs, path, mdp, r));
  return outputs.Commit();
}

std::string VerifyReport(const FiniteMdp& mdp, const VerifyResult& r) {
  const AugmentedSpace& sp = r.space;
  std::string o;
  o += fmt::format("BPQL exact verifier: {}\n", mdp.name.empty() ? "(unnamed MDP)" : PrintableText(mdp.name));
  o += fmt::format("  states n = {}, actions m = {}, delay d = {}, augmented states j = n*m^d = {}\n", sp.num_states(),
                   sp.num_actions(), sp.delay(), sp.size());
  o += fmt::format("  discount gamma = {}, temperature alpha = {}, projection weights: {}\n", r.gamma, r.alpha,
                   r.weight_source);
  o += fmt::format("  engine: {}, {}\n\n", r.engine, r.threads);
  const auto& st = r.stationary;
  o += "Stationary distribution of the augmented chain\n";
  o += fmt::format("  method: {}, residual ||rho P - rho||_1 = {:.2e}\n", SolveMethodName(st.method_used), st.residual_l1);
  o += fmt::format("  rho ranges over [{:.4g}, {:.4g}]; closed classes: {}; transient states: {}\n",
                   st.distribution.minCoeff(), st.distribution.maxCoeff(), st.classes.num_closed_classes(),
                   st.classes.num_transient);
  if (st.irreducible) {
    o += "  irreducible: yes (one closed class, rho > 0): Proposition 3.2 applies\n";
  } else {
    o += "  irreducible: NO";
    if (!st.classes.transient_examples.empty()) {
      o += "; transient e.g.";
      for (auto i : st.classes.transient_examples) o += fmt::format(" {}", sp.Describe(i));
    }
    o += "\n";
  }
  o += fmt::format("\nExact augmented evaluation: {}, Bellman residual {:.2e}\n", SolveMethodName(r.augmented.method_used),
                   r.augmented.bellman_residual);
  o += fmt::format("  V-bar ranges over [{:.6g}, {:.6g}]\n", r.augmented.values.minCoeff(), r.augmented.values.maxCoeff());
  o += fmt::format("\nBelief projection: Gram B'DB rank {} of {}, condition {:.3g}\n", r.gram.rank, sp.num_states(),
                   r.gram.condition);
  const auto& c = r.contraction;
  if (!r.modulus_exact)
    o += fmt::format("  (power method, {} iterations, last relative change {:.1e}: a lower bound; {:.3f} s)\n",
                     r.modulus_iterations, r.modulus_change, r.seconds_modulus);
  o += fmt::format("  ||Pi_W gamma P-bar||_W = {} (gamma = {}): {}\n",
                   c.bounded ? fmt::format("{:.12g}", c.modulus) : std::string("unbounded"), r.gamma,
                   c.bounded && c.modulus <= r.gamma * (1 + 1e-10) ? "a gamma-contraction" : "NOT a gamma-contraction");
  o += fmt::format("  spectral radius of Pi_W gamma P-bar = {:.12g}\n", c.spectral_radius);
  o += fmt::format("  projected iteration: {} after {} iterations, |iterated - direct| = {:.2e}\n",
                   r.beta_values.converged ? "converged" : "did NOT converge", r.beta_values.iterations,
                   r.beta_values.max_difference);
  o += "\nBeta values V_beta (fixed point of the projected iteration) and the W-closest fit G+B'D V-bar\n";
  for (int s = 0; s < sp.num_states(); ++s)
    o += fmt::format("  s = {:3d}   {:>14.8f}   {:>14.8f}\n", s, r.beta_values.direct[s], r.beta_values_least_squares[s]);
  o += "\nBeta Q-values: belief projection (eq. 18) | sampled critic fixed point (eq. 24) | difference\n";
  o += fmt::format("  {:>10}", "(s, a)");
  o += fmt::format("   {:>14}   {:>14}   {:>11}\n", "projected", "sampled", "difference");
  double max_diff = 0.0;
  for (int s = 0; s < sp.num_states(); ++s)
    for (int a = 0; a < sp.num_actions(); ++a) {
      const double p = r.beta_q_projected.direct(s, a);
      const double q = r.beta_q_sampled.q(s, a);
      const bool defined = r.beta_q_sampled.defined(s, a);
      if (defined) max_diff = std::max(max_diff, std::abs(p - q));
      o += fmt::format("  ({:3d}, {:2d})   {:>14.8f}   {:>14}   {:>11}\n", s, a, p,
                       defined ? fmt::format("{:.8f}", q) : std::string("undefined"),
                       defined ? fmt::format("{:+.2e}", q - p) : std::string("-"));
    }
  o += fmt::format("  largest difference: {:.3e}\n", max_diff);
  o += "\nResiduals\n";
  o += fmt::format("  equation (11): ||V-bar - B V_beta||_W       = {:.6e}\n", r.residual_w_norm);
  o += fmt::format("  projection:    ||V-bar - Pi_W V-bar||_W     = {:.6e}\n", r.projection_w_error);
  o += fmt::format("  equation (12): ||Q-bar - B Q_beta||_(W pi)  = {:.6e}\n", r.q_residual_w_norm);
  o += fmt::format("\nTime: {:.3f} s in all, of which {:.3f} s for the sampled fixed point\n", r.seconds_total,
                   r.seconds_sampled);
  return o;
}

}  // namespace bpql
