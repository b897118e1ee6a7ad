// The belief projection Π_W = B (BᵀDB)⁺ BᵀD, the projected delay Bellman iteration for
// beta values and beta Q-values, and the contraction checks of Proposition 3.2.
#pragma once

#include "bpql/delay/augmented.hpp"
#include "bpql/operators/evaluation.hpp"

namespace bpql {

/// Moore–Penrose inverse of a symmetric positive semi-definite matrix by eigendecomposition;
/// eigenvalues at most `relative_tolerance * λ_max` count as zero.
struct SymmetricPseudoInverse {
  Eigen::MatrixXd inverse;       // G⁺
  Eigen::MatrixXd inverse_sqrt;  // (G⁺)^{1/2}
  Eigen::VectorXd eigenvalues;   // ascending
  int rank = 0;
  double condition = 0.0;        // λ_max / smallest eigenvalue kept
};
SymmetricPseudoInverse PseudoInverse(const Eigen::MatrixXd& gram, double relative_tolerance = 1e-12);

/// Π_W for a belief matrix B (j x n) and weights w (j, non-negative, not all zero).
class BeliefProjection {
 public:
  /// Forms G = BᵀDB and its pseudo-inverse. Keeps references: `belief` and `weights` must
  /// outlive the projection.
  BeliefProjection(const RowMatrix& belief, const Eigen::VectorXd& weights);

  const RowMatrix& belief() const { return *belief_; }
  const Eigen::VectorXd& weights() const { return *weights_; }
  const Eigen::MatrixXd& gram() const { return gram_; }
  const SymmetricPseudoInverse& gram_inverse() const { return pinv_; }

  /// Coefficients G⁺ BᵀD x (n) of the W-closest point B c to x (j).
  Eigen::VectorXd Coefficients(const Eigen::VectorXd& x) const;
  /// Π_W x = B G⁺ BᵀD x.
  Eigen::VectorXd Apply(const Eigen::VectorXd& x) const;
  /// ||x||_W = sqrt(xᵀ D x).
  double WNorm(const Eigen::VectorXd& x) const;

 private:
  const RowMatrix* belief_;
  const Eigen::VectorXd* weights_;
  Eigen::MatrixXd gram_;
  SymmetricPseudoInverse pinv_;
};

struct ProjectedIterationOptions {
  double tolerance = 1e-12;   // stop when ||x_{k+1} - x_k||_∞ γ/(1-γ) <= tolerance (1 + ||x_k||_∞)
  int max_iterations = 200000;
  bool run_iteration = true;  // the direct solve always runs
};

/// The stopping rule of the projected iterations: for a γ-contraction the distance to the
/// fixed point is at most change·γ/(1−γ), so `tolerance` bounds the error, not the step.
/// `change` = ||x_{k+1} − x_k||_∞, `scale` = ||x_k||_∞.
bool ProjectedIterationConverged(double change, double scale, double tolerance, double gamma);

struct BetaValues {
  Eigen::VectorXd direct;    // solution of (I - γ M) V = c, M = G⁺BᵀD P̄_π B, c = G⁺BᵀD R̄soft
  Eigen::VectorXd iterated;  // V ← G⁺BᵀD (R̄soft + γ P̄_π B V) from V = 0, operator applied each step
  int iterations = 0;
  bool converged = false;
  double max_difference = 0.0;  // ||direct - iterated||_∞
  Eigen::MatrixXd m;            // M (n x n), whose spectrum is that of Π_W P̄_π apart from zeros
};

/// The fixed point of the projected delay Bellman iteration for V (the contract's beta_values).
Status SolveBetaValues(const BeliefProjection& projection, const SparseRowMatrix& chain, double gamma,
                       const Eigen::VectorXd& soft_reward, const ProjectedIterationOptions& options,
                       BetaValues* result);

struct BetaQValues {
  Eigen::MatrixXd direct;    // n x m
  Eigen::MatrixXd iterated;  // n x m
  int iterations = 0;
  bool converged = false;
  double max_difference = 0.0;
  std::vector<int> gram_ranks;  // rank of each action's block BᵀD_aB
};

/// Belief projection for Q-values (equation (18) in tabular form): the feature of (s̄, a) is
/// b(s̄) in the block of action a, its weight w(s̄) π̄(a|s̄), the target T̄(BQ). Iterates
///   Q(:, a) ← (BᵀD_aB)⁺ BᵀD_a [R̄(:, a) + γ P̄_a (sum_a' π̄_a' ∘ B Q(:, a') + α H)]
/// from 0 and solves the same fixed point directly (an nm x nm system).
Status SolveBetaQProjected(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& belief,
                           const RowMatrix& augmented_rewards, const RowMatrix& policy,
                           const Eigen::VectorXd& weights, double alpha, const ProjectedIterationOptions& options,
                           BetaQValues* result);

struct ContractionCheck {
  double gamma = 0.0;
  bool bounded = true;          // false when the W-seminorm operator norm is infinite (weights with zeros)
  double modulus = 0.0;         // ||Π_W γP̄_π||_W, exact
  double spectral_radius = 0.0; // ρ(Π_W γP̄_π) = ρ(γ M), exact
};

/// Exact W-norm of Π_W γP̄_π through an n x n eigenproblem:
///   ||Π_W γP̄||_W² = γ² λ_max((G⁺)^{1/2} S (G⁺)^{1/2}),  S = (P̄ᵀDB)ᵀ D⁻¹ (P̄ᵀDB),
/// which costs O(nnz(P̄) n + j n²) rather than a j x j SVD. `m` is BetaValues::m.
ContractionCheck CheckContraction(const BeliefProjection& projection, const SparseRowMatrix& chain, double gamma,
                                  const Eigen::MatrixXd& m);

}  // namespace bpql
