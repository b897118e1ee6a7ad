// RunVerify: a complete request handed to the engine it chose, phase by phase (the phases and
// the registry are in verify_engine.hpp), and the bpql-verify/1 result: its checks, JSON and report.
#include "bpql/verify/verify.hpp"
#include "bpql/support/file_io.hpp"

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>

#include "bpql/support/json_stream.hpp"
#include "bpql/io/mdp_io.hpp"
#include "bpql/support/parallel.hpp"
#include "bpql/delay/policy.hpp"
#include "support/seconds.hpp"
#include "verify/verify_engine.hpp"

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

namespace {

// Records the time of a phase the engine labels, and prints it on stderr as progress when
// asked (or when BPQL_VERIFY_TIMING is set).
class PhaseClock {
 public:
  PhaseClock(const VerifyEnginePhases& engine, bool progress, bool timing_lines)
      : engine_(engine), progress_(progress || (timing_lines && Enabled())) {}
  static bool Enabled() {
    static const bool enabled = std::getenv("BPQL_VERIFY_TIMING") != nullptr;
    return enabled;
  }
  void End(VerifyPhase phase, VerifyResult* result) {
    const char* label = engine_.PhaseLabel(phase);
    if (label == nullptr) return;
    const double seconds = Seconds(since_);
    result->phase_seconds.emplace_back(label, seconds);
    if (progress_) std::fprintf(stderr, "bpql verify: %-30s done in %8.3f s\n", label, seconds);
    since_ = std::chrono::steady_clock::now();
  }

 private:
  const VerifyEnginePhases& engine_;
  bool progress_;
  std::chrono::steady_clock::time_point since_ = std::chrono::steady_clock::now();
};

// What the parallel runtime did, after the phase lines of an engine that times its phases.
void PrintParallelCounters(const std::string& threads) {
  const ParallelCounters pc = GetParallelCounters();
  std::fprintf(stderr,
               "bpql verify: %s: %lld shared loops (%lld alone during %lld fall-backs and %lld probes), chunks %lld by "
               "workers and "
               "%lld by the caller, %lld blocking waits\n",
               threads.c_str(), static_cast<long long>(pc.loops), static_cast<long long>(pc.solo_loops),
               static_cast<long long>(pc.fallbacks), static_cast<long long>(pc.solo_probes),
               static_cast<long long>(pc.worker_chunks),
               static_cast<long long>(pc.caller_chunks), static_cast<long long>(pc.blocked_waits));
}

}  // namespace

Status RunVerify(const VerifyRequest& request, VerifyResult* result) {
  const auto start = std::chrono::steady_clock::now();
  if (!request.complete()) return Status::InvalidArgument("verify request: no policy (VerifyRequest::SetPolicy)");
  const VerifyOptions& options = request.options();
  const ScopedParallelThreads threads(options.threads);  // this request's own count, for this call
  ParallelThreads();  // settles the process default (and keeps Eigen's own threads off) up front
  const VerifyEngineEntry& entry = FindVerifyEngine(request.engine());
  const std::unique_ptr<VerifyEnginePhases> engine = entry.create(request);
  VerifyResult out;
  out.space = request.space();
  out.gamma = request.mdp().discount;
  out.alpha = options.alpha;
  out.engine = entry.name;
  out.threads = engine->DescribeThreads();
  out.weight_source = options.weight_source;
  PhaseClock clock(*engine, options.progress, options.timing_lines);
  BPQL_RETURN_IF_ERROR(engine->Prepare(&out));
  clock.End(VerifyPhase::kPrepare, &out);
  BPQL_RETURN_IF_ERROR(engine->StationaryLaw(&out));
  clock.End(VerifyPhase::kStationary, &out);
  // An engine with split results chose its rows of the weights itself.
  if (!out.rows_split)
    out.weights = ProjectionWeights(options.weight_kind, out.stationary.distribution, options.file_weights);
  BPQL_RETURN_IF_ERROR(engine->BeliefStream(&out));
  clock.End(VerifyPhase::kBeliefStream, &out);
  BPQL_RETURN_IF_ERROR(engine->BetaValues(&out));
  clock.End(VerifyPhase::kBetaValues, &out);
  BPQL_RETURN_IF_ERROR(engine->Evaluation(&out));
  clock.End(VerifyPhase::kEvaluation, &out);
  BPQL_RETURN_IF_ERROR(engine->BetaQProjected(&out));
  clock.End(VerifyPhase::kBetaQProjected, &out);
  const auto sampled_start = std::chrono::steady_clock::now();
  BPQL_RETURN_IF_ERROR(engine->BetaQSampled(&out));
  out.seconds_sampled = Seconds(sampled_start);
  clock.End(VerifyPhase::kBetaQSampled, &out);
  BPQL_RETURN_IF_ERROR(engine->Contraction(&out));
  clock.End(VerifyPhase::kContraction, &out);
  BPQL_RETURN_IF_ERROR(engine->Residuals(&out));
  clock.End(VerifyPhase::kResiduals, &out);
  if (PhaseClock::Enabled() && options.timing_lines && !out.phase_seconds.empty()) PrintParallelCounters(out.threads);
  out.seconds_total = Seconds(start);
  BPQL_RETURN_IF_ERROR(CheckVerifyResultFinite(out));
  *result = std::move(out);
  return Status::Ok();
}

