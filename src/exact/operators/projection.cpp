#include "bpql/operators/projection.hpp"

#include <Eigen/Eigenvalues>
#include <fmt/format.h>

#include <cmath>

#include "bpql/delay/policy.hpp"

namespace bpql {

SymmetricPseudoInverse PseudoInverse(const Eigen::MatrixXd& gram, double relative_tolerance) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gram);
  SymmetricPseudoInverse out;
  out.eigenvalues = eig.eigenvalues();
  const Eigen::Index n = gram.rows();
  const double max_eigenvalue = n > 0 ? std::max(0.0, out.eigenvalues[n - 1]) : 0.0;
  const double cutoff = relative_tolerance * max_eigenvalue;
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(n), inv_sqrt = Eigen::VectorXd::Zero(n);
  double smallest_kept = max_eigenvalue;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double l = out.eigenvalues[i];
    if (l > cutoff && l > 0.0) {
      inv[i] = 1.0 / l;
      inv_sqrt[i] = 1.0 / std::sqrt(l);
      ++out.rank;
      smallest_kept = std::min(smallest_kept, l);
    }
  }
  const Eigen::MatrixXd& u = eig.eigenvectors();
  out.inverse = u * inv.asDiagonal() * u.transpose();
  out.inverse_sqrt = u * inv_sqrt.asDiagonal() * u.transpose();
  out.condition = out.rank > 0 ? max_eigenvalue / smallest_kept : INFINITY;
  return out;
}

BeliefProjection::BeliefProjection(const RowMatrix& belief, const Eigen::VectorXd& weights)
    : belief_(&belief), weights_(&weights) {
  gram_ = belief.transpose() * weights.asDiagonal() * belief;
  gram_ = 0.5 * (gram_ + gram_.transpose());  // exact symmetry for the eigensolver
  pinv_ = PseudoInverse(gram_);
}

Eigen::VectorXd BeliefProjection::Coefficients(const Eigen::VectorXd& x) const {
  const Eigen::VectorXd weighted = weights_->cwiseProduct(x);
  return pinv_.inverse * (belief_->transpose() * weighted);
}

Eigen::VectorXd BeliefProjection::Apply(const Eigen::VectorXd& x) const { return (*belief_) * Coefficients(x); }

double BeliefProjection::WNorm(const Eigen::VectorXd& x) const { return bpql::WNorm(x, *weights_); }

Eigen::VectorXd ProjectionWeights(WeightKind kind, const Eigen::VectorXd& stationary,
                                  const Eigen::VectorXd& file_weights) {
  switch (kind) {
    case WeightKind::kUniform:
      return Eigen::VectorXd::Constant(stationary.size(), 1.0 / static_cast<double>(stationary.size()));
    case WeightKind::kFile: return file_weights;
    case WeightKind::kStationary: break;
  }
  return stationary;
}

double WNorm(const Eigen::VectorXd& x, const Eigen::VectorXd& weights) {
  return std::sqrt(std::max(0.0, x.dot(weights.cwiseProduct(x))));
}

double WPolicyNorm(const RowMatrix& x, const Eigen::VectorXd& weights, const RowMatrix& policy) {
  double sum = 0.0;
  for (Eigen::Index i = 0; i < x.rows(); ++i)
    for (Eigen::Index a = 0; a < x.cols(); ++a) sum += weights[i] * policy(i, a) * x(i, a) * x(i, a);
  return std::sqrt(sum);
}

bool ProjectedIterationConverged(double change, double scale, double tolerance, double gamma) {
  return change * gamma / (1.0 - gamma) <= tolerance * (1.0 + scale);
}

Status SolveBetaValues(const BeliefProjection& projection, const SparseRowMatrix& chain, double gamma,
                       const Eigen::VectorXd& soft_reward, const ProjectedIterationOptions& options,
                       BetaValues* result) {
  const RowMatrix& b = projection.belief();
  const Eigen::Index n = b.cols();
  BetaValues out;
  // Direct: M = G⁺BᵀD P̄ B, c = G⁺BᵀD R̄.
  const RowMatrix pb = chain * b;
  const Eigen::MatrixXd bt_d = b.transpose() * projection.weights().asDiagonal();
  out.m = projection.gram_inverse().inverse * (bt_d * pb);
  const Eigen::VectorXd c = projection.Coefficients(soft_reward);
  const Eigen::MatrixXd system = Eigen::MatrixXd::Identity(n, n) - gamma * out.m;
  Eigen::FullPivLU<Eigen::MatrixXd> lu(system);
  if (!lu.isInvertible())
    return Status::NumericalError("beta values: I - γ G⁺BᵀD P̄ B is singular (the projected operator has eigenvalue 1)");
  out.direct = lu.solve(c);
  // Iteration: apply the projected operator itself, through the j-dimensional quantities.
  out.iterated = Eigen::VectorXd::Zero(n);
  if (options.run_iteration) {
    Eigen::VectorXd bv, target;
    const auto step = [&](const Eigen::VectorXd& v, Eigen::VectorXd* next) {
      bv.noalias() = b * v;
      target = soft_reward;
      target.noalias() += gamma * (chain * bv);
      *next = projection.Coefficients(target);
    };
    RunProjectedIteration(step, gamma, options, &out.iterated, &out.iterations, &out.converged);
    out.max_difference = (out.direct - out.iterated).lpNorm<Eigen::Infinity>();
  }
  *result = std::move(out);
  return Status::Ok();
}

