// Private: the seam between a verify request and the engines that compute it.
//
// RunVerify (verify.cpp) builds nothing itself: it asks the registry for the engine the
// request chose, creates it on the request, and runs its phases in one fixed order, choosing
// the projection weights (ProjectionWeights) between the stationary law and the belief stream
// and timing every phase. Each phase fills its part of the VerifyResult, and may use what the
// earlier phases filled. A third engine is one new file that defines a VerifyEnginePhases
// subclass and its VerifyEngineEntry, plus one line in the registry (verify_engine.cpp) and a
// VerifyEngine value; the other engines are not touched.
#pragma once

#include <memory>
#include <vector>

#include "bpql/verify/verify.hpp"

namespace bpql {

/// The phases of an engine, in the order RunVerify runs them.
enum class VerifyPhase {
  kPrepare,         // the engine's operators (explicit: P̄_π; matrix-free: AugmentedOperators)
  kStationary,      // result->stationary: ρ, the chain's classes, irreducibility
  kBeliefStream,    // R̄ = B R and the Gram matrix BᵀDB (result->gram) under result->weights
  kBetaValues,      // result->beta_values (direct, iterated, M)
  kEvaluation,      // result->augmented (V̄, Q̄) and result->beta_values_least_squares
  kBetaQProjected,  // result->beta_q_projected
  kBetaQSampled,    // result->beta_q_sampled
  kContraction,     // result->contraction (and the modulus diagnostics)
  kResiduals,       // result->residual_w_norm, projection_w_error, q_residual_w_norm
};
inline constexpr int kVerifyPhaseCount = 9;

/// One engine working on one complete request (which must outlive it). A phase returns a
/// non-OK Status to stop the verification; the result is then discarded.
class VerifyEnginePhases {
 public:
  virtual ~VerifyEnginePhases() = default;
  virtual Status Prepare(VerifyResult* result) = 0;
  virtual Status StationaryLaw(VerifyResult* result) = 0;
  virtual Status BeliefStream(VerifyResult* result) = 0;
  virtual Status BetaValues(VerifyResult* result) = 0;
  virtual Status Evaluation(VerifyResult* result) = 0;
  virtual Status BetaQProjected(VerifyResult* result) = 0;
  virtual Status BetaQSampled(VerifyResult* result) = 0;
  virtual Status Contraction(VerifyResult* result) = 0;
  virtual Status Residuals(VerifyResult* result) = 0;
  /// The label under which the phase's time is reported (VerifyResult::phase_seconds, and
  /// progress on stderr), or nullptr when the engine does not time that phase.
  virtual const char* PhaseLabel(VerifyPhase phase) const = 0;
  /// The threads the engine runs on and why (VerifyResult::threads).
  virtual std::string DescribeThreads() const = 0;
};

/// What the registry knows of an engine before a request exists.
struct VerifyEngineEntry {
  VerifyEngine id;
  const char* name;  // VerifyResult::engine, as the CLI's --engine spells it
  /// InvalidArgument (named as the CLI spells the options) when the engine cannot take this
  /// delay; ValidateVerifyOptions calls it for an engine named in the options.
  Status (*takes_delay)(int delay);
  /// The engine's part of EstimateVerifyMemory (under the request's options: the petsc
  /// engine's --petsc-operators and --petsc-modulus; the other engines ignore them).
  MemoryEstimate (*estimate_memory)(int max_branching, const AugmentedSpace& space, const VerifyOptions& options);
  /// The engine on a complete request.
  std::unique_ptr<VerifyEnginePhases> (*create)(const VerifyRequest& request);
};

/// The entry of `engine` (not kAuto; aborts on a value no engine registered, a programming error).
const VerifyEngineEntry& FindVerifyEngine(VerifyEngine engine);

/// Bytes of the dense n x n work alive together at the peak, shared by every engine: the
/// Gram matrix G and the m blocks G_a, their pseudo-inverses (G⁺, (G⁺)^½, the eigen-solver's
/// vectors and workspace), the LU of I - γ G⁺M and M itself, the modulus' eigen-solver
/// (complex), plus `partial_blocks` further n x n blocks (per-thread partial sums).
double DenseWorkBytes(const AugmentedSpace& space, double partial_blocks);

/// The beta values of an engine that holds the Gram blocks G_a = Bᵀ D_a B (D_a: the weights
/// times π̄(a|·)) rather than B: M = G⁺ Σ_a G_a P_a and c = G⁺(α BᵀD h + Σ_a G_a r_a), where
/// `belief_weighted_entropy` is BᵀD h (h the policy's entropy per augmented state); then
/// V_β directly (LU of I − γM) and by the projected iteration V ← c + γ M V from 0, which is
/// the iteration of equation (10) in its exact n-dimensional form. NumericalError when
/// I − γM is singular.
[[nodiscard]] Status BetaValuesFromGramBlocks(const FiniteMdp& mdp, const std::vector<Eigen::MatrixXd>& gram_a,
                                              const Eigen::MatrixXd& gram_inverse,
                                              const Eigen::VectorXd& belief_weighted_entropy, double alpha,
                                              double gamma, const ProjectedIterationOptions& iteration,
                                              BetaValues* out);

/// The engines' entries (one file each).
const VerifyEngineEntry& ExplicitEngineEntry();
const VerifyEngineEntry& MatrixFreeEngineEntry();
/// The PETSc engine's slot: the entry RegisterPetscEngine gave (bpql_petsc, when its runtime
/// starts), else one that refuses every delay ("--engine petsc: ... not available").
const VerifyEngineEntry& PetscEngineEntry();
void RegisterPetscEngine(const VerifyEngineEntry* entry);

}  // namespace bpql
