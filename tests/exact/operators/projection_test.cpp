// The belief projection and the projected iterations (include/bpql/operators/projection.hpp) with
// arbitrary weights, zeros included: PseudoInverse, Π_W's identities, the stopping rule,
// SolveBetaValues against a dense LSTD solve and CheckContraction against a dense SVD.
// (Π_W with the stationary weights and modulus = γ are in verify_test.cpp.)
#include "bpql/operators/projection.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include <cmath>
#include <vector>

#include "bpql/delay/policy.hpp"
#include "bpql/operators/stationary.hpp"
#include "random_cases.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

using testing::MaxAbsDifference;
using testing::Tolerance;

// Weights in [0.1, 1), with each entry zero with probability `zero_fraction` (never all zero).
Eigen::VectorXd RandomWeights(Eigen::Index size, std::uint64_t seed, double zero_fraction) {
  Rng rng(seed);
  Eigen::VectorXd w(size);
  for (Eigen::Index i = 0; i < size; ++i) w[i] = rng.Uniform() < zero_fraction ? 0.0 : rng.Uniform(0.1, 1.0);
  if (w.maxCoeff() == 0.0) w[0] = 1.0;
  return w;
}

Eigen::MatrixXd RandomMatrix(Eigen::Index rows, Eigen::Index cols, std::uint64_t seed) {
  Rng rng(seed);
  Eigen::MatrixXd a(rows, cols);
  for (Eigen::Index i = 0; i < rows; ++i)
    for (Eigen::Index k = 0; k < cols; ++k) a(i, k) = rng.Uniform(-1.0, 1.0);
  return a;
}

// Π_W as a dense j x j matrix, column by column through Apply.
Eigen::MatrixXd DenseProjection(const BeliefProjection& proj) {
  const Eigen::Index j = proj.belief().rows();
  Eigen::MatrixXd pi(j, j);
  for (Eigen::Index k = 0; k < j; ++k) pi.col(k) = proj.Apply(Eigen::VectorXd::Unit(j, k));
  return pi;
}

TEST(ProjectionTest, PseudoInverseOfARankDeficientGram) {
  // G = AAᵀ of rank r: rank r, G G⁺ G = G, G⁺ G G⁺ = G⁺, G⁺ symmetric, ((G⁺)^{1/2})² = G⁺,
  // eigenvalues ascending, condition = λ_max / λ_r; tolerance 1e-10 relative.
  for (int r = 1; r <= 5; ++r) {
    SCOPED_TRACE(r);
    const Eigen::MatrixXd a = RandomMatrix(6, r, static_cast<std::uint64_t>(100 + r));
    const Eigen::MatrixXd g = a * a.transpose();
    const SymmetricPseudoInverse p = PseudoInverse(g);
    EXPECT_EQ(p.rank, r);
    const Eigen::MatrixXd& gp = p.inverse;
    const double gs = g.cwiseAbs().maxCoeff(), ps = gp.cwiseAbs().maxCoeff();
    EXPECT_LE((g * gp * g - g).cwiseAbs().maxCoeff(), Tolerance(1e-10) * gs);
    EXPECT_LE((gp * g * gp - gp).cwiseAbs().maxCoeff(), Tolerance(1e-10) * ps);
    EXPECT_LE((gp - gp.transpose()).cwiseAbs().maxCoeff(), Tolerance(1e-12) * ps);
    EXPECT_LE((p.inverse_sqrt * p.inverse_sqrt - gp).cwiseAbs().maxCoeff(), Tolerance(1e-10) * ps);
    ASSERT_EQ(p.eigenvalues.size(), 6);
    for (int i = 1; i < 6; ++i) EXPECT_LE(p.eigenvalues[i - 1], p.eigenvalues[i]);
    EXPECT_NEAR(p.condition, p.eigenvalues[5] / p.eigenvalues[6 - r], Tolerance(1e-10) * p.condition);
    // G⁺ agrees with an independent pseudo-inverse.
    const Eigen::MatrixXd cod = g.completeOrthogonalDecomposition().pseudoInverse();
    EXPECT_LE((gp - cod).cwiseAbs().maxCoeff(), Tolerance(1e-8) * ps);
  }
}

TEST(ProjectionTest, PseudoInverseOfAFullRankGramIsTheInverse) {
  // Full rank: G⁺ G = I and rank n; tolerance 1e-10.
  const Eigen::MatrixXd a = RandomMatrix(5, 5, 7);
  const Eigen::MatrixXd g = a * a.transpose() + Eigen::MatrixXd::Identity(5, 5);
  const SymmetricPseudoInverse p = PseudoInverse(g);
  EXPECT_EQ(p.rank, 5);
  EXPECT_LE((p.inverse * g - Eigen::MatrixXd::Identity(5, 5)).cwiseAbs().maxCoeff(), Tolerance(1e-10));
  EXPECT_GE(p.condition, 1.0);
}

