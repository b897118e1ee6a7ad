// One `bpql verify` request, checked once: the MDP, its augmented space, the augmented policy,
// the projection weights, the options and the engine that will run it. Every refusal that
// needs no computation (an option out of range, an engine that cannot take the delay, a
// request that will not fit in memory, a policy of the wrong shape, values that would
// overflow) happens here, before any work, and nowhere else.
#pragma once

#include <cstdint>
#include <string>

#include "bpql/delay/augmented.hpp"
#include "bpql/mdp/mdp.hpp"
#include "bpql/operators/projection.hpp"
#include "bpql/operators/stationary.hpp"
#include "bpql/support/memory.hpp"
#include "bpql/support/parallel.hpp"

namespace bpql {

/// kExplicit forms B (j x n) and P̄_π (sparse j x j) and is the reference; kMatrixFree uses
/// AugmentedOperators, Krylov solves and streamed beliefs (O(j) memory, for large j, d >= 1).
/// kAuto picks kMatrixFree above `explicit_limit` augmented states. kPetsc distributes the
/// matrix-free computation over MPI ranks with PETSc (docs/distributed.md); it exists only in a
/// process that linked bpql_petsc and started its runtime (bpql/verify/petsc_runtime.hpp),
/// and is never chosen by kAuto.
enum class VerifyEngine { kAuto, kExplicit, kMatrixFree, kPetsc };

/// How the petsc engine applies P̄_π, P̄_πᵀ, B and Bᵀ (`--petsc-operators`): kShell as
/// matrix-free shell passes (the default), kAssembled as distributed sparse matrices (MPIAIJ:
/// P̄_π j x j with |supp P_{a_1}(s, ·)| m entries in row (s, a_1, ...), B j x n with dense rows)
/// built once and applied by MatMult / MatMultTranspose, for comparison (docs/distributed.md).
/// Only with kPetsc.
enum class PetscOperators { kShell, kAssembled };
/// How kPetsc finds the W-norm modulus ||Π_W γP̄_π||_W (`--petsc-modulus`): kPower, the
/// matrix-free engine's power method on A*A (a lower bound); kSlepc, the largest singular value
/// of D^½ A D^+½ by a SLEPc SVD (to SLEPc's tolerance; a build with SLEPc only). Only kPetsc
/// takes kSlepc.
enum class PetscModulus { kPower, kSlepc };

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
  /// The engines' threads for this request (RunVerify, RunAuxDelay hold a
  /// ScopedParallelThreads of it): a count, 0 for auto, or ScopedParallelThreads::
  /// kProcessDefault (OMP_NUM_THREADS, else auto). Never a process-wide setting.
  int threads = ScopedParallelThreads::kProcessDefault;
  VerifyEngine engine = VerifyEngine::kAuto;
  std::int64_t explicit_limit = 20000;
  double krylov_tolerance = 1e-10;       // matrix-free: relative residual of every Krylov solve
  int krylov_max_iterations = 2000;
  int modulus_iterations = 50;           // matrix-free: power-method cap for ||Π_W γP̄||_W
  double modulus_tolerance = 1e-9;       // matrix-free: stop when the estimate changes less (relative)
  PetscModulus petsc_modulus = PetscModulus::kPower;  // petsc: the modulus' method
  // petsc, kSlepc: the SVD's relative residual tolerance. σ's own error is far smaller (a
  // residual's square over the gap): 1e-11 at 1e-6 on Garnet(50, 3, 5), d = 8, in 64 products
  // against 592 at 1e-9 (docs/benchmarks.md); PETSC_OPTIONS' -svd_tol overrides it.
  double slepc_tolerance = 1e-6;
  bool progress = false;                 // one line on stderr as each timed phase ends (matrix-free)
  bool timing_lines = true;              // BPQL_VERIFY_TIMING's lines on stderr (off on the petsc ranks but 0)
  PetscOperators petsc_operators = PetscOperators::kShell;  // petsc: shell passes or assembled matrices
};

