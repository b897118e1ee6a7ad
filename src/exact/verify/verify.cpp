// RunVerify: a complete request handed to the engine it chose, phase by phase (the phases and
// the registry are in verify_engine.hpp), and the result's finiteness check (its document:
// verify_document.cpp; its report: verify_report.cpp).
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

}  // namespace bpql