TEST(ProjectionTest, PseudoInverseDropsEigenvaluesAtTheRelativeTolerance) {
  // Eigenvalues at most tolerance·λ_max count as zero; exact on a diagonal matrix.
  Eigen::MatrixXd g = Eigen::VectorXd((Eigen::VectorXd(4) << 1.0, 2.0, 4.0, 8.0).finished()).asDiagonal();
  const SymmetricPseudoInverse kept_two = PseudoInverse(g, 0.3);  // cutoff 2.4
  EXPECT_EQ(kept_two.rank, 2);
  EXPECT_NEAR(kept_two.condition, 2.0, 1e-15);
  const Eigen::VectorXd expected = (Eigen::VectorXd(4) << 0.0, 0.0, 0.25, 0.125).finished();
  EXPECT_LE(MaxAbsDifference(Eigen::VectorXd(kept_two.inverse.diagonal()), expected), 1e-15);
  EXPECT_EQ(PseudoInverse(g, 0.25).rank, 2);   // 2 = 0.25·8 is "at most": dropped
  EXPECT_EQ(PseudoInverse(g, 0.2).rank, 3);
  EXPECT_EQ(PseudoInverse(g).rank, 4);
  // The zero matrix has rank 0 and a zero pseudo-inverse.
  const SymmetricPseudoInverse zero = PseudoInverse(Eigen::MatrixXd::Zero(3, 3));
  EXPECT_EQ(zero.rank, 0);
  EXPECT_EQ(zero.inverse.cwiseAbs().maxCoeff(), 0.0);
}

TEST(ProjectionTest, ProjectionIdentitiesWithArbitraryWeightsIncludingZeros) {
  // For any non-negative weights: Π² = Π, DΠ symmetric, (ΠB - B) = 0 on rows with w > 0 (all
  // rows when w > 0 everywhere), BᵀD(x - Πx) = 0, ||Πx||_W <= ||x||_W; tolerance 1e-9 relative.
  int with_zeros = 0;
  for (const auto& c : testing::MakeRandomCases(30, 300, 1 << 30, 43)) {
    const auto built = testing::BuildCase(c);
    const RowMatrix belief = BeliefMatrix(built.mdp, built.space);
    const Eigen::Index j = belief.rows();
    for (double zero_fraction : {0.0, 0.3}) {
      SCOPED_TRACE(c.Describe() + " zeros " + std::to_string(zero_fraction));
      const Eigen::VectorXd w = RandomWeights(j, c.seed + 5, zero_fraction);
      with_zeros += (w.array() == 0.0).any() ? 1 : 0;
      const BeliefProjection proj(belief, w);
      const Eigen::MatrixXd pi = DenseProjection(proj);
      const double scale = std::max(1.0, pi.cwiseAbs().maxCoeff());
      EXPECT_LE((pi * pi - pi).cwiseAbs().maxCoeff(), Tolerance(1e-9) * scale);
      const Eigen::MatrixXd dpi = w.asDiagonal() * pi;
      EXPECT_LE((dpi - dpi.transpose()).cwiseAbs().maxCoeff(), Tolerance(1e-9) * scale);
      const Eigen::MatrixXd pib = pi * Eigen::MatrixXd(belief) - Eigen::MatrixXd(belief);
      for (Eigen::Index i = 0; i < j; ++i)
        if (w[i] > 0.0) {
          EXPECT_LE(pib.row(i).cwiseAbs().maxCoeff(), Tolerance(1e-9) * scale) << "row " << i;
        }
      const Eigen::VectorXd x = RandomMatrix(j, 1, c.seed + 9).col(0);
      const Eigen::VectorXd px = proj.Apply(x);
      EXPECT_LE(MaxAbsDifference(px, Eigen::VectorXd(belief * proj.Coefficients(x))), Tolerance(1e-12) * scale);
      const Eigen::VectorXd normal = belief.transpose() * w.cwiseProduct(x - px);
      EXPECT_LE(normal.cwiseAbs().maxCoeff(), Tolerance(1e-9) * scale);
      EXPECT_LE(proj.WNorm(px), proj.WNorm(x) * (1 + Tolerance(1e-9)));
      EXPECT_NEAR(proj.WNorm(x), std::sqrt((w.array() * x.array().square()).sum()), Tolerance(1e-14));
    }
  }
  EXPECT_GE(with_zeros, 20);
}

