#include "bpql/delay/policy.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include "bpql/support/random.hpp"
#include "random_cases.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

using testing::BuildCase;
using testing::MakeRandomCases;
using testing::RandomCase;
using testing::Tolerance;

// Every row a probability distribution: entries finite in [0, 1], summing to 1 within 1e-12.
void ExpectDistributions(const RowMatrix& policy, const std::string& what) {
  for (Eigen::Index i = 0; i < policy.rows(); ++i) {
    double sum = 0.0;
    for (Eigen::Index a = 0; a < policy.cols(); ++a) {
      const double p = policy(i, a);
      ASSERT_TRUE(std::isfinite(p) && p >= 0.0 && p <= 1.0) << what << ": row " << i << " action " << a << " = " << p;
      sum += p;
    }
    ASSERT_NEAR(sum, 1.0, Tolerance(1e-12)) << what << ": row " << i;
  }
}

// A random policy on original states (n x m), rows normalised from uniform draws.
RowMatrix RandomStatePolicy(int n, int m, std::uint64_t seed) {
  Rng rng(seed);
  RowMatrix policy(n, m);
  for (int s = 0; s < n; ++s) {
    for (int a = 0; a < m; ++a) policy(s, a) = rng.Uniform() < 0.2 ? 0.0 : rng.Uniform();
    if (policy.row(s).sum() == 0.0) policy(s, 0) = 1.0;
    policy.row(s) /= policy.row(s).sum();
  }
  return policy;
}

TEST(AugmentedPolicyTest, EveryAugmentedPolicyHasRowsThatAreDistributions) {
  for (const RandomCase& c : MakeRandomCases(40, 3000, 200000, 31)) {
    SCOPED_TRACE(c.Describe());
    const auto b = BuildCase(c);
    const RowMatrix uniform = UniformPolicy(b.space), softmax = SoftmaxPolicy(b.space, c.seed, c.temperature);
    const RowMatrix lifted = LiftPolicy(BeliefMatrix(b.mdp, b.space), RandomStatePolicy(c.n, c.m, c.seed + 2));
    for (const auto& [name, policy] : {std::pair{"uniform", &uniform}, std::pair{"softmax", &softmax},
                                       std::pair{"lifted", &lifted}}) {
      ASSERT_EQ(policy->rows(), b.space.size()) << name;
      ASSERT_EQ(policy->cols(), c.m) << name;
      ExpectDistributions(*policy, name);
      EXPECT_TRUE(ValidatePolicy(*policy, b.space, name).ok()) << name;
    }
  }
}

TEST(AugmentedPolicyTest, UniformPolicyIsOneOverMEverywhere) {
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(3, 4, 2, &space).ok());
  const RowMatrix policy = UniformPolicy(space);
  EXPECT_EQ(policy.rows(), 3 * 16);
  EXPECT_TRUE((policy.array() == 0.25).all());
  EXPECT_TRUE(PolicyEntropy(policy).isApproxToConstant(std::log(4.0), 1e-15));
}

// π̄(·|s̄) = softmax(z(s̄) / T) with z the seed's standard normal stream, row by row: the log
// ratios are the logit differences over T, the same seed gives the same bits, and the
// temperature is a power: π̄_T ∝ π̄_1^(1/T).
TEST(AugmentedPolicyTest, SoftmaxPolicyIsTheSoftmaxOfTheSeedsNormalsOverTheTemperature) {
  for (const RandomCase& c : MakeRandomCases(20, 2000, 100000, 32)) {
    SCOPED_TRACE(c.Describe());
    AugmentedSpace space;
    ASSERT_TRUE(AugmentedSpace::Create(c.n, c.m, c.delay, &space).ok());
    const RowMatrix policy = SoftmaxPolicy(space, c.seed, c.temperature);
    EXPECT_TRUE(policy == SoftmaxPolicy(space, c.seed, c.temperature)) << "not reproducible";
    EXPECT_FALSE(policy == SoftmaxPolicy(space, c.seed + 1, c.temperature)) << "the seed is not used";
    const RowMatrix cold = SoftmaxPolicy(space, c.seed, 1.0);
    Rng rng(c.seed);
    for (std::int64_t i = 0; i < space.size(); ++i) {
      std::vector<double> z(static_cast<std::size_t>(c.m));
      for (double& v : z) v = rng.Normal();
      for (int a = 0; a < c.m; ++a) {
        ASSERT_GT(policy(i, a), 0.0);
        const double ratio = std::log(policy(i, a)) - std::log(policy(i, 0));
        EXPECT_NEAR(ratio, (z[static_cast<std::size_t>(a)] - z[0]) / c.temperature, Tolerance(1e-12) * (1 + std::abs(ratio)));
        const double cold_ratio = std::log(cold(i, a)) - std::log(cold(i, 0));
        EXPECT_NEAR(ratio, cold_ratio / c.temperature, Tolerance(1e-12) * (1 + std::abs(ratio)));
      }
    }
  }
}

