// Exact policy evaluation on the augmented MDP (include/bpql/operators/evaluation.hpp): the discounted
// linear solve against dense LU, the soft reward's definition, the Bellman equation and
// d = 0 against the plain MDP built from P_a directly. (The dense-reference comparison of
// V̄ and Q̄ for random delays lives in verify_test.cpp.)
#include "bpql/operators/evaluation.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "bpql/delay/policy.hpp"
#include "random_cases.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

using testing::MaxAbsDifference;
using testing::Tolerance;

Eigen::VectorXd RandomVector(Eigen::Index size, std::uint64_t seed) {
  Rng rng(seed);
  Eigen::VectorXd v(size);
  for (Eigen::Index i = 0; i < size; ++i) v[i] = rng.Uniform(-1.0, 1.0);
  return v;
}

TEST(EvaluationTest, SoftPolicyRewardOnAHandExample) {
  // R̄_π^soft(s̄) = sum_a π̄ (R̄ - α log π̄), with 0 log 0 = 0 (no NaN from a zero probability).
  RowMatrix rewards(3, 2), policy(3, 2);
  rewards << 1, 2, 3, 4, 5, 6;
  policy << 0.5, 0.5, 1.0, 0.0, 0.25, 0.75;
  const double alpha = 0.5;
  const Eigen::VectorXd r = SoftPolicyReward(rewards, policy, alpha);
  ASSERT_EQ(r.size(), 3);
  const double tol = Tolerance(1e-15);
  EXPECT_NEAR(r[0], 1.5 + alpha * std::log(2.0), tol);
  EXPECT_NEAR(r[1], 3.0, tol);
  EXPECT_NEAR(r[2], 0.25 * 5 + 0.75 * 6 - alpha * (0.25 * std::log(0.25) + 0.75 * std::log(0.75)), tol);
  // alpha = 0: the policy-weighted reward; a zero-probability action's reward is ignored.
  rewards(1, 1) = 1e300;
  const Eigen::VectorXd plain = SoftPolicyReward(rewards, policy, 0.0);
  EXPECT_NEAR(plain[0], 1.5, tol);
  EXPECT_NEAR(plain[1], 3.0, tol);
  EXPECT_NEAR(plain[2], 5.75, tol);
}

TEST(EvaluationTest, SoftPolicyRewardIsPolicyRewardPlusAlphaEntropy) {
  // On random cases: R̄_π^soft = sum_a π̄ R̄ + α H(π̄), tolerance 1e-13 relative.
  for (const auto& c : testing::MakeRandomCases(20, 500, 1 << 30, 23)) {
    const auto built = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    const RowMatrix rewards = AugmentedRewards(built.mdp, BeliefMatrix(built.mdp, built.space));
    const Eigen::VectorXd expected =
        rewards.cwiseProduct(built.policy).rowwise().sum() + c.alpha * PolicyEntropy(built.policy);
    EXPECT_LE(MaxAbsDifference(SoftPolicyReward(rewards, built.policy, c.alpha), expected), Tolerance(1e-13));
  }
}

TEST(EvaluationTest, DiscountedSystemMatchesDenseLuByEitherMethod) {
  // x = (I - γP)⁻¹ b by UMFPACK and by BiCGSTAB equals a dense LU solve, tolerance 1e-9 relative;
  // the method used is the one asked for.
  for (const auto& c : testing::MakeRandomCases(12, 400, 1 << 30, 29)) {
    const auto built = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    const SparseRowMatrix chain = AugmentedChain(built.mdp, built.space, built.policy);
    const Eigen::Index j = chain.rows();
    const Eigen::VectorXd b = RandomVector(j, c.seed);
    const Eigen::MatrixXd dense = Eigen::MatrixXd::Identity(j, j) - c.gamma * Eigen::MatrixXd(chain);
    const Eigen::VectorXd expected = dense.fullPivLu().solve(b);
    const double scale = 1.0 + expected.cwiseAbs().maxCoeff();
    for (SolveMethod method : {SolveMethod::kDirect, SolveMethod::kIterative}) {
      SCOPED_TRACE(SolveMethodName(method));
      LinearSolveOptions options;
      options.method = method;
      Eigen::VectorXd x;
      SolveMethod used = SolveMethod::kAuto;
      int iterations = -1;
      const Status st = SolveDiscountedSystem(chain, c.gamma, b, options, &x, &used, &iterations);
      ASSERT_TRUE(st.ok()) << st.message();
      EXPECT_EQ(used, method);
      EXPECT_LE(MaxAbsDifference(x, expected), Tolerance(1e-9) * scale);
      // The equation itself: x - γPx = b.
      EXPECT_LE((x - c.gamma * (chain * x) - b).lpNorm<Eigen::Infinity>(), Tolerance(1e-9) * scale);
      if (method == SolveMethod::kIterative) {
        EXPECT_GT(iterations, 0);
      }
    }
  }
}