TEST(ProjectionTest, CoefficientsAreTheWeightedLeastSquaresFit) {
  // With positive weights, B c minimises ||x - B c'||_W: perturbing c never lowers the error
  // (tolerance 1e-12 relative), and c agrees with the dense normal equations' solution.
  for (const auto& c : testing::MakeRandomCases(15, 200, 1 << 30, 47)) {
    const auto built = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    const RowMatrix belief = BeliefMatrix(built.mdp, built.space);
    const Eigen::VectorXd w = RandomWeights(belief.rows(), c.seed, 0.0);
    const BeliefProjection proj(belief, w);
    const Eigen::VectorXd x = RandomMatrix(belief.rows(), 1, c.seed + 1).col(0);
    const Eigen::VectorXd coef = proj.Coefficients(x);
    const double best = proj.WNorm(x - belief * coef);
    for (int k = 0; k < 10; ++k) {
      const Eigen::VectorXd delta = 1e-3 * RandomMatrix(belief.cols(), 1, c.seed + 10 + k).col(0);
      EXPECT_GE(proj.WNorm(x - belief * (coef + delta)), best * (1 - Tolerance(1e-12)));
    }
    // Min-norm least squares of D^{1/2} B c = D^{1/2} x is G⁺BᵀDx.
    const Eigen::VectorXd root = w.cwiseSqrt();
    const Eigen::MatrixXd scaled = root.asDiagonal() * Eigen::MatrixXd(belief);
    const Eigen::VectorXd lsq = scaled.completeOrthogonalDecomposition().solve(Eigen::VectorXd(root.cwiseProduct(x)));
    EXPECT_LE(MaxAbsDifference(belief * coef, Eigen::VectorXd(belief * lsq)), Tolerance(1e-8));
  }
}

TEST(ProjectionTest, StoppingRuleIsChangeTimesGammaOverOneMinusGammaAgainstScaledTolerance) {
  // converged ⇔ change·γ/(1-γ) <= tolerance(1 + scale); exact at the boundary (powers of two).
  EXPECT_TRUE(ProjectedIterationConverged(0.0, 0.0, 0.0, 0.5));
  EXPECT_TRUE(ProjectedIterationConverged(0.25, 1.0, 0.125, 0.5));  // 0.25·1 = 0.125·2
  EXPECT_FALSE(ProjectedIterationConverged(std::nextafter(0.25, 1.0), 1.0, 0.125, 0.5));
  EXPECT_TRUE(ProjectedIterationConverged(0.125, 0.5, 0.25, 0.75));  // 0.125·3 = 0.25·1.5
  EXPECT_FALSE(ProjectedIterationConverged(0.126, 0.5, 0.25, 0.75));
  // A larger scale or tolerance only relaxes it; a larger γ only tightens it.
  EXPECT_TRUE(ProjectedIterationConverged(0.126, 0.6, 0.25, 0.75));
  EXPECT_FALSE(ProjectedIterationConverged(0.125, 0.5, 0.25, 0.76));
  EXPECT_FALSE(ProjectedIterationConverged(1e-3, 0.0, 1e-12, 0.9));
}

TEST(ProjectionTest, StoppingRuleBoundsTheDistanceToTheFixedPoint) {
  // For x ← γAx + b with ||A||_∞ <= 1 (a γ-contraction in ∞-norm), stopping by the rule leaves
  // ||x_{k+1} - x*||_∞ <= tolerance(1 + ||x_k||_∞), as the header promises.
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    Rng rng(seed);
    const double gamma = rng.Uniform(0.3, 0.99), tolerance = std::pow(10.0, -rng.Uniform(3.0, 10.0));
    SCOPED_TRACE(seed);
    Eigen::MatrixXd a = RandomMatrix(5, 5, seed + 50);
    for (Eigen::Index i = 0; i < 5; ++i) a.row(i) /= a.row(i).cwiseAbs().sum();
    const Eigen::VectorXd b = 10.0 * RandomMatrix(5, 1, seed + 70).col(0);
    const Eigen::VectorXd fixed = (Eigen::MatrixXd::Identity(5, 5) - gamma * a).fullPivLu().solve(b);
    Eigen::VectorXd x = Eigen::VectorXd::Zero(5);
    bool stopped = false;
    for (int k = 0; k < 100000 && !stopped; ++k) {
      const Eigen::VectorXd next = gamma * a * x + b;
      const double change = (next - x).lpNorm<Eigen::Infinity>(), scale = x.lpNorm<Eigen::Infinity>();
      stopped = ProjectedIterationConverged(change, scale, tolerance, gamma);
      if (stopped) {
        EXPECT_LE((next - fixed).lpNorm<Eigen::Infinity>(), tolerance * (1 + scale) * (1 + 1e-9) + 1e-13);
      }
      x = next;
    }
    EXPECT_TRUE(stopped);
  }
}

