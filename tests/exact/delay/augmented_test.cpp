#include "bpql/delay/augmented.hpp"

#include <gtest/gtest.h>

#include "bpql/delay/policy.hpp"
#include "random_cases.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

using testing::Tolerance;

TEST(AugmentedSpaceTest, IndexOrderIsRowMajorWithOldestActionMostSignificant) {
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(3, 2, 3, &space).ok());
  EXPECT_EQ(space.size(), 24);
  // index(s, a1, a2, a3) = s*8 + a1*4 + a2*2 + a3
  EXPECT_EQ(space.Index(2, space.WindowOf({1, 0, 1})), 2 * 8 + 4 + 1);
  for (std::int64_t i = 0; i < space.size(); ++i) {
    const auto acts = space.ActionsOf(space.WindowOf(i));
    EXPECT_EQ(space.Index(space.StateOf(i), space.WindowOf(acts)), i);
    EXPECT_EQ(space.EffectiveAction(space.WindowOf(i), 0), acts[0]);
    // Appending a drops the oldest action.
    const auto next = space.ActionsOf(space.NextWindow(space.WindowOf(i), 1));
    EXPECT_EQ(next, (std::vector<int>{acts[1], acts[2], 1}));
  }
}

TEST(AugmentedSpaceTest, DelayZeroIsThePlainMdp) {
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(4, 3, 0, &space).ok());
  EXPECT_EQ(space.size(), 4);
  EXPECT_EQ(space.EffectiveAction(0, 2), 2);
  EXPECT_EQ(space.NextWindow(0, 2), 0);
}

TEST(AugmentedSpaceTest, RefusesIndexOverflow) {
  AugmentedSpace space;
  const Status st = AugmentedSpace::Create(50, 3, 30, &space);
  EXPECT_EQ(st.code(), StatusCode::kResourceExhausted);
  EXPECT_NE(st.message().find("index limit"), std::string::npos);
}

TEST(BeliefMatrixTest, RowsAreStochasticAndMatchProductsOfTransitions) {
  for (const auto& c : testing::MakeRandomCases(40, 3000, 1 << 30)) {
    const auto built = testing::BuildCase(c);
    const RowMatrix b = BeliefMatrix(built.mdp, built.space);
    // B·1 = 1 and B >= 0.
    EXPECT_LE((b.rowwise().sum().array() - 1.0).abs().maxCoeff(), Tolerance(1e-12)) << c.Describe();
    EXPECT_GE(b.minCoeff(), 0.0);
    // A few rows against the explicit product e_s P_{a1} ... P_{ad}.
    for (std::int64_t i = 0; i < built.space.size(); i += 1 + built.space.size() / 7) {
      Eigen::RowVectorXd row = Eigen::RowVectorXd::Unit(c.n, built.space.StateOf(i));
      for (int a : built.space.ActionsOf(built.space.WindowOf(i))) row = row * Eigen::MatrixXd(built.mdp.P(a));
      EXPECT_LE((row - b.row(i)).cwiseAbs().maxCoeff(), Tolerance(1e-13)) << c.Describe();
    }
  }
}

TEST(AugmentedChainTest, RowsAreStochasticAndShiftTheWindow) {
  for (const auto& c : testing::MakeRandomCases(40, 3000, 1 << 30)) {
    const auto built = testing::BuildCase(c);
    const SparseRowMatrix chain = AugmentedChain(built.mdp, built.space, built.policy);
    for (std::int64_t i = 0; i < built.space.size(); ++i) {
      EXPECT_NEAR(chain.row(i).sum(), 1.0, Tolerance(1e-12)) << c.Describe();
      const auto acts = built.space.ActionsOf(built.space.WindowOf(i));
      for (SparseRowMatrix::InnerIterator it(chain, i); it; ++it) {
        // The successor's window is (a_2, ..., a_d, a) for some a.
        const auto next = built.space.ActionsOf(built.space.WindowOf(it.col()));
        for (int k = 1; k < c.delay; ++k) EXPECT_EQ(next[k - 1], acts[k]);
      }
    }
  }
}

TEST(AugmentedChainTest, ActionTransitionAgreesWithChainUnderDeterministicPolicy) {
  // P̄_π with π̄ = e_a must equal the single-action transition P̄_a.
  FiniteMdp mdp;
  ASSERT_TRUE(MakeGarnet(5, 3, 2, 11, 0.9, &mdp).ok());
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(5, 3, 2, &space).ok());
  RowMatrix v = RowMatrix::Random(space.size(), 2), out;
  for (int a = 0; a < 3; ++a) {
    RowMatrix det = RowMatrix::Zero(space.size(), 3);
    det.col(a).setOnes();
    const SparseRowMatrix chain = AugmentedChain(mdp, space, det);
    ApplyAugmentedActionTransition(mdp, space, a, v, &out);
    EXPECT_LE((RowMatrix(chain * v) - out).cwiseAbs().maxCoeff(), Tolerance(1e-14));
  }
}

}  // namespace
}  // namespace bpql
