#include "bpql/verify/verify_request.hpp"

#include <fmt/format.h>

#include <cmath>

#include "bpql/delay/policy.hpp"
#include "verify/verify_engine.hpp"

namespace bpql {

VerifyEngine ChooseVerifyEngine(const AugmentedSpace& space, const VerifyOptions& options) {
  if (options.engine != VerifyEngine::kAuto) return options.engine;
  return space.delay() >= 1 && space.size() > options.explicit_limit ? VerifyEngine::kMatrixFree
                                                                      : VerifyEngine::kExplicit;
}

MemoryEstimate EstimateVerifyMemory(const FiniteMdp& mdp, const AugmentedSpace& space, VerifyEngine engine) {
  return EstimateVerifyMemory(mdp.MaxBranching(), space, engine);
}

MemoryEstimate EstimateVerifyMemory(int max_branching, const AugmentedSpace& space, VerifyEngine engine) {
  return EstimateVerifyMemory(max_branching, space, engine, VerifyOptions{});
}

MemoryEstimate EstimateVerifyMemory(int max_branching, const AugmentedSpace& space, VerifyEngine engine,
                                    const VerifyOptions& options) {
  // kAuto has never been chosen here: it counts as the explicit engine, the reference.
  return FindVerifyEngine(engine == VerifyEngine::kAuto ? VerifyEngine::kExplicit : engine)
      .estimate_memory(max_branching, space, options);
}

WeightKind ParseWeightKind(const std::string& text) {
  if (text == "stationary") return WeightKind::kStationary;
  if (text == "uniform") return WeightKind::kUniform;
  return WeightKind::kFile;
}

Status ValidateVerifyOptions(const VerifyOptions& o) {
  auto unit_interval = [](double x) { return std::isfinite(x) && x > 0.0 && x < 1.0; };
  if (o.engine != VerifyEngine::kAuto) BPQL_RETURN_IF_ERROR(FindVerifyEngine(o.engine).takes_delay(o.delay));
  if (o.petsc_operators != PetscOperators::kShell && o.engine != VerifyEngine::kPetsc)
    return Status::InvalidArgument("--petsc-operators: only with --engine petsc");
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
  if (!unit_interval(o.slepc_tolerance))
    return Status::InvalidArgument(fmt::format("SLEPc tolerance {} is not in (0, 1)", o.slepc_tolerance));
  if (o.petsc_modulus != PetscModulus::kPower && o.engine != VerifyEngine::kPetsc)
    return Status::InvalidArgument("--petsc-modulus: only with --engine petsc");
  if (o.explicit_limit < 0)
    return Status::InvalidArgument(fmt::format("--explicit-limit: {} is negative", o.explicit_limit));
  if (o.solve.direct_limit < 0)
    return Status::InvalidArgument(fmt::format("--direct-limit: {} is negative", o.solve.direct_limit));
  if (o.stationary.direct_limit < 0)
    return Status::InvalidArgument(fmt::format("--direct-limit: {} is negative", o.stationary.direct_limit));
  return Status::Ok();
}

namespace {

// Values are bounded by (max |R| + α log m) / (1 - γ): refuse before computing when that
// bound overflows a double, rather than after producing infinities. A refusal of the input
// (exit 2), not a non-finite result (exit 3): nothing has been computed.
Status CheckValueRange(const FiniteMdp& mdp, double alpha) {
  const double reward_bound = mdp.rewards.size() > 0 ? mdp.rewards.cwiseAbs().maxCoeff() : 0.0;
  const double bound = (reward_bound + alpha * std::log(static_cast<double>(mdp.num_actions))) / (1.0 - mdp.discount);
  if (!(bound < 1e300))
    return Status::InvalidArgument(fmt::format(
        "values would overflow: (max |R| = {:.3g} + alpha log m = {:.3g}) / (1 - gamma = {:.3g}) is not a representable "
        "magnitude; rescale the rewards or alpha",
        reward_bound, alpha * std::log(static_cast<double>(mdp.num_actions)), 1.0 - mdp.discount));
  return Status::Ok();
}

// The augmented space at `delay`, the engine for it and its memory estimate against the limit.
Status SizeRequest(const VerifyOptions& options, int n, int m, int max_branching, AugmentedSpace* space,
                   VerifyEngine* engine, MemoryEstimate* memory) {
  BPQL_RETURN_IF_ERROR(AugmentedSpace::Create(n, m, options.delay, space));
  *engine = ChooseVerifyEngine(*space, options);
  *memory = EstimateVerifyMemory(max_branching, *space, *engine, options);
  return memory->Check(options.memory_limit_bytes);
}

}  // namespace

Status VerifyRequest::Create(VerifyOptions options, VerifyRequest* request) {
  BPQL_RETURN_IF_ERROR(ValidateVerifyOptions(options));
  VerifyRequest out;
  out.options_ = std::move(options);
  out.created_ = true;
  *request = std::move(out);
  return Status::Ok();
}

Status VerifyRequest::CheckSize(int num_states, int num_actions, int max_branching) const {
  AugmentedSpace space;
  VerifyEngine engine;
  MemoryEstimate memory;
  return SizeRequest(options_, num_states, num_actions, max_branching, &space, &engine, &memory);
}

Status VerifyRequest::SetMdp(const FiniteMdp& mdp) {
  if (!created_) return Status::InvalidArgument("verify request: SetMdp before Create");
  BPQL_RETURN_IF_ERROR(
      SizeRequest(options_, mdp.num_states, mdp.num_actions, mdp.MaxBranching(), &space_, &engine_, &memory_));
  mdp_ = &mdp;
  policy_ = nullptr;
  policy_generated_ = false;
  return Status::Ok();
}

Status VerifyRequest::SetPolicy(const RowMatrix& policy) {
  if (mdp_ == nullptr) return Status::InvalidArgument("verify request: SetPolicy before SetMdp");
  BPQL_RETURN_IF_ERROR(ValidatePolicy(policy, space_, "policy"));
  if (options_.weight_kind == WeightKind::kFile && options_.file_weights.size() != space_.size())
    return Status::InvalidArgument(fmt::format("{}: {} weights for {} augmented states", options_.weight_source,
                                               options_.file_weights.size(), space_.size()));
  BPQL_RETURN_IF_ERROR(CheckValueRange(*mdp_, options_.alpha));
  policy_ = &policy;
  policy_first_ = 0;
  policy_whole_ = true;
  policy_generated_ = false;
  return Status::Ok();
}

Status VerifyRequest::SetPolicyRows(const RowMatrix& rows, std::int64_t first) {
  if (mdp_ == nullptr) return Status::InvalidArgument("verify request: SetPolicyRows before SetMdp");
  if (engine_ != VerifyEngine::kPetsc || !split_results_)
    return Status::InvalidArgument("verify request: policy rows alone are for the petsc engine with split results");
  const int m = space_.num_actions();
  if (first < 0 || rows.cols() != m || rows.rows() > space_.size() - first)
    return Status::InvalidArgument(fmt::format("policy: rows {}..{} of {} columns do not fit {}x{} (n*m^d rows, m columns)",
                                               first, first + rows.rows(), rows.cols(), space_.size(), m));
  for (std::int64_t r = 0; r < rows.rows(); ++r) {
    double sum = 0.0;
    for (int a = 0; a < m; ++a) {
      const double p = rows(r, a);
      if (!std::isfinite(p) || p < 0.0)
        return Status::InvalidArgument(
            fmt::format("policy: probabilities[{}][{}] = {} is negative or not finite", first + r, a, p));
      sum += p;
    }
    if (std::abs(sum - 1.0) > kStochasticTolerance)
      return Status::InvalidArgument(fmt::format("policy: probabilities[{}] (augmented state {}) sums to {:.17g}, not 1",
                                                 first + r, space_.Describe(first + r), sum));
  }
  if (options_.weight_kind == WeightKind::kFile && options_.file_weights.size() != space_.size())
    return Status::InvalidArgument(fmt::format("{}: {} weights for {} augmented states", options_.weight_source,
                                               options_.file_weights.size(), space_.size()));
  BPQL_RETURN_IF_ERROR(CheckValueRange(*mdp_, options_.alpha));
  policy_ = &rows;
  policy_first_ = first;
  policy_whole_ = false;
  policy_generated_ = false;
  return Status::Ok();
}

Status VerifyRequest::SetGeneratedPolicy(const GeneratedPolicy& policy) {
  if (mdp_ == nullptr) return Status::InvalidArgument("verify request: SetGeneratedPolicy before SetMdp");
  if (engine_ != VerifyEngine::kPetsc || !split_results_)
    return Status::InvalidArgument("verify request: a generated policy is for the petsc engine with split results");
  if (policy.softmax)
    if (Status t = CheckSoftmaxTemperature(policy.temperature); !t.ok()) return Status::InvalidArgument("policy: " + t.message());
  if (options_.weight_kind == WeightKind::kFile && options_.file_weights.size() != space_.size())
    return Status::InvalidArgument(fmt::format("{}: {} weights for {} augmented states", options_.weight_source,
                                               options_.file_weights.size(), space_.size()));
  BPQL_RETURN_IF_ERROR(CheckValueRange(*mdp_, options_.alpha));
  policy_ = nullptr;
  policy_first_ = 0;
  policy_whole_ = false;
  policy_generated_ = true;
  generated_policy_ = policy;
  return Status::Ok();
}

Status BuildVerifyRequest(const FiniteMdp& mdp, const RowMatrix& policy, VerifyOptions options,
                          VerifyRequest* request) {
  VerifyRequest out;
  BPQL_RETURN_IF_ERROR(VerifyRequest::Create(std::move(options), &out));
  BPQL_RETURN_IF_ERROR(out.SetMdp(mdp));
  BPQL_RETURN_IF_ERROR(out.SetPolicy(policy));
  *request = std::move(out);
  return Status::Ok();
}

}  // namespace bpql