// The one projected-iteration loop: on x ← γAx + b (vector and matrix iterates) it stops by
// the rule, within its bound of the fixed point, counting its steps; a cap stops it unconverged
// after exactly that many steps; a non-finite step stops it at once.
TEST(ProjectionTest, RunProjectedIterationStopsByTheRuleTheCapOrANonFiniteStep) {
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    Rng rng(seed);
    const double gamma = rng.Uniform(0.3, 0.95);
    SCOPED_TRACE(seed);
    Eigen::MatrixXd a = RandomMatrix(5, 5, seed + 90);
    for (Eigen::Index i = 0; i < 5; ++i) a.row(i) /= a.row(i).cwiseAbs().sum();
    const Eigen::MatrixXd b = 10.0 * RandomMatrix(5, 3, seed + 110);
    const Eigen::MatrixXd fixed = (Eigen::MatrixXd::Identity(5, 5) - gamma * a).fullPivLu().solve(b);
    ProjectedIterationOptions options;
    options.tolerance = 1e-10;
    // Matrix iterate (as for Q) and vector iterate (as for V) run the same loop.
    Eigen::MatrixXd q = Eigen::MatrixXd::Zero(5, 3);
    int iterations = -1;
    bool converged = false;
    int steps = 0;
    RunProjectedIteration([&](const Eigen::MatrixXd& x, Eigen::MatrixXd* next) { ++steps; *next = gamma * a * x + b; },
                          gamma, options, &q, &iterations, &converged);
    EXPECT_TRUE(converged);
    EXPECT_EQ(iterations, steps);
    EXPECT_LE(MaxAbsDifference(q, fixed), 1e-10 * (1 + fixed.cwiseAbs().maxCoeff()) * 2);
    Eigen::VectorXd v = Eigen::VectorXd::Zero(5);
    const Eigen::VectorXd b0 = b.col(0);
    int v_iterations = 0;
    bool v_converged = false;
    RunProjectedIteration([&](const Eigen::VectorXd& x, Eigen::VectorXd* next) { *next = gamma * a * x + b0; }, gamma,
                          options, &v, &v_iterations, &v_converged);
    EXPECT_TRUE(v_converged);
    EXPECT_LE(MaxAbsDifference(v, Eigen::VectorXd(fixed.col(0))), 1e-10 * (1 + fixed.cwiseAbs().maxCoeff()) * 2);
    // The cap.
    options.max_iterations = 3;
    v.setZero();
    RunProjectedIteration([&](const Eigen::VectorXd& x, Eigen::VectorXd* next) { *next = gamma * a * x + b0; }, gamma,
                          options, &v, &v_iterations, &v_converged);
    EXPECT_FALSE(v_converged);
    EXPECT_EQ(v_iterations, 3);
  }
  ProjectedIterationOptions options;
  Eigen::VectorXd v = Eigen::VectorXd::Zero(2);
  int iterations = 0;
  bool converged = true;
  RunProjectedIteration(
      [](const Eigen::VectorXd&, Eigen::VectorXd* next) { *next = Eigen::VectorXd::Constant(2, INFINITY); }, 0.9, options,
      &v, &iterations, &converged);
  EXPECT_EQ(iterations, 1);
  EXPECT_FALSE(converged);
}