Status SolveBetaQProjected(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& belief,
                           const RowMatrix& augmented_rewards, const RowMatrix& policy,
                           const Eigen::VectorXd& weights, double alpha, const ProjectedIterationOptions& options,
                           BetaQValues* result) {
  const int n = space.num_states(), m = space.num_actions();
  const double gamma = mdp.discount;
  const Eigen::VectorXd entropy = PolicyEntropy(policy);
  BetaQValues out;
  // Per action a: weights w ∘ π̄_a, Gram block, and (BᵀD_aB)⁺ BᵀD_a as an n x j operator.
  std::vector<Eigen::MatrixXd> weighted_solve(m);  // n x j
  for (int a = 0; a < m; ++a) {
    const Eigen::VectorXd wa = weights.cwiseProduct(policy.col(a));
    Eigen::MatrixXd gram = belief.transpose() * wa.asDiagonal() * belief;
    gram = 0.5 * (gram + gram.transpose());
    const SymmetricPseudoInverse pinv = PseudoInverse(gram);
    out.gram_ranks.push_back(pinv.rank);
    weighted_solve[a] = pinv.inverse * (belief.transpose() * wa.asDiagonal());
  }
  // Direct: vec(Q) stacked by action. Block (a, a') = γ F_a P̄_a diag(π̄_a') B, and
  // c_a = F_a (R̄_a + γ α P̄_a H), with F_a = (BᵀD_aB)⁺BᵀD_a.
  Eigen::MatrixXd system = Eigen::MatrixXd::Identity(n * m, n * m);
  Eigen::VectorXd rhs(n * m);
  RowMatrix moved, column(space.size(), 1);
  for (int a2 = 0; a2 < m; ++a2) {
    const RowMatrix pi_b = policy.col(a2).asDiagonal() * belief;  // j x n
    for (int a = 0; a < m; ++a) {
      ApplyAugmentedActionTransition(mdp, space, a, pi_b, &moved);
      system.block(a * n, a2 * n, n, n) -= gamma * (weighted_solve[a] * moved);
    }
  }
  column.col(0) = entropy;
  for (int a = 0; a < m; ++a) {
    ApplyAugmentedActionTransition(mdp, space, a, column, &moved);
    const Eigen::VectorXd target = augmented_rewards.col(a) + gamma * alpha * moved.col(0);
    rhs.segment(a * n, n) = weighted_solve[a] * target;
  }
  Eigen::FullPivLU<Eigen::MatrixXd> lu(system);
  if (!lu.isInvertible()) return Status::NumericalError("beta Q-values (projected): the nm x nm system is singular");
  const Eigen::VectorXd q = lu.solve(rhs);
  out.direct = Eigen::Map<const Eigen::MatrixXd>(q.data(), n, m);
  // Iteration of the projected operator from 0.
  out.iterated = Eigen::MatrixXd::Zero(n, m);
  if (options.run_iteration) {
    RowMatrix next_value(space.size(), 1);
    const auto step = [&](const Eigen::MatrixXd& iterate, Eigen::MatrixXd* next) {
      // V_Q(s̄) = sum_a' π̄(a'|s̄) b(s̄)ᵀQ(:, a') + α H(s̄)
      const RowMatrix bq = belief * iterate;  // j x m
      next_value.col(0) = bq.cwiseProduct(policy).rowwise().sum() + alpha * entropy;
      next->resize(n, m);
      for (int a = 0; a < m; ++a) {
        ApplyAugmentedActionTransition(mdp, space, a, next_value, &moved);
        const Eigen::VectorXd target = augmented_rewards.col(a) + gamma * moved.col(0);
        next->col(a) = weighted_solve[a] * target;
      }
    };
    RunProjectedIteration(step, gamma, options, &out.iterated, &out.iterations, &out.converged);
    out.max_difference = (out.direct - out.iterated).lpNorm<Eigen::Infinity>();
  }
  *result = std::move(out);
  return Status::Ok();
}

ContractionCheck CheckContraction(const BeliefProjection& projection, const SparseRowMatrix& chain, double gamma,
                                  const Eigen::MatrixXd& m) {
  ContractionCheck out;
  out.gamma = gamma;
  const RowMatrix& b = projection.belief();
  const Eigen::VectorXd& w = projection.weights();
  // Y = P̄ᵀ D B (j x n); rows where w = 0 must vanish, else the seminorm norm is infinite.
  const RowMatrix db = w.asDiagonal() * b;
  const RowMatrix y = chain.transpose() * db;
  Eigen::MatrixXd s = Eigen::MatrixXd::Zero(b.cols(), b.cols());
  const double scale = y.cwiseAbs().maxCoeff();
  for (Eigen::Index i = 0; i < y.rows(); ++i) {
    if (w[i] > 0.0) {
      s.noalias() += (y.row(i).transpose() * y.row(i)) / w[i];
    } else if (y.row(i).cwiseAbs().maxCoeff() > 1e-14 * std::max(1.0, scale)) {
      out.bounded = false;
    }
  }
  const Eigen::MatrixXd& root = projection.gram_inverse().inverse_sqrt;
  Eigen::MatrixXd core = root * s * root;
  core = 0.5 * (core + core.transpose());
  const double top = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(core, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff();
  out.modulus = out.bounded ? gamma * std::sqrt(std::max(0.0, top)) : INFINITY;
  out.spectral_radius = ProjectedSpectralRadius(m, gamma);
  return out;
}

double ProjectedSpectralRadius(const Eigen::MatrixXd& m, double gamma) {
  const Eigen::VectorXcd eigenvalues = Eigen::EigenSolver<Eigen::MatrixXd>(m, false).eigenvalues();
  return gamma * eigenvalues.cwiseAbs().maxCoeff();
}

}  // namespace bpql