/// Which engine runs this request: `options.engine` unless it is kAuto, else kMatrixFree when
/// d >= 1 and j > options.explicit_limit, kExplicit otherwise.
VerifyEngine ChooseVerifyEngine(const AugmentedSpace& space, const VerifyOptions& options);
/// Estimate of the memory the verifier needs for this request with that engine (not kAuto):
/// every array that grows with j (per augmented state) and with n (the dense n x n Gram
/// matrices, their pseudo-inverses, the per-action blocks and the per-thread partial sums of
/// the belief stream), computed in double so that absurd sizes saturate rather than wrap.
MemoryEstimate EstimateVerifyMemory(const FiniteMdp& mdp, const AugmentedSpace& space,
                                    VerifyEngine engine = VerifyEngine::kExplicit);
/// The same from the MDP's largest branching factor alone (before the MDP exists).
MemoryEstimate EstimateVerifyMemory(int max_branching, const AugmentedSpace& space,
                                    VerifyEngine engine = VerifyEngine::kExplicit);
/// The same under the request's options where the engine's memory depends on them (the
/// petsc engine's assembled operators and SLEPc bases, `options.petsc_operators` and
/// `options.petsc_modulus`); the overloads above take the default options.
MemoryEstimate EstimateVerifyMemory(int max_branching, const AugmentedSpace& space, VerifyEngine engine,
                                    const VerifyOptions& options);

/// The projection weights' kind from their word: stationary, uniform, anything else a file of
/// weights (the CLI's FILE; bpql.verify's "array"). The other words of a request are the rows
/// of its options table (bpql/verify/verify_settings.hpp).
WeightKind ParseWeightKind(const std::string& text);

/// Checks every option of a verify request for finiteness and its documented range
/// (tolerances in (0, 1), iteration caps positive, alpha finite and >= 0, ...) and that a
/// named engine can take the delay, before any work; the message names the option as the
/// CLI spells it.
[[nodiscard]] Status ValidateVerifyOptions(const VerifyOptions& options);

/// An augmented policy that the petsc engine builds itself, each rank its own rows in its
/// layout (VerifyRequest::SetGeneratedPolicy): UniformPolicy, or SoftmaxPolicy(space, seed,
/// temperature) (bpql/delay/policy.hpp), the CLI's `--policy uniform` and `softmax:SEED:TEMP`.
struct GeneratedPolicy {
  bool softmax = false;  // false: uniform
  std::uint64_t seed = 0;
  double temperature = 1.0;
};

/// A request built in the order its inputs arrive (the CLI refuses each input as soon as it
/// is known): Create (the options) → SetMdp (the MDP: augmented space, engine, memory) →
/// SetPolicy (π̄ and the file weights). Each check is made once, by the stage that first
/// has what it needs; RunVerify takes only a complete request. The request keeps pointers
/// to the MDP and the policy: both must outlive it (and stay unchanged).
class VerifyRequest {
 public:
  VerifyRequest() = default;