TEST(EvaluationTest, AutoFactorisesUpToTheDirectLimitAndIteratesBeyond) {
  // kAuto picks the direct solve for j <= direct_limit, the iterative one above it.
  const auto built = testing::BuildCase(testing::MakeRandomCases(1, 200, 1 << 30, 31)[0]);
  const SparseRowMatrix chain = AugmentedChain(built.mdp, built.space, built.policy);
  const Eigen::VectorXd b = RandomVector(chain.rows(), 3);
  LinearSolveOptions options;
  Eigen::VectorXd x;
  SolveMethod used = SolveMethod::kAuto;
  int iterations = 0;
  options.direct_limit = chain.rows();
  ASSERT_TRUE(SolveDiscountedSystem(chain, 0.9, b, options, &x, &used, &iterations).ok());
  EXPECT_EQ(used, SolveMethod::kDirect);
  options.direct_limit = chain.rows() - 1;
  ASSERT_TRUE(SolveDiscountedSystem(chain, 0.9, b, options, &x, &used, &iterations).ok());
  EXPECT_EQ(used, SolveMethod::kIterative);
}

TEST(EvaluationTest, IterativeSolveReportsNonConvergence) {
  // One BiCGSTAB step cannot reach a 1e-14 relative residual: NotConverged, not a silent result.
  testing::BuiltCase built;
  ASSERT_TRUE(MakeGarnet(30, 3, 4, 5, 0.99, &built.mdp).ok());
  ASSERT_TRUE(AugmentedSpace::Create(30, 3, 2, &built.space).ok());
  built.policy = SoftmaxPolicy(built.space, 5, 1.0);
  const SparseRowMatrix chain = AugmentedChain(built.mdp, built.space, built.policy);
  LinearSolveOptions options;
  options.method = SolveMethod::kIterative;
  options.max_iterations = 1;
  Eigen::VectorXd x;
  SolveMethod used = SolveMethod::kAuto;
  int iterations = 0;
  const Status st = SolveDiscountedSystem(chain, 0.99, RandomVector(chain.rows(), 9), options, &x, &used, &iterations);
  EXPECT_EQ(st.code(), StatusCode::kNotConverged) << st.message();
}