TEST(ProjectionTest, WeightChoiceAndWNorms) {
  const Eigen::VectorXd rho = RandomWeights(7, 3, 0.3) / RandomWeights(7, 3, 0.3).sum();
  const Eigen::VectorXd file = RandomWeights(7, 4, 0.0);
  EXPECT_EQ(ProjectionWeights(WeightKind::kStationary, rho, Eigen::VectorXd()), rho);
  EXPECT_EQ(ProjectionWeights(WeightKind::kFile, rho, file), file);
  const Eigen::VectorXd uniform = ProjectionWeights(WeightKind::kUniform, rho, Eigen::VectorXd());
  ASSERT_EQ(uniform.size(), 7);
  for (Eigen::Index i = 0; i < 7; ++i) EXPECT_EQ(uniform[i], 1.0 / 7.0);
  // ||x||_W² = sum w x², ||x||_{Wπ}² = sum w π x², checked against the plain sums.
  for (std::uint64_t seed = 0; seed < 10; ++seed) {
    const Eigen::VectorXd w = RandomWeights(6, seed, 0.3);
    const Eigen::VectorXd x = RandomMatrix(6, 1, seed + 1).col(0);
    double sum = 0.0;
    for (Eigen::Index i = 0; i < 6; ++i) sum += w[i] * x[i] * x[i];
    EXPECT_NEAR(WNorm(x, w), std::sqrt(sum), 1e-14);
    const RowMatrix table = RandomMatrix(6, 3, seed + 2);
    RowMatrix pi = RandomMatrix(6, 3, seed + 3).cwiseAbs();
    for (Eigen::Index i = 0; i < 6; ++i) pi.row(i) /= pi.row(i).sum();
    double q_sum = 0.0;
    for (Eigen::Index i = 0; i < 6; ++i)
      for (Eigen::Index k = 0; k < 3; ++k) q_sum += w[i] * pi(i, k) * table(i, k) * table(i, k);
    EXPECT_NEAR(WPolicyNorm(table, w, pi), std::sqrt(q_sum), 1e-14);
    // One action with all the mass: the Q norm is that column's W-norm.
    RowMatrix first = RowMatrix::Zero(6, 3);
    first.col(0).setOnes();
    EXPECT_NEAR(WPolicyNorm(table, w, first), WNorm(table.col(0), w), 1e-14);
  }
}

TEST(ProjectionTest, SpectralRadiusIsGammaTimesTheLargestEigenvalueModulus) {
  // A rotation by 90 degrees scaled by 0.5 (eigenvalues ±0.5i) and a diagonal one.
  Eigen::MatrixXd rotation(2, 2);
  rotation << 0.0, -0.5, 0.5, 0.0;
  EXPECT_NEAR(ProjectedSpectralRadius(rotation, 0.9), 0.45, 1e-15);
  EXPECT_NEAR(ProjectedSpectralRadius(Eigen::Vector3d(0.2, -0.7, 0.1).asDiagonal().toDenseMatrix(), 0.5), 0.35, 1e-15);
}

// Dense solution of the projected fixed point V = G⁺BᵀD(R + γP̄BV) through the LSTD normal
// equations BᵀD(B - γP̄B)V = BᵀDR, taken in range(G) as the iteration from 0 stays there.
Eigen::VectorXd DenseBetaValues(const Eigen::MatrixXd& b, const Eigen::MatrixXd& p, const Eigen::VectorXd& w,
                                double gamma, const Eigen::VectorXd& r) {
  const Eigen::MatrixXd d = w.asDiagonal();
  const Eigen::MatrixXd gram = b.transpose() * d * b;
  const Eigen::MatrixXd lstd = b.transpose() * d * (b - gamma * p * b);
  const Eigen::VectorXd v = lstd.completeOrthogonalDecomposition().solve(Eigen::VectorXd(b.transpose() * d * r));
  return gram.completeOrthogonalDecomposition().pseudoInverse() * (gram * v);
}

TEST(ProjectionTest, BetaValuesMatchADenseLstdSolveWithArbitraryWeights) {
  // Non-stationary positive weights: direct = dense LSTD (tolerance 1e-8 relative), the
  // direct solution is a fixed point of the projected operator, and when the iteration
  // converges it lands on it.
  int converged = 0;
  for (const auto& c : testing::MakeRandomCases(20, 200, 1 << 30, 53)) {
    const auto built = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    const RowMatrix belief = BeliefMatrix(built.mdp, built.space);
    const SparseRowMatrix chain = AugmentedChain(built.mdp, built.space, built.policy);
    const RowMatrix rewards = AugmentedRewards(built.mdp, belief);
    const Eigen::VectorXd soft = SoftPolicyReward(rewards, built.policy, c.alpha);
    const Eigen::VectorXd w = RandomWeights(belief.rows(), c.seed + 3, 0.0);
    const BeliefProjection proj(belief, w);
    ProjectedIterationOptions options;
    options.max_iterations = 5000;
    BetaValues r;
    const Status st = SolveBetaValues(proj, chain, c.gamma, soft, options, &r);
    ASSERT_TRUE(st.ok()) << st.message();
    const Eigen::VectorXd expected = DenseBetaValues(belief, Eigen::MatrixXd(chain), w, c.gamma, soft);
    const double scale = 1.0 + expected.cwiseAbs().maxCoeff();
    EXPECT_LE(MaxAbsDifference(r.direct, expected), Tolerance(1e-8) * scale);
    const Eigen::VectorXd image = proj.Coefficients(soft + c.gamma * (chain * (belief * r.direct)));
    EXPECT_LE(MaxAbsDifference(image, r.direct), Tolerance(1e-9) * scale);
    // M = G⁺BᵀD P̄ B.
    const Eigen::MatrixXd m = proj.gram_inverse().inverse * Eigen::MatrixXd(belief).transpose() * w.asDiagonal() *
                              Eigen::MatrixXd(chain) * Eigen::MatrixXd(belief);
    EXPECT_LE(MaxAbsDifference(r.m, m), Tolerance(1e-10) * std::max(1.0, m.cwiseAbs().maxCoeff()));
    if (r.converged) {
      ++converged;
      EXPECT_LE(r.max_difference, Tolerance(1e-8) * scale);
      EXPECT_LE(MaxAbsDifference(r.direct, r.iterated), r.max_difference);
    }
  }
  EXPECT_GE(converged, 10);
}

