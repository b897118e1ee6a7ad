// `bpql verify`: every exact tabular quantity of the contract for one (MDP, delay, policy),
// and the checks of the paper's Sections 3-4 on them.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "bpql/evaluation.hpp"
#include "bpql/projection.hpp"
#include "bpql/sampled_fixed_point.hpp"
#include "bpql/stationary.hpp"

namespace bpql {

enum class WeightKind { kStationary, kUniform, kFile };

struct VerifyOptions {
  int delay = 0;
  double alpha = 0.0;
  WeightKind weight_kind = WeightKind::kStationary;
  Eigen::VectorXd file_weights;  // kFile: j non-negative numbers summing to 1
  std::string weight_source = "stationary";
  StationaryOptions stationary;
  LinearSolveOptions solve;
  ProjectedIterationOptions iteration;
  std::uint64_t memory_limit_bytes = 0;  // 0: the machine's available memory
};

struct VerifyResult {
  AugmentedSpace space;
  double gamma = 0.0, alpha = 0.0;
  std::string weight_source;
  StationaryResult stationary;
  Eigen::VectorXd weights;  // D's diagonal (ρ unless told otherwise)
  AugmentedEvaluation augmented;
  SymmetricPseudoInverse gram;
  BetaValues beta_values;
  Eigen::VectorXd beta_values_least_squares;  // G⁺BᵀD V̄, the W-closest beta values (eq. (10))
  BetaQValues beta_q_projected;
  SampledBetaQ beta_q_sampled;
  ContractionCheck contraction;
  double residual_w_norm = 0.0;       // ||V̄ - B V_β||_W, equation (11)
  double projection_w_error = 0.0;    // ||V̄ - Π_W V̄||_W
  double q_residual_w_norm = 0.0;     // ||Q̄ - B Q_β||_{W π̄}, equation (12) with Q_β projected
  double seconds_total = 0.0, seconds_sampled = 0.0;
};

/// Estimate of the memory the explicit verifier needs for this request.
MemoryEstimate EstimateVerifyMemory(const FiniteMdp& mdp, const AugmentedSpace& space);

/// Computes everything. `policy` is π̄ on `space` (ValidatePolicy must hold).
/// Refuses (ResourceExhausted) before allocating when the estimate exceeds the memory limit.
Status RunVerify(const FiniteMdp& mdp, const RowMatrix& policy, const VerifyOptions& options, VerifyResult* result);

/// The bpql-verify/1 document.
nlohmann::json VerifyResultToJson(const FiniteMdp& mdp, const VerifyResult& result);
/// A readable report for a terminal.
std::string VerifyReport(const FiniteMdp& mdp, const VerifyResult& result);

}  // namespace bpql