// SoftmaxPolicyPlaced keeps SoftmaxPolicy's rows bit for bit wherever it puts them: here the
// odd rows of the contract in reverse order, and every row in order.
TEST(AugmentedPolicyTest, PlacedSoftmaxRowsAreTheSoftmaxPolicysRows) {
  for (const RandomCase& c : MakeRandomCases(21, 2000, 100000, 16)) {
    SCOPED_TRACE(c.Describe());
    AugmentedSpace space;
    ASSERT_TRUE(AugmentedSpace::Create(c.n, c.m, c.delay, &space).ok());
    const RowMatrix whole = SoftmaxPolicy(space, c.seed, c.temperature);
    const std::int64_t j = space.size(), kept = j / 2;
    RowMatrix odd = RowMatrix::Constant(kept, c.m, -1.0);
    SoftmaxPolicyPlaced(space, c.seed, c.temperature,
                        [&](std::int64_t row) { return row % 2 == 1 ? kept - 1 - row / 2 : -1; }, &odd);
    for (std::int64_t r = 0; r < kept; ++r)
      ASSERT_TRUE(odd.row(r) == whole.row(2 * (kept - 1 - r) + 1)) << "row " << r;
    RowMatrix all(j, c.m);
    SoftmaxPolicyPlaced(space, c.seed, c.temperature, [](std::int64_t row) { return row; }, &all);
    EXPECT_TRUE(all == whole);
  }
}

TEST(AugmentedPolicyTest, SoftmaxTemperatureMovesBetweenUniformAndGreedy) {
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(4, 3, 2, &space).ok());
  const RowMatrix hot = SoftmaxPolicy(space, 5, 1e6), cold = SoftmaxPolicy(space, 5, 1e-3), mid = SoftmaxPolicy(space, 5, 1.0);
  EXPECT_LT((hot.array() - 1.0 / 3).abs().maxCoeff(), 1e-5);
  const Eigen::VectorXd h_hot = PolicyEntropy(hot), h_mid = PolicyEntropy(mid), h_cold = PolicyEntropy(cold);
  for (std::int64_t i = 0; i < space.size(); ++i) {
    EXPECT_GE(cold.row(i).maxCoeff(), mid.row(i).maxCoeff()) << "row " << i;
    // The same logits: the greedy action is the same at every temperature.
    Eigen::Index a_cold, a_mid;
    cold.row(i).maxCoeff(&a_cold);
    mid.row(i).maxCoeff(&a_mid);
    EXPECT_EQ(a_cold, a_mid) << "row " << i;
    EXPECT_LE(h_cold[i], h_mid[i]);
    EXPECT_LE(h_mid[i], h_hot[i]);
  }
}

TEST(AugmentedPolicyTest, LiftingThroughTheBeliefAveragesTheStatePolicy) {
  for (const RandomCase& c : MakeRandomCases(20, 2000, 100000, 33)) {
    SCOPED_TRACE(c.Describe());
    const auto b = BuildCase(c);
    const RowMatrix belief = BeliefMatrix(b.mdp, b.space);
    const RowMatrix state_policy = RandomStatePolicy(c.n, c.m, c.seed);
    const RowMatrix lifted = LiftPolicy(belief, state_policy);
    for (std::int64_t i = 0; i < b.space.size(); ++i)
      for (int a = 0; a < c.m; ++a) {
        double expected = 0.0;
        for (int s = 0; s < c.n; ++s) expected += belief(i, s) * state_policy(s, a);
        ASSERT_NEAR(lifted(i, a), expected, Tolerance(1e-14));
      }
    // A policy that ignores the state lifts to itself; with d = 0 the belief is the identity.
    RowMatrix constant = state_policy;
    for (int s = 0; s < c.n; ++s) constant.row(s) = state_policy.row(0);
    const RowMatrix lifted_constant = LiftPolicy(belief, constant);
    for (std::int64_t i = 0; i < b.space.size(); ++i)
      EXPECT_LT((lifted_constant.row(i) - state_policy.row(0)).cwiseAbs().maxCoeff(), Tolerance(1e-14));
    AugmentedSpace plain;
    ASSERT_TRUE(AugmentedSpace::Create(c.n, c.m, 0, &plain).ok());
    EXPECT_LT((LiftPolicy(BeliefMatrix(b.mdp, plain), state_policy) - state_policy).cwiseAbs().maxCoeff(), 1e-15);
  }
}