  /// Stage 1: ValidateVerifyOptions, then keeps the options. InvalidArgument naming the option.
  [[nodiscard]] static Status Create(VerifyOptions options, VerifyRequest* request);
  /// Before any MDP exists: would a problem of n states, m actions and largest branching b
  /// fit (EstimateVerifyMemory with the engine ChooseVerifyEngine would pick, against
  /// options().memory_limit_bytes)? ResourceExhausted, or the space's own refusal, if not.
  [[nodiscard]] Status CheckSize(int num_states, int num_actions, int max_branching) const;
  /// Stage 2 (after Create): forms the augmented space of `mdp` at options().delay, chooses
  /// the engine and refuses the request (ResourceExhausted, with the estimate's breakdown)
  /// when it will not fit.
  [[nodiscard]] Status SetMdp(const FiniteMdp& mdp);
  /// Options that need j to be decided, set between SetMdp and SetPolicy (the file weights
  /// are read for j states; progress "auto" depends on j). SetPolicy checks the weights.
  void set_file_weights(Eigen::VectorXd weights) { options_.file_weights = std::move(weights); }
  void set_progress(bool progress) { options_.progress = progress; }
  /// BPQL_VERIFY_TIMING's phase lines on stderr from this process (default yes; the CLI
  /// turns them off on every petsc rank but 0).
  void set_timing_lines(bool on) { options_.timing_lines = on; }
  /// The petsc engine only (set after SetMdp, before SetPolicy/SetPolicyRows): the j-sized
  /// arrays of the result (ρ, the weights, V̄, Q̄) stay split across the ranks, each holding its
  /// own rows (VerifyResult::rows_split); the document is then written with the other ranks
  /// serving their rows (bpql/verify/petsc_runtime.hpp). Without it the petsc engine gathers ρ
  /// and the weights on every rank and V̄, Q̄ on rank 0 (for library callers and tests).
  void set_split_results(bool split) { split_results_ = split; }
  bool split_results() const { return split_results_; }
  /// Stage 3 (after SetMdp): π̄ on space() (ValidatePolicy, errors named "policy"), the file
  /// weights' count against j under WeightKind::kFile (named by options().weight_source),
  /// and the value bound (max |R| + α log m)/(1 - γ) against overflow (NonFinite).
  [[nodiscard]] Status SetPolicy(const RowMatrix& policy);
  /// Stage 3 for the petsc engine with split results: only the rows [first, first +
  /// rows.rows()) of π̄ — this process's augmented states in PETSc's default split, which the
  /// engine checks when it starts — each checked as ValidatePolicy checks a row (errors named
  /// "policy", with global row numbers); the rest as SetPolicy. InvalidArgument for another
  /// engine or without set_split_results(true).
  [[nodiscard]] Status SetPolicyRows(const RowMatrix& rows, std::int64_t first);
  /// Stage 3 for the petsc engine with split results: a policy the engine generates, each
  /// rank only its rows, in its layout, so the caller holds nothing j-sized (the memory
  /// estimate counts no policy of the caller's). InvalidArgument for another engine, without
  /// set_split_results(true), or for a temperature that is not finite and >= 1e-300 (below
  /// it the logits could overflow); then the checks of SetPolicy but the policy's own.
  [[nodiscard]] Status SetGeneratedPolicy(const GeneratedPolicy& policy);

  bool complete() const { return policy_ != nullptr || policy_generated_; }
  const VerifyOptions& options() const { return options_; }
  /// Valid after SetMdp.
  const FiniteMdp& mdp() const { return *mdp_; }
  const AugmentedSpace& space() const { return space_; }
  VerifyEngine engine() const { return engine_; }  // the chosen one, never kAuto
  const MemoryEstimate& memory() const { return memory_; }
  /// Valid after SetPolicy (or SetPolicyRows: then rows policy_first() .. of π̄ only); empty
  /// (0 x 0) after SetGeneratedPolicy.
  const RowMatrix& policy() const { return policy_ != nullptr ? *policy_ : no_policy_; }
  std::int64_t policy_first() const { return policy_first_; }
  bool policy_whole() const { return policy_whole_; }
  /// After SetGeneratedPolicy: what the engine generates.
  bool policy_generated() const { return policy_generated_; }
  const GeneratedPolicy& generated_policy() const { return generated_policy_; }

 private:
  VerifyOptions options_;
  const FiniteMdp* mdp_ = nullptr;
  const RowMatrix* policy_ = nullptr;
  AugmentedSpace space_;
  VerifyEngine engine_ = VerifyEngine::kExplicit;
  MemoryEstimate memory_;
  bool created_ = false;
  bool split_results_ = false, policy_whole_ = true, policy_generated_ = false;
  std::int64_t policy_first_ = 0;
  GeneratedPolicy generated_policy_;
  RowMatrix no_policy_;
};

/// All three stages at once, for callers that have every input (RunVerify(mdp, policy, ...)).
[[nodiscard]] Status BuildVerifyRequest(const FiniteMdp& mdp, const RowMatrix& policy, VerifyOptions options,
                                        VerifyRequest* request);

}  // namespace bpql
