// The auxiliary-delay projection (docs/aux-delay.md): the beta values, beta Q-values, sampled
// critic fixed point and contraction checks of projection.hpp and sampled_fixed_point.hpp with
// the critic's input the n-delayed augmented state ȳ (0 <= n <= d) instead of the current
// state. The policy still acts on the d-delayed state s̄. n = 0 reproduces today's objects,
// n = d the augmented V̄ and Q̄ (on states, or pairs, of positive weight).
//
// Everything here is explicit and sparse: B_n (j x j_n), P̄_π (j x j), G_n⁺ block-diagonal
// (one n x n block per window of A^n), M_n = G_n⁺B_nᵀDP̄_πB_n sparse (j_n x j_n). Only the
// contraction numbers are dense (j_n x j_n), and only up to a size limit.
#pragma once

#include <string>
#include <vector>

#include "bpql/delay/augmented.hpp"
#include "bpql/operators/evaluation.hpp"
#include "bpql/operators/projection.hpp"

namespace bpql {

/// Memory the auxiliary-delay objects need at auxiliary delay n on `space` (largest
/// branching `max_branching`): B_n, P̄_πB_n, M_n, the Q system and the per-action solve
/// operators, a sparse-LU fill allowance, the sampled critic's statistics, and the dense
/// j_n x j_n contraction arrays when j_n <= dense_limit. Computed in double, saturating.
MemoryEstimate EstimateAuxDelayMemory(const AugmentedSpace& space, int aux_delay, int max_branching,
                                      std::int64_t dense_limit);

/// G_n⁺ = (B_nᵀ D B_n)⁺ for weights D = diag(weights) (j, non-negative), block by block over
/// the windows of the n-delayed space. Eigenvalues at most relative_tolerance · λ_max(G_n)
/// (λ_max over all blocks: the rule of PseudoInverse applied to G_n as a whole) count as zero.
struct AuxGramInverse {
  SparseRowMatrix inverse;       // G_n⁺ (j_n x j_n)
  SparseRowMatrix inverse_sqrt;  // (G_n⁺)^{1/2}
  int rank = 0;
  double condition = 0.0;        // λ_max / smallest eigenvalue kept (inf when rank is 0)
};
AuxGramInverse AuxGramPseudoInverse(const SparseRowMatrix& aux_belief, const AugmentedSpace& aux_space,
                                    const Eigen::VectorXd& weights, double relative_tolerance = 1e-12);

/// Π_n = B_n G_n⁺ B_nᵀ D. Keeps references: `aux_belief`, `aux_space` and `weights` must
/// outlive it.
class AuxProjection {
 public:
  AuxProjection(const SparseRowMatrix& aux_belief, const AugmentedSpace& aux_space, const Eigen::VectorXd& weights);
  const SparseRowMatrix& aux_belief() const { return *belief_; }
  const AugmentedSpace& aux_space() const { return *aux_space_; }
  const Eigen::VectorXd& weights() const { return *weights_; }
  const AuxGramInverse& gram_inverse() const { return pinv_; }
  /// G_n⁺ B_nᵀ D x (j_n) for x (j).
  Eigen::VectorXd Coefficients(const Eigen::VectorXd& x) const;
  /// Π_n x = B_n G_n⁺ B_nᵀ D x (j).
  Eigen::VectorXd Apply(const Eigen::VectorXd& x) const;

