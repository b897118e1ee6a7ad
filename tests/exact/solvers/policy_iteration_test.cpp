#include "bpql/solvers/policy_iteration.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "bpql/delay/policy.hpp"
#include "bpql/delay/simulator.hpp"

namespace bpql {
namespace {

FiniteMdp Toy(const std::string& name) {
  FiniteMdp mdp;
  EXPECT_TRUE(MakeToyMdp(name, 0.9, &mdp).ok());
  return mdp;
}

// The soft-optimal augmented policy's value dominates random softmax policies' values at
// every augmented state (tolerance 1e-8), and its own exact soft value is V̄* (1e-8).
TEST(PolicyIterationTest, OptimumDominatesAndIsSelfConsistent) {
  const FiniteMdp mdp = Toy("ring");
  for (double alpha : {0.0, 0.1}) {
    AugmentedSpace space;
    ASSERT_TRUE(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, 2, &space).ok());
    OptimalAugmented opt;
    ASSERT_TRUE(OptimalAugmentedPolicy(mdp, space, alpha, {}, &opt).ok());
    for (std::int64_t i = 0; i < space.size(); ++i) {
      Eigen::VectorXd e = Eigen::VectorXd::Zero(space.size());
      e[i] = 1.0;
      double v = 0.0;
      ASSERT_TRUE(ExactReturn(mdp, space, opt.policy, alpha, e, &v).ok());
      EXPECT_NEAR(v, opt.values[i], 1e-8);
      for (int seed = 0; seed < 3; ++seed) {
        double w = 0.0;
        ASSERT_TRUE(ExactReturn(mdp, space, SoftmaxPolicy(space, seed, 0.5), alpha, e, &w).ok());
        EXPECT_LE(w, opt.values[i] + 1e-8);
      }
    }
  }
}

// Exact BPQL policy iteration (both critics) never returns a policy better than the optimal
// augmented policy: every iterate's true soft return is <= the optimum + 1e-8.
TEST(PolicyIterationTest, NeverBeatsTheOptimum) {
  for (const std::string name : {"two-state", "ring", "gridworld"}) {
    const FiniteMdp mdp = Toy(name);
    for (int d : {1, 2, 3}) {
      AugmentedSpace space;
      ASSERT_TRUE(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, d, &space).ok());
      for (BetaCritic critic : {BetaCritic::kProjected, BetaCritic::kSampled}) {
        BpqlPolicyIterationOptions opt;
        opt.critic = critic;
        opt.alpha = 0.1;
        opt.max_iterations = 30;
        BpqlPolicyIterationResult r;
        ASSERT_TRUE(BpqlPolicyIteration(mdp, space, opt, &r).ok()) << name << " d=" << d;
        for (double v : r.returns) EXPECT_LE(v, r.optimal_return + 1e-8) << name << " d=" << d;
        // It does improve on the uniform start.
        EXPECT_GT(r.final_return, r.returns.front()) << name << " d=" << d << " " << BetaCriticName(critic);
      }
    }
  }
}

// At d = 0 the belief is the identity and both critics are the exact soft Q of π̄, so the
// iteration is soft policy iteration: it reaches the soft optimum of the plain MDP
// (returns within 1e-8, and the policy within 1e-6 of softmax(Q*/α)).
TEST(PolicyIterationTest, ReachesSoftOptimumWithoutDelay) {
  for (const std::string name : {"two-state", "ring", "gridworld"}) {
    const FiniteMdp mdp = Toy(name);
    AugmentedSpace space;
    ASSERT_TRUE(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, 0, &space).ok());
    for (BetaCritic critic : {BetaCritic::kProjected, BetaCritic::kSampled}) {
      BpqlPolicyIterationOptions opt;
      opt.critic = critic;
      opt.alpha = 0.1;
      BpqlPolicyIterationResult r;
      ASSERT_TRUE(BpqlPolicyIteration(mdp, space, opt, &r).ok());
      EXPECT_TRUE(r.converged) << name;
      EXPECT_NEAR(r.final_return, r.optimal_return, 1e-8) << name << " " << BetaCriticName(critic);
      OptimalAugmented best;
      ASSERT_TRUE(OptimalAugmentedPolicy(mdp, space, 0.1, {}, &best).ok());
      EXPECT_LT((r.policy - best.policy).cwiseAbs().maxCoeff(), 1e-6) << name;
    }
  }
}

// Returns from the CDMDP's first step: with uniform fillers the uniform policy's does not
// depend on the delay (it never looks at its input), and the optimum can only lose with a longer delay (an
// agent with delay d+1 can be simulated by one with delay d that ignores its newest
// observation). Tolerance 1e-9; fillers uniform and 'No-Op'.
TEST(PolicyIterationTest, ReturnFromStartIsComparableAcrossDelays) {
  for (const std::string name : {"two-state", "ring", "gridworld"}) {
    const FiniteMdp mdp = Toy(name);
    for (int filler : {-1, 0}) {
      double uniform0 = 0.0, previous_optimum = INFINITY;
      for (int d = 0; d <= 3; ++d) {
        AugmentedSpace space;
        ASSERT_TRUE(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, d, &space).ok());
        double uniform = 0.0, optimum = 0.0;
        ASSERT_TRUE(ReturnFromStart(mdp, space, UniformPolicy(space), 0.0, filler, &uniform).ok());
        if (d == 0) uniform0 = uniform;
        if (filler < 0) {  // with a 'No-Op' filler the first d actions are not uniform
          EXPECT_NEAR(uniform, uniform0, 1e-9) << name << " d=" << d;
        }
        OptimalAugmented best;
        ASSERT_TRUE(OptimalAugmentedPolicy(mdp, space, 0.0, {}, &best).ok());
        ASSERT_TRUE(ReturnFromStart(mdp, space, best.policy, 0.0, filler, &optimum).ok());
        EXPECT_LE(optimum, previous_optimum + 1e-9) << name << " d=" << d;
        EXPECT_GT(optimum, uniform);
        previous_optimum = optimum;
      }
    }
  }
}

TEST(PolicyIterationTest, ExactReturnRejectsBadInput) {
  const FiniteMdp mdp = Toy("two-state");
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(2, 2, 1, &space).ok());
  double v;
  EXPECT_FALSE(ExactReturn(mdp, space, UniformPolicy(space), 0.0, Eigen::VectorXd::Ones(3), &v).ok());
  RowMatrix bad = UniformPolicy(space);
  bad(0, 0) = 0.9;
  EXPECT_FALSE(ExactReturn(mdp, space, bad, 0.0, InitialAugmentedLaw(mdp, space, -1), &v).ok());
}

}  // namespace
}  // namespace bpql
