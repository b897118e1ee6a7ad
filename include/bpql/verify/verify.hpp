// `bpql verify`: every exact tabular quantity of the contract for one (MDP, delay, policy),
// and the checks of the paper's Sections 3-4 on them.
#pragma once

#include <nlohmann/json.hpp>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "bpql/operators/evaluation.hpp"
#include "bpql/support/file_io.hpp"
#include "bpql/operators/projection.hpp"
#include "bpql/operators/sampled_fixed_point.hpp"
#include "bpql/operators/stationary.hpp"
#include "bpql/verify/verify_request.hpp"

namespace bpql {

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
  double seconds_total = 0.0, seconds_sampled = 0.0, seconds_modulus = 0.0;
  std::string engine = "explicit";
  std::string threads = "1 thread";  // the engine's threads and why (bpql/support/parallel.hpp)
  std::vector<std::pair<std::string, double>> phase_seconds;  // matrix-free engine: time per phase
  bool modulus_exact = true;      // false: an iterative estimate (modulus_method)
  /// How contraction.modulus was found: "dense" (the n x n eigenproblem, exact), "power" (the
  /// power method on A*A, a lower bound) or "slepc svd TYPE" (the petsc engine's SLEPc SVD of
  /// type TYPE, to its tolerance; PetscModulus::kSlepc).
  std::string modulus_method = "dense";
  int modulus_iterations = 0;     // power: its iterations (2 products each); slepc: the SVD's (SVDGetIterationNumber)
  double modulus_change = 0.0;    // power: last relative change of the estimate; slepc: the SVD's tolerance
  int krylov_iterations_stationary = 0, krylov_iterations_values = 0, krylov_iterations_beta_q = 0;
  /// The petsc engine with split results (VerifyRequest::split_results): the j-sized arrays
  /// stationary.distribution, weights, augmented.values and augmented.q hold this process's
  /// rows [rows_first, rows_first + their rows) only, and stationary.classes.closed_class_of
  /// is empty; the report's ranges come from the *_min/*_max fields (over every rank), and the
  /// document's arrays are written piece by piece through split_rows on the writing rank.
  bool rows_split = false;
  std::int64_t rows_first = 0;
  double rho_min = 0.0, rho_max = 0.0, values_min = 0.0, values_max = 0.0;
  /// With rows_split, on the writing rank while the others serve their rows: calls
  /// piece(data, rows) for consecutive pieces of one j-sized array (kSplitStationary,
  /// kSplitValues: 1 number a row; kSplitQ: m numbers a row, row-major), every rank's rows
  /// in index order, each piece at most a bounded number of numbers.
  enum SplitArray { kSplitStationary = 0, kSplitValues = 1, kSplitQ = 2 };
  void (*split_rows)(const VerifyResult& result, int which,
                     const std::function<void(const double* data, std::int64_t rows)>& piece) = nullptr;
};

/// Computes every quantity of the contract for a complete request (VerifyRequest::SetPolicy
/// done) with the engine it chose, phase by phase (the stationary law, the weights, the
/// belief stream, the beta values, the evaluation, beta Q projected and sampled, the
/// contraction, the residuals), and checks the result (CheckVerifyResultFinite).
/// InvalidArgument for an incomplete request; the engines' NumericalError / NotConverged;
/// NonFinite.
[[nodiscard]] Status RunVerify(const VerifyRequest& request, VerifyResult* result);

/// BuildVerifyRequest, then RunVerify on it. `policy` is π̄ on the augmented space of
/// `options.delay` (ValidatePolicy must hold). Refuses (ResourceExhausted) before allocating
/// when the estimate exceeds the memory limit.
[[nodiscard]] Status RunVerify(const FiniteMdp& mdp, const RowMatrix& policy, const VerifyOptions& options,
                               VerifyResult* result);

/// The bpql-verify/1 document, as a tree (convenient for small problems and for tests).
nlohmann::json VerifyResultToJson(const FiniteMdp& mdp, const VerifyResult& result);
/// Writes the same document to `path` atomically, streaming the arrays: at j ≈ 3·10^6 this is
/// a few times faster than dumping VerifyResultToJson and needs no memory beyond the result.
/// NonFinite (and nothing written) when a quantity that must be finite is not
/// (CheckVerifyResultFinite).
[[nodiscard]] Status WriteVerifyResultFile(const std::string& path, const FiniteMdp& mdp, const VerifyResult& result);
/// The same, staged among other outputs; `result` must stay alive until outputs->Commit().
[[nodiscard]] Status StageVerifyResult(StagedOutputs* outputs, const std::string& path, const FiniteMdp& mdp,
                                       const VerifyResult& result);
/// The same with the members of the object `additions` added to the document (e.g. the
/// `aux_delay` object of `bpql verify --aux-delay`); its keys must not be the document's own.
[[nodiscard]] Status StageVerifyResult(StagedOutputs* outputs, const std::string& path, const FiniteMdp& mdp,
                                       const VerifyResult& result, const nlohmann::json& additions);
/// NonFinite naming the first quantity that is NaN or infinite where the contract has a
/// number: ρ, the weights, V̄, Q̄, beta values, beta Q projected, the residuals and the
/// contraction numbers. (beta_q_sampled is NaN by definition where its weight is zero, and
/// is checked only where the weight is positive.) RunVerify calls it on every result.
[[nodiscard]] Status CheckVerifyResultFinite(const VerifyResult& result);
/// A readable report for a terminal.
std::string VerifyReport(const FiniteMdp& mdp, const VerifyResult& result);

}  // namespace bpql