TEST(AugmentedPolicyTest, ValidatePolicyRefusesShapesEntriesAndSumsNamingTheSource) {
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(2, 2, 1, &space).ok());
  const RowMatrix good = SoftmaxPolicy(space, 1, 1.0);
  EXPECT_TRUE(ValidatePolicy(good, space, "p.json").ok());
  RowMatrix nearly = good;
  nearly(1, 0) += 1e-12;  // within the tolerance
  EXPECT_TRUE(ValidatePolicy(nearly, space, "p.json").ok());

  const Status shape = ValidatePolicy(RowMatrix::Constant(3, 2, 0.5), space, "p.json");
  EXPECT_EQ(shape.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(shape.message().find("p.json: probabilities: 3x2 instead of 4x2"), std::string::npos) << shape.message();
  for (double bad : {-0.1, std::nan(""), std::numeric_limits<double>::infinity()}) {
    RowMatrix p = good;
    p(2, 1) = bad;
    const Status st = ValidatePolicy(p, space, "p.json");
    EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(st.message().find("p.json: probabilities[2][1]"), std::string::npos) << st.message();
  }
  RowMatrix off = good;
  off(3, 0) += 1e-6;
  const Status sum = ValidatePolicy(off, space, "p.json");
  EXPECT_EQ(sum.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(sum.message().find("probabilities[3] (augmented state " + space.Describe(3) + ") sums to"), std::string::npos)
      << sum.message();
}

TEST(AugmentedPolicyTest, EntropyIsBetweenZeroAndLogM) {
  for (const RandomCase& c : MakeRandomCases(20, 2000, 100000, 34)) {
    SCOPED_TRACE(c.Describe());
    const auto b = BuildCase(c);
    const Eigen::VectorXd h = PolicyEntropy(b.policy);
    for (std::int64_t i = 0; i < b.space.size(); ++i) {
      double expected = 0.0;
      for (int a = 0; a < c.m; ++a) expected -= b.policy(i, a) * std::log(b.policy(i, a));
      EXPECT_NEAR(h[i], expected, Tolerance(1e-13));
      EXPECT_GE(h[i], 0.0);
      EXPECT_LE(h[i], std::log(c.m) + 1e-12);
    }
  }
  RowMatrix greedy = RowMatrix::Zero(3, 2);
  greedy.col(1).setOnes();
  EXPECT_TRUE((PolicyEntropy(greedy).array() == 0.0).all()) << "0 log 0 counts as 0";
}

// P̄_π against a dense reference built from the definition: from s̄ = (s, a_1..a_d) the next
// state s' follows P_{a_1}(s, ·) and the chosen a enters the window.
TEST(AugmentedPolicyTest, AugmentedChainIsTheDefinitionAndRowStochastic) {
  for (const RandomCase& c : MakeRandomCases(30, 800, 100000, 35)) {
    SCOPED_TRACE(c.Describe());
    auto b = BuildCase(c);
    // Some zero probabilities, which the chain must skip.
    for (std::int64_t i = 0; i < b.space.size(); i += 3) {
      b.policy(i, static_cast<Eigen::Index>(i % c.m)) = 0.0;
      b.policy.row(i) /= b.policy.row(i).sum();
    }
    const SparseRowMatrix chain = AugmentedChain(b.mdp, b.space, b.policy);
    const std::int64_t j = b.space.size();
    ASSERT_EQ(chain.rows(), j);
    ASSERT_EQ(chain.cols(), j);
    Eigen::MatrixXd reference = Eigen::MatrixXd::Zero(j, j);
    for (std::int64_t i = 0; i < j; ++i) {
      const int s = b.space.StateOf(i);
      const std::int64_t w = b.space.WindowOf(i);
      for (int a = 0; a < c.m; ++a) {
        const SparseRowMatrix& p = b.mdp.P(b.space.EffectiveAction(w, a));
        for (SparseRowMatrix::InnerIterator it(p, s); it; ++it)
          reference(i, b.space.Index(static_cast<int>(it.col()), b.space.NextWindow(w, a))) += b.policy(i, a) * it.value();
      }
    }
    const Eigen::MatrixXd dense = Eigen::MatrixXd(chain);
    EXPECT_LT((dense - reference).cwiseAbs().maxCoeff(), Tolerance(1e-15));
    for (std::int64_t i = 0; i < j; ++i) EXPECT_NEAR(dense.row(i).sum(), 1.0, Tolerance(1e-12)) << "row " << i;
    EXPECT_GE(dense.minCoeff(), 0.0);
    for (int k = 0; k < chain.outerSize(); ++k)
      for (SparseRowMatrix::InnerIterator it(chain, k); it; ++it) EXPECT_GT(it.value(), 0.0) << "stored zero";
  }
}

}  // namespace
}  // namespace bpql