TEST(ProjectionTest, BetaValuesWithZeroWeightsStayInTheRangeOfTheGram) {
  // With zeros in w, G can be singular: the direct solution is still a fixed point and lies
  // in range(G) (G⁺G V = V); tolerance 1e-9 relative.
  int checked = 0, singular_gram = 0;
  for (const auto& c : testing::MakeRandomCases(20, 200, 1 << 30, 59)) {
    const auto built = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    const RowMatrix belief = BeliefMatrix(built.mdp, built.space);
    const SparseRowMatrix chain = AugmentedChain(built.mdp, built.space, built.policy);
    const Eigen::VectorXd soft = SoftPolicyReward(AugmentedRewards(built.mdp, belief), built.policy, c.alpha);
    const Eigen::VectorXd w = RandomWeights(belief.rows(), c.seed + 4, 0.6);
    const BeliefProjection proj(belief, w);
    ProjectedIterationOptions options;
    options.run_iteration = false;
    BetaValues r;
    const Status st = SolveBetaValues(proj, chain, c.gamma, soft, options, &r);
    if (!st.ok()) {
      EXPECT_EQ(st.code(), StatusCode::kNumericalError);  // I - γM singular: said so, not a wrong V
      continue;
    }
    const double scale = 1.0 + r.direct.cwiseAbs().maxCoeff();
    const Eigen::VectorXd image = proj.Coefficients(soft + c.gamma * (chain * (belief * r.direct)));
    EXPECT_LE(MaxAbsDifference(image, r.direct), Tolerance(1e-9) * scale);
    const Eigen::VectorXd in_range = proj.gram_inverse().inverse * (proj.gram() * r.direct);
    EXPECT_LE(MaxAbsDifference(in_range, r.direct), Tolerance(1e-9) * scale);
    EXPECT_EQ(r.iterations, 0);
    ++checked;
    singular_gram += proj.gram_inverse().rank < belief.cols() ? 1 : 0;
  }
  EXPECT_GE(checked, 15);
  EXPECT_GE(singular_gram, 3);
}

// P̄_a as a dense j x j matrix from the index order decoded by hand: (x, a_1..a_d) moves to
// (x', a_2..a_d, a) with probability P_{a_1}(x, x'); with d = 0, x moves to x' by P_a.
Eigen::MatrixXd DenseActionChain(const FiniteMdp& mdp, int d, int a) {
  const int n = mdp.num_states, m = mdp.num_actions;
  long long windows = 1;
  for (int k = 0; k < d; ++k) windows *= m;
  const long long j = n * windows;
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(j, j);
  for (long long i = 0; i < j; ++i) {
    const int x = static_cast<int>(i / windows);
    const long long w = i % windows;
    const int first = d == 0 ? a : static_cast<int>(w / (windows / m));
    const long long next_window = d == 0 ? 0 : (w % (windows / m)) * m + a;
    const Eigen::MatrixXd p = Eigen::MatrixXd(mdp.P(first));
    for (int x1 = 0; x1 < n; ++x1) out(i, x1 * windows + next_window) += p(x, x1);
  }
  return out;
}

