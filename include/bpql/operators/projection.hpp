// The belief projection Π_W = B (BᵀDB)⁺ BᵀD, the projected delay Bellman iteration for
// beta values and beta Q-values, and the contraction checks of Proposition 3.2.
#pragma once

#include <cmath>

#include "bpql/delay/augmented.hpp"
#include "bpql/operators/evaluation.hpp"

namespace bpql {

/// The weights w of the W-norm and of Π_W: the stationary law ρ (the hypothesis of
/// Proposition 3.2), uniform, or read from a file.
enum class WeightKind { kStationary, kUniform, kFile };

/// D's diagonal for `kind`: `stationary` itself, 1/j everywhere, or `file_weights`.
/// Requires file_weights.size() == stationary.size() under kFile (VerifyRequest checks it).
Eigen::VectorXd ProjectionWeights(WeightKind kind, const Eigen::VectorXd& stationary,
                                  const Eigen::VectorXd& file_weights);

/// ||x||_W = sqrt(xᵀ D x) with D = diag(weights) (weights non-negative, of x's size).
double WNorm(const Eigen::VectorXd& x, const Eigen::VectorXd& weights);
/// ||x||_{W π̄} = sqrt(sum_s̄ sum_a w(s̄) π̄(a|s̄) x(s̄, a)²), the W-norm of Q-values (equation
/// (12)); `x` and `policy` are j x m, `weights` has j entries.
double WPolicyNorm(const RowMatrix& x, const Eigen::VectorXd& weights, const RowMatrix& policy);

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
  /// ||x||_W = sqrt(xᵀ D x) (bpql::WNorm with the projection's weights).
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

/// The projected iteration x ← step(x) (every engine's, for V and for Q): from `*x` as
/// given (0 for the contract's iterates), until ProjectedIterationConverged holds for
/// `gamma` and options.tolerance, the step is not finite, or options.max_iterations steps
/// have run. `step(const Iterate& x, Iterate* next)` writes the next iterate. `*iterations`
/// is the count of steps run, `*converged` whether the rule stopped it (both written always).
template <typename Iterate, typename Step>
void RunProjectedIteration(const Step& step, double gamma, const ProjectedIterationOptions& options, Iterate* x,
                           int* iterations, bool* converged) {
  *iterations = 0;
  *converged = false;
  for (int k = 1; k <= options.max_iterations; ++k) {
    Iterate next;
    step(static_cast<const Iterate&>(*x), &next);
    const double change = (next - *x).template lpNorm<Eigen::Infinity>();
    const double scale = x->template lpNorm<Eigen::Infinity>();
    x->swap(next);
    *iterations = k;
    if (!std::isfinite(change)) break;
    if (ProjectedIterationConverged(change, scale, options.tolerance, gamma)) {
      *converged = true;
      break;
    }
  }
}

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

/// ρ(Π_W γP̄_π) = γ ρ(M), exact, from the n x n matrix M = G⁺BᵀDP̄_πB (BetaValues::m).
double ProjectedSpectralRadius(const Eigen::MatrixXd& m, double gamma);

}  // namespace bpql
