// AuxPolicyIteration (include/bpql/solvers/aux_policy_iteration.hpp): n = 0 is exact BPQL policy
// iteration (both critics, returns to 1e-9); n = d is soft policy iteration on the augmented MDP,
// so its policy's soft return is the soft optimum (1e-7); n outside 0..d is refused.
#include "bpql/solvers/aux_policy_iteration.hpp"

#include <gtest/gtest.h>

#include "bpql/delay/simulator.hpp"
#include "random_cases.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

using testing::Tolerance;

TEST(AuxPolicyIterationTest, ZeroIsBpqlPolicyIterationAndDIsTheSoftOptimum) {
  int checked = 0;
  for (const auto& rc : testing::MakeRandomCases(8, 80, 1000, 13, 2)) {
    SCOPED_TRACE(rc.Describe());
    if (rc.delay == 0) continue;
    const testing::BuiltCase b = testing::BuildCase(rc);
    const Eigen::VectorXd law = InitialAugmentedLaw(b.mdp, b.space, -1);
    const double alpha = 0.2;
    for (BetaCritic critic : {BetaCritic::kProjected, BetaCritic::kSampled}) {
      SCOPED_TRACE(BetaCriticName(critic));
      BpqlPolicyIterationOptions bpql_options;
      bpql_options.critic = critic;
      bpql_options.alpha = alpha;
      bpql_options.initial_law = law;
      bpql_options.max_iterations = 100;
      BpqlPolicyIterationResult bpql;
      ASSERT_TRUE(BpqlPolicyIteration(b.mdp, b.space, bpql_options, &bpql).ok());
      AuxPolicyIterationOptions options;
      options.critic = critic;
      options.alpha = alpha;
      options.initial_law = law;
      AuxPolicyIterationResult zero;
      ASSERT_TRUE(AuxPolicyIteration(b.mdp, b.space, options, &zero).ok());
      EXPECT_EQ(zero.iterations, bpql.iterations);
      EXPECT_NEAR(zero.soft_return, bpql.final_return, Tolerance(1e-9) * (1 + std::abs(bpql.final_return)));
      options.aux_delay = rc.delay;
      AuxPolicyIterationResult full;
      ASSERT_TRUE(AuxPolicyIteration(b.mdp, b.space, options, &full).ok());
      EXPECT_TRUE(full.converged);
      EXPECT_NEAR(full.soft_return, bpql.optimal_return, Tolerance(1e-7) * (1 + std::abs(bpql.optimal_return)));
      // Nothing beats the soft optimum at its own temperature.
      EXPECT_LE(zero.soft_return, bpql.optimal_return + Tolerance(1e-8) * (1 + std::abs(bpql.optimal_return)));
      ++checked;
    }
  }
  EXPECT_GE(checked, 6);
}

TEST(AuxPolicyIterationTest, RefusesAnAuxiliaryDelayOutsideZeroToD) {
  FiniteMdp mdp;
  ASSERT_TRUE(MakeGarnet(4, 2, 2, 1, 0.9, &mdp).ok());
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(4, 2, 1, &space).ok());
  AuxPolicyIterationOptions options;
  options.aux_delay = 2;
  AuxPolicyIterationResult result;
  EXPECT_EQ(AuxPolicyIteration(mdp, space, options, &result).code(), StatusCode::kInvalidArgument);
  options.aux_delay = 0;
  options.alpha = -1;
  EXPECT_EQ(AuxPolicyIteration(mdp, space, options, &result).code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace bpql