TEST(EvaluationTest, EvaluationSatisfiesBothBellmanEquationsByEitherMethod) {
  // V̄ = R̄soft + γP̄V̄ (reported residual and recomputed), V̄ = sum_a π̄(Q̄ - α log π̄), and the
  // direct and iterative solves agree; tolerance 1e-9 relative.
  for (const auto& c : testing::MakeRandomCases(15, 600, 1 << 30, 37)) {
    const auto built = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    const RowMatrix rewards = AugmentedRewards(built.mdp, BeliefMatrix(built.mdp, built.space));
    const SparseRowMatrix chain = AugmentedChain(built.mdp, built.space, built.policy);
    AugmentedEvaluation direct, iterative;
    LinearSolveOptions options;
    options.method = SolveMethod::kDirect;
    ASSERT_TRUE(EvaluateAugmentedPolicy(built.mdp, built.space, chain, rewards, built.policy, c.alpha, options, &direct).ok());
    options.method = SolveMethod::kIterative;
    ASSERT_TRUE(
        EvaluateAugmentedPolicy(built.mdp, built.space, chain, rewards, built.policy, c.alpha, options, &iterative).ok());
    EXPECT_EQ(direct.method_used, SolveMethod::kDirect);
    EXPECT_EQ(iterative.method_used, SolveMethod::kIterative);
    const double scale = 1.0 + direct.values.cwiseAbs().maxCoeff();
    EXPECT_LE(MaxAbsDifference(direct.values, iterative.values), Tolerance(1e-9) * scale);
    EXPECT_LE(MaxAbsDifference(direct.q, iterative.q), Tolerance(1e-9) * scale);
    for (const AugmentedEvaluation* e : {&direct, &iterative}) {
      EXPECT_LE(MaxAbsDifference(e->soft_reward, SoftPolicyReward(rewards, built.policy, c.alpha)), 0.0);
      const Eigen::VectorXd backup = e->soft_reward + c.gamma * (chain * e->values);
      const double residual = (e->values - backup).lpNorm<Eigen::Infinity>();
      EXPECT_LE(residual, Tolerance(1e-9) * scale);
      EXPECT_NEAR(e->bellman_residual, residual, Tolerance(1e-12) * scale);
      Eigen::VectorXd v = Eigen::VectorXd::Zero(e->values.size());
      for (Eigen::Index i = 0; i < v.size(); ++i)
        for (Eigen::Index a = 0; a < built.policy.cols(); ++a) {
          const double p = built.policy(i, a);
          if (p > 0.0) v[i] += p * (e->q(i, a) - c.alpha * std::log(p));
        }
      EXPECT_LE(MaxAbsDifference(v, e->values), Tolerance(1e-9) * scale);
    }
  }
}

TEST(EvaluationTest, DelayZeroIsPlainSoftPolicyEvaluation) {
  // d = 0: V = (I - γ sum_a diag(π_a) P_a)⁻¹ sum_a π_a (R_a - α log π_a) and Q = R + γ P_a V,
  // formed densely from the MDP's own P_a; tolerance 1e-10 relative.
  for (const auto& c0 : testing::MakeRandomCases(20, 10, 1 << 30, 41)) {
    auto c = c0;
    c.delay = 0;
    const auto built = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    const int n = c.n, m = c.m;
    Eigen::MatrixXd p = Eigen::MatrixXd::Zero(n, n);
    Eigen::VectorXd r = Eigen::VectorXd::Zero(n);
    for (int a = 0; a < m; ++a) {
      p += built.policy.col(a).asDiagonal() * Eigen::MatrixXd(built.mdp.P(a));
      for (int s = 0; s < n; ++s) {
        const double pi = built.policy(s, a);
        r[s] += pi * (built.mdp.rewards(s, a) - c.alpha * std::log(pi));  // softmax: pi > 0
      }
    }
    const Eigen::VectorXd v = (Eigen::MatrixXd::Identity(n, n) - c.gamma * p).fullPivLu().solve(r);
    Eigen::MatrixXd q(n, m);
    for (int a = 0; a < m; ++a) q.col(a) = built.mdp.rewards.col(a) + c.gamma * Eigen::MatrixXd(built.mdp.P(a)) * v;
    const RowMatrix belief = BeliefMatrix(built.mdp, built.space);
    const RowMatrix rewards = AugmentedRewards(built.mdp, belief);
    const SparseRowMatrix chain = AugmentedChain(built.mdp, built.space, built.policy);
    AugmentedEvaluation e;
    ASSERT_TRUE(EvaluateAugmentedPolicy(built.mdp, built.space, chain, rewards, built.policy, c.alpha, {}, &e).ok());
    const double scale = 1.0 + v.cwiseAbs().maxCoeff();
    EXPECT_LE(MaxAbsDifference(e.values, v), Tolerance(1e-10) * scale);
    EXPECT_LE(MaxAbsDifference(e.q, q), Tolerance(1e-10) * scale);
  }
}

}  // namespace
}  // namespace bpql