TEST(ProjectionTest, BetaQProjectedIsAFixedPointOfItsDocumentedIteration) {
  // Arbitrary positive weights: direct satisfies Q(:, a) = (BᵀD_aB)⁺BᵀD_a[R̄_a + γP̄_a(sum_a' π̄_a' ∘ BQ_a' + αH)]
  // with D_a = diag(w ∘ π̄_a), all formed densely (tolerance 1e-9 relative); gram_ranks are the
  // blocks' ranks; a converged iteration lands on it.
  int converged = 0;
  for (const auto& c : testing::MakeRandomCases(15, 150, 1 << 30, 89)) {
    const auto built = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    const RowMatrix belief = BeliefMatrix(built.mdp, built.space);
    const RowMatrix rewards = AugmentedRewards(built.mdp, belief);
    const Eigen::VectorXd w = RandomWeights(belief.rows(), c.seed + 12, 0.0);
    ProjectedIterationOptions options;
    options.max_iterations = 5000;
    BetaQValues r;
    const Status st =
        SolveBetaQProjected(built.mdp, built.space, belief, rewards, built.policy, w, c.alpha, options, &r);
    ASSERT_TRUE(st.ok()) << st.message();
    ASSERT_EQ(r.direct.rows(), c.n);
    ASSERT_EQ(r.direct.cols(), c.m);
    const Eigen::MatrixXd b = belief, pol = built.policy;
    const Eigen::VectorXd h = PolicyEntropy(built.policy);
    const Eigen::VectorXd next_value = (b * r.direct).cwiseProduct(pol).rowwise().sum() + c.alpha * h;
    const double scale = 1.0 + r.direct.cwiseAbs().maxCoeff();
    ASSERT_EQ(r.gram_ranks.size(), static_cast<std::size_t>(c.m));
    for (int a = 0; a < c.m; ++a) {
      const Eigen::MatrixXd da = w.cwiseProduct(pol.col(a)).asDiagonal();
      const Eigen::MatrixXd ga = b.transpose() * da * b;
      const auto cod = ga.completeOrthogonalDecomposition();
      const Eigen::VectorXd target = Eigen::VectorXd(rewards.col(a)) + c.gamma * DenseActionChain(built.mdp, c.delay, a) * next_value;
      const Eigen::VectorXd image = cod.pseudoInverse() * (b.transpose() * da * target);
      EXPECT_LE(testing::MaxAbsDifference(image, Eigen::VectorXd(r.direct.col(a))), Tolerance(1e-9) * scale) << "a=" << a;
      EXPECT_EQ(r.gram_ranks[a], static_cast<int>(cod.rank())) << "a=" << a;
    }
    if (r.converged) {
      ++converged;
      EXPECT_LE(r.max_difference, Tolerance(1e-8) * scale);
    }
  }
  EXPECT_GE(converged, 8);
}

// ||X||_W on the support S of w, densely: σ_max(D_S^{1/2} X_SS D_S^{-1/2}); infinite when X
// moves mass from outside S into S (the seminorm operator norm is unbounded then).
double DenseWNorm(const Eigen::MatrixXd& x, const Eigen::VectorXd& w) {
  std::vector<Eigen::Index> support, outside;
  for (Eigen::Index i = 0; i < w.size(); ++i) (w[i] > 0.0 ? support : outside).push_back(i);
  const auto ns = static_cast<Eigen::Index>(support.size());
  Eigen::MatrixXd scaled(ns, ns);
  double leak = 0.0;
  for (Eigen::Index a = 0; a < ns; ++a) {
    const double ra = std::sqrt(w[support[a]]);
    for (Eigen::Index b = 0; b < ns; ++b) scaled(a, b) = ra * x(support[a], support[b]) / std::sqrt(w[support[b]]);
    for (Eigen::Index o : outside) leak = std::max(leak, ra * std::abs(x(support[a], o)));
  }
  if (leak > 1e-12 * std::max(1.0, x.cwiseAbs().maxCoeff())) return INFINITY;
  return Eigen::JacobiSVD<Eigen::MatrixXd>(scaled).singularValues()[0];
}

TEST(ProjectionTest, ContractionModulusIsTheDenseWNormOfTheProjectedChain) {
  // modulus = ||Π_W γP̄||_W and spectral_radius = ρ(Π_W γP̄), both from dense j x j matrices,
  // for random positive weights; tolerance 1e-8 relative.
  for (const auto& c : testing::MakeRandomCases(20, 150, 1 << 30, 61)) {
    const auto built = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    const RowMatrix belief = BeliefMatrix(built.mdp, built.space);
    const SparseRowMatrix chain = AugmentedChain(built.mdp, built.space, built.policy);
    const Eigen::VectorXd w = RandomWeights(belief.rows(), c.seed + 6, 0.0);
    const BeliefProjection proj(belief, w);
    BetaValues bv;
    ProjectedIterationOptions options;
    options.run_iteration = false;
    ASSERT_TRUE(SolveBetaValues(proj, chain, c.gamma, Eigen::VectorXd::Ones(belief.rows()), options, &bv).ok());
    const ContractionCheck check = CheckContraction(proj, chain, c.gamma, bv.m);
    const Eigen::MatrixXd b = belief, d = w.asDiagonal();
    const Eigen::MatrixXd pi = b * (b.transpose() * d * b).completeOrthogonalDecomposition().pseudoInverse() * b.transpose() * d;
    const Eigen::MatrixXd op = c.gamma * pi * Eigen::MatrixXd(chain);
    const double modulus = DenseWNorm(op, w);
    const double radius = Eigen::EigenSolver<Eigen::MatrixXd>(op, false).eigenvalues().cwiseAbs().maxCoeff();
    EXPECT_DOUBLE_EQ(check.gamma, c.gamma);
    EXPECT_TRUE(check.bounded);
    EXPECT_NEAR(check.modulus, modulus, Tolerance(1e-8) * std::max(1.0, modulus));
    EXPECT_NEAR(check.spectral_radius, radius, Tolerance(1e-8));
    EXPECT_LE(check.spectral_radius, check.modulus * (1 + Tolerance(1e-9)));  // ρ <= any operator norm
  }
}