Status RunVerify(const FiniteMdp& mdp, const RowMatrix& policy, const VerifyOptions& options, VerifyResult* result) {
  VerifyRequest request;
  BPQL_RETURN_IF_ERROR(BuildVerifyRequest(mdp, policy, options, &request));
  return RunVerify(request, result);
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
      {"modulus_method", r.modulus_method},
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

// A j-sized array of split results, gathered piece by piece (VerifyResult::split_rows) and
// written as WriteJsonNumbers (width 1) or WriteJsonRows (width m) write the whole array.
void WriteSplitArray(std::ostream& out, const VerifyResult& r, int which, int width) {
  fmt::memory_buffer buf;
  buf.push_back('[');
  bool first = true;
  r.split_rows(r, which, [&](const double* data, std::int64_t rows) {
    for (std::int64_t i = 0; i < rows; ++i) {
      if (!first) {
        if (width == 1) buf.push_back(',');
        else buf.append(std::string_view(",\n"));
      }
      first = false;
      if (width > 1) buf.push_back('[');
      for (int k = 0; k < width; ++k) {
        if (k > 0) buf.push_back(',');
        AppendJsonNumber(data[i * width + k], &buf);
      }
      if (width > 1) buf.push_back(']');
      if (buf.size() > (1 << 16)) {
        out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
        buf.clear();
      }
    }
  });
  buf.push_back(']');
  out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
}

// The arrays of the document, in the order they are written.
std::vector<JsonMemberWriter> VerifyArrayWriters(const VerifyResult& r) {
  const auto numbers = [](const Eigen::VectorXd& v) { return [&v](std::ostream& o) { WriteJsonNumbers(o, v); }; };
  const auto rows = [](const auto& x) { return [&x](std::ostream& o) { WriteJsonRows(o, x); }; };
  std::vector<JsonMemberWriter> writers = {{"beta_values", numbers(r.beta_values.direct)},
                                           {"beta_values_least_squares", numbers(r.beta_values_least_squares)},
                                           {"beta_q_projected", rows(r.beta_q_projected.direct)},
                                           {"beta_q_sampled", rows(r.beta_q_sampled.q)},
                                           {"beta_q_sampled_weight", rows(r.beta_q_sampled.weight)}};
  if (r.rows_split && r.split_rows != nullptr) {
    const int m = r.space.num_actions();
    const auto split = [&r](int which, int width) {
      return [&r, which, width](std::ostream& o) { WriteSplitArray(o, r, which, width); };
    };
    writers.emplace_back("stationary", split(VerifyResult::kSplitStationary, 1));
    writers.emplace_back("augmented_values", split(VerifyResult::kSplitValues, 1));
    writers.emplace_back("augmented_q", split(VerifyResult::kSplitQ, m));
  } else {
    writers.emplace_back("stationary", numbers(r.stationary.distribution));
    writers.emplace_back("augmented_values", numbers(r.augmented.values));
    writers.emplace_back("augmented_q", rows(r.augmented.q));
  }
  return writers;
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

Status StageVerifyResult(StagedOutputs* outputs, const std::string& path, const FiniteMdp& mdp, const VerifyResult& r,
                         const nlohmann::json& additions) {
  BPQL_RETURN_IF_ERROR(CheckVerifyResultFinite(r));
  nlohmann::json head = VerifyScalarsJson(mdp, r);
  for (const auto& [key, value] : additions.items()) head[key] = value;
  return outputs->Stage(path, [head = std::move(head), tail = VerifyArrayWriters(r)](std::ostream& out) {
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
                   r.rows_split ? r.rho_min : st.distribution.minCoeff(),
                   r.rows_split ? r.rho_max : st.distribution.maxCoeff(), st.classes.num_closed_classes(),
                   st.classes.num_transient);
  if (st.irreducible) {
    // Proposition 3.2 is about the stationary weights: say which weights the projection uses.
    if (r.weight_source == "stationary")
      o += "  irreducible: yes (one closed class, rho > 0): Proposition 3.2 applies to the projection below\n";
    else
      o += fmt::format("  irreducible: yes (one closed class, rho > 0): Proposition 3.2 holds for the stationary weights;\n"
                       "    the projection below uses the {} weights, about which it says nothing\n",
                       PrintableText(r.weight_source));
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
  o += fmt::format("  V-bar ranges over [{:.6g}, {:.6g}]\n", r.rows_split ? r.values_min : r.augmented.values.minCoeff(),
                   r.rows_split ? r.values_max : r.augmented.values.maxCoeff());
  o += fmt::format("\nBelief projection: Gram B'DB rank {} of {}, condition {:.3g}\n", r.gram.rank, sp.num_states(),
                   r.gram.condition);
  const auto& c = r.contraction;
  if (!r.modulus_exact && r.modulus_method == "power")
    o += fmt::format("  (power method, {} iterations, last relative change {:.1e}: a lower bound; {:.3f} s)\n",
                     r.modulus_iterations, r.modulus_change, r.seconds_modulus);
  else if (!r.modulus_exact)
    o += fmt::format("  ({}, {} iterations, tolerance {:.1e}; {:.3f} s)\n", r.modulus_method, r.modulus_iterations,
                     r.modulus_change, r.seconds_modulus);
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