 private:
  const SparseRowMatrix* belief_;
  const AugmentedSpace* aux_space_;
  const Eigen::VectorXd* weights_;
  AuxGramInverse pinv_;
};

struct AuxBetaValues {
  Eigen::VectorXd direct;    // (I - γ M_n) V = G_n⁺B_nᵀD R̄soft (j_n)
  Eigen::VectorXd iterated;  // V ← G_n⁺B_nᵀD(R̄soft + γ P̄_π B_n V) from 0
  int iterations = 0;
  bool converged = false;
  double max_difference = 0.0;  // ||direct - iterated||_∞ (0 when the iteration is not run)
  SparseRowMatrix m;            // M_n = G_n⁺B_nᵀD P̄_π B_n
  SolveMethod method_used = SolveMethod::kDirect;
};

/// The n-beta values: the fixed point of the projected delay Bellman iteration onto functions
/// of ȳ, directly (UMFPACK up to solve.direct_limit unknowns, BiCGSTAB beyond) and iterated
/// (unless options.run_iteration is false). NumericalError / NotConverged from the solve.
Status SolveAuxBetaValues(const AuxProjection& projection, const SparseRowMatrix& chain, double gamma,
                          const Eigen::VectorXd& soft_reward, const ProjectedIterationOptions& options,
                          const LinearSolveOptions& solve, AuxBetaValues* result);

struct AuxBetaQ {
  Eigen::MatrixXd direct;    // j_n x m
  Eigen::MatrixXd iterated;  // j_n x m
  int iterations = 0;
  bool converged = false;
  double max_difference = 0.0;
  std::vector<int> gram_ranks;  // rank of each action's B_nᵀD_aB_n
  SolveMethod method_used = SolveMethod::kDirect;
};

/// The n-beta Q-values (equation (18) with B_n for B): the feature of (s̄, a) is B_n(s̄, ·) in
/// the block of action a, its weight w(s̄)π̄(a|s̄), the target T̄(B_n Q):
///   Q(:, a) ← (B_nᵀD_aB_n)⁺B_nᵀD_a [R̄(:, a) + γ P̄_a(Σ_a' π̄_a' ∘ B_nQ(:, a') + αH)],
/// iterated from 0 and solved directly (a sparse j_n m system). `augmented_rewards` is R̄ (j x m).
Status SolveAuxBetaQProjected(const FiniteMdp& mdp, const AugmentedSpace& space, const AuxProjection& projection,
                              const RowMatrix& augmented_rewards, const RowMatrix& policy, double alpha,
                              const ProjectedIterationOptions& options, const LinearSolveOptions& solve,
                              AuxBetaQ* result);

struct AuxSampledQ {
  Eigen::MatrixXd q;       // j_n x m; NaN where undefined
  Eigen::MatrixXd weight;  // c(ȳ, a) = Σ_s̄ ρ(s̄) π̄(a|s̄) B_n(s̄, ȳ)
  Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic> defined;  // c(ȳ, a) > 0
  double bellman_residual = 0.0;  // ||(I - γK)Q - rhs||_∞ over the defined pairs
  SolveMethod method_used = SolveMethod::kDirect;
};

/// The fixed point of the sampled n-critic: a table Q(ȳ, a) trained on stationary tuples with
/// target r_t + γ Σ_a' π̄(a'|s̄_{t+1})(Q(ȳ_{t+1}, a') - α log π̄(a'|s̄_{t+1})) (docs/aux-delay.md,
/// section 4). Statistics in O(j b n m²), then the sparse system on the pairs with c > 0.
/// `stationary` must be the stationary law of P̄_π under `policy`; NumericalError when a pair
/// of zero weight is reached from one of positive weight (it is not).
Status SolveAuxBetaQSampled(const FiniteMdp& mdp, const AugmentedSpace& space, const AugmentedSpace& aux_space,
                            const RowMatrix& policy, const Eigen::VectorXd& stationary, double alpha,
                            const LinearSolveOptions& solve, AuxSampledQ* result);

struct AuxContraction {
  ContractionCheck check;       // modulus ||Π_n γP̄_π||_W, spectral radius ρ(γ M_n), bounded
  bool computed = false;        // false: j_n above the dense limit (check holds zeros)
  std::string skipped_reason;   // why not computed
};

/// Exact ||Π_n γP̄_π||_W = γ sqrt(λ_max((G_n⁺)^{1/2} S_n (G_n⁺)^{1/2})), S_n = Y_nᵀD⁻¹Y_n,
/// Y_n = P̄_πᵀDB_n, and ρ(γ M_n), both dense in j_n: computed when j_n <= dense_limit, else
/// `computed` is false with the reason. `m` is AuxBetaValues::m.
AuxContraction CheckAuxContraction(const AuxProjection& projection, const SparseRowMatrix& chain, double gamma,
                                   const SparseRowMatrix& m, std::int64_t dense_limit);

}  // namespace bpql