TEST(ProjectionTest, StationaryWeightsContractEvenWithTransientStates) {
  // Proposition 3.2 (||Π_W γP̄||_W <= γ with W = ρ) on deterministic Garnets, whose chains are
  // often reducible: ρ has zeros there, the W-seminorm norm stays bounded (no weighted state
  // reaches a transient one) and still equals the dense value; tolerance 1e-8.
  int with_zeros = 0;
  for (const auto& c : testing::MakeRandomCases(30, 150, 1 << 30, 67)) {
    auto dc = c;
    dc.branching = 1;
    const auto built = testing::BuildCase(dc);
    SCOPED_TRACE(dc.Describe());
    const RowMatrix belief = BeliefMatrix(built.mdp, built.space);
    const SparseRowMatrix chain = AugmentedChain(built.mdp, built.space, built.policy);
    StationaryResult st;
    ASSERT_TRUE(StationaryDistribution(chain, {}, &st).ok());
    const Eigen::VectorXd& w = st.distribution;
    with_zeros += (w.array() == 0.0).any() ? 1 : 0;
    const BeliefProjection proj(belief, w);
    BetaValues bv;
    ProjectedIterationOptions options;
    options.run_iteration = false;
    ASSERT_TRUE(SolveBetaValues(proj, chain, dc.gamma, Eigen::VectorXd::Ones(belief.rows()), options, &bv).ok());
    const ContractionCheck check = CheckContraction(proj, chain, dc.gamma, bv.m);
    EXPECT_TRUE(check.bounded);
    EXPECT_LE(check.modulus, dc.gamma * (1 + Tolerance(1e-10)));
    const Eigen::MatrixXd b = belief, d = w.asDiagonal();
    const Eigen::MatrixXd pi = b * (b.transpose() * d * b).completeOrthogonalDecomposition().pseudoInverse() * b.transpose() * d;
    EXPECT_NEAR(check.modulus, DenseWNorm(dc.gamma * pi * Eigen::MatrixXd(chain), w), Tolerance(1e-8));
  }
  EXPECT_GE(with_zeros, 5);
}

TEST(ProjectionTest, ZeroWeightOnAReachedStateMakesTheModulusUnbounded) {
  // bounded is false (modulus infinite) exactly when some weighted state moves to a zero-weight
  // state, i.e. when the dense seminorm operator norm is infinite.
  int unbounded = 0;
  for (const auto& c : testing::MakeRandomCases(20, 150, 1 << 30, 71)) {
    const auto built = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    const RowMatrix belief = BeliefMatrix(built.mdp, built.space);
    const SparseRowMatrix chain = AugmentedChain(built.mdp, built.space, built.policy);
    const Eigen::VectorXd w = RandomWeights(belief.rows(), c.seed + 8, 0.3);
    const BeliefProjection proj(belief, w);
    BetaValues bv;
    ProjectedIterationOptions options;
    options.run_iteration = false;
    if (!SolveBetaValues(proj, chain, c.gamma, Eigen::VectorXd::Ones(belief.rows()), options, &bv).ok()) continue;
    const ContractionCheck check = CheckContraction(proj, chain, c.gamma, bv.m);
    bool leaks = false;
    for (Eigen::Index k = 0; k < chain.outerSize(); ++k)
      for (SparseRowMatrix::InnerIterator it(chain, k); it; ++it)
        if (w[k] > 0.0 && it.value() > 0.0 && w[it.col()] == 0.0) leaks = true;
    EXPECT_EQ(check.bounded, !leaks);
    if (leaks) {
      ++unbounded;
      EXPECT_TRUE(std::isinf(check.modulus));
    } else {
      EXPECT_TRUE(std::isfinite(check.modulus));
    }
  }
  EXPECT_GE(unbounded, 10);
}

}  // namespace
}  // namespace bpql
