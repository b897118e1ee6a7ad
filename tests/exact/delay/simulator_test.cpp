#include "bpql/delay/simulator.hpp"

#include <gtest/gtest.h>

#include <vector>

#include "bpql/delay/augmented.hpp"
#include "bpql/mdp/mdp.hpp"

namespace bpql {
namespace {

// Augmented index of (x_τ, u_τ..u_{τ+d-1}) read off the hidden trajectory.
std::int64_t AugmentedFromHistory(const AugmentedSpace& space, const std::vector<int>& x, const std::vector<int>& u,
                                  std::int64_t tau) {
  std::vector<int> window;
  for (int k = 0; k < space.delay(); ++k) window.push_back(u[static_cast<std::size_t>(tau + k)]);
  return space.Index(x[static_cast<std::size_t>(tau)], space.delay() == 0 ? 0 : space.WindowOf(window));
}

struct DelayCase {
  int observation, action;
};

std::string DelayCaseName(const ::testing::TestParamInfo<DelayCase>& p) {
  return "obs" + std::to_string(p.param.observation) + "_act" + std::to_string(p.param.action);
}

class SimulatorAlignment : public ::testing::TestWithParam<DelayCase> {};

// Every tuple, from the very first step of every episode, is exactly
// (s̄_τ, x_{τ+d}, u_{τ+d}, R(x_{τ+d}, u_{τ+d}), s̄_{τ+1}, x_{τ+d+1}) of the hidden trajectory,
// comes out at step τ + d + d_o, and its action is the one the agent chose in s̄_τ.
TEST_P(SimulatorAlignment, TuplesMatchHiddenTrajectory) {
  const DelayCase c = GetParam();
  FiniteMdp mdp;
  ASSERT_TRUE(MakeGarnet(5, 3, 3, 11, 0.9, &mdp).ok());
  SimulatorOptions opt;
  opt.observation_delay = c.observation;
  opt.action_delay = c.action;
  opt.horizon = 25;
  opt.seed = 7;
  opt.record_history = true;
  DelayedEnvironment env;
  ASSERT_TRUE(DelayedEnvironment::Create(mdp, opt, &env).ok());
  const int d = c.observation + c.action, d_o = c.observation;
  const AugmentedSpace& space = env.space();
  ASSERT_EQ(space.delay(), d);
  Rng agent(99);
  for (int episode = 0; episode < 4; ++episode) {
    if (episode > 0) env.Reset();
    std::vector<std::int64_t> seen(static_cast<std::size_t>(opt.horizon), -1);  // s̄ the agent acted on, by step
    std::vector<int> chosen(static_cast<std::size_t>(opt.horizon), -1);
    std::vector<StepOutcome> outcomes;
    std::int64_t next_tau = 0;
    while (!env.episode_done()) {
      const std::int64_t t = env.step();
      ASSERT_EQ(env.NeedsDecision(), t >= d_o) << "t=" << t;
      int a = static_cast<int>(agent.UniformInt(3));
      if (env.NeedsDecision()) {
        seen[static_cast<std::size_t>(t)] = env.CurrentAugmentedState();
        chosen[static_cast<std::size_t>(t)] = a;
      } else {
        a = -1;  // ignored: a filler is used
      }
      StepOutcome out;
      ASSERT_TRUE(env.Step(a, &out).ok());
      EXPECT_EQ(out.step, t);
      EXPECT_EQ(out.decided, t >= d_o);
      if (out.decided) {
        EXPECT_EQ(out.action, a);
      }
      // Tuples begin exactly at step d + d_o and follow τ = 0, 1, 2, ...
      EXPECT_EQ(out.has_transition, t >= d + d_o) << "t=" << t;
      if (out.has_transition) {
        EXPECT_EQ(out.transition.tau, next_tau);
        EXPECT_EQ(out.transition.tau, t - d - d_o);
        ++next_tau;
      }
      outcomes.push_back(out);
    }
    EXPECT_EQ(next_tau, opt.horizon - d - d_o);
    StepOutcome extra;
    EXPECT_FALSE(env.Step(0, &extra).ok());

    const std::vector<int>& x = env.history_states();
    const std::vector<int>& u = env.history_actions();
    const std::vector<double>& r = env.history_rewards();
    ASSERT_EQ(x.size(), static_cast<std::size_t>(opt.horizon + 1));
    ASSERT_EQ(u.size(), static_cast<std::size_t>(opt.horizon + c.action));
    ASSERT_EQ(r.size(), static_cast<std::size_t>(opt.horizon));
    for (std::int64_t k = 0; k < opt.horizon; ++k) {
      const auto sk = static_cast<std::size_t>(k);
      // The hidden trajectory is a trajectory of the MDP, with the action delayed by d_a.
      EXPECT_GT(mdp.P(u[sk]).coeff(x[sk], x[sk + 1]), 0.0);
      EXPECT_EQ(r[sk], mdp.rewards(x[sk], u[sk]));
      const StepOutcome& out = outcomes[sk];
      EXPECT_EQ(u[static_cast<std::size_t>(k + c.action)], out.action) << "a_t is applied at t + d_a";
      EXPECT_EQ(out.observed_before, k >= d_o ? x[static_cast<std::size_t>(k - d_o)] : -1);
      EXPECT_EQ(out.observed_after, k + 1 >= d_o ? x[static_cast<std::size_t>(k + 1 - d_o)] : -1);
      EXPECT_EQ(out.reward_delivered, k >= d_o);
      if (k >= d_o) {
        EXPECT_EQ(out.delivered_reward, r[static_cast<std::size_t>(k - d_o)]);
        EXPECT_EQ(seen[sk], AugmentedFromHistory(space, x, u, k - d_o)) << "t=" << k;
      }
      if (!out.has_transition) continue;
      const DelayedTransition& tr = out.transition;
      const std::int64_t tau = tr.tau;
      const auto st = static_cast<std::size_t>(tau);
      EXPECT_EQ(tr.augmented_state, AugmentedFromHistory(space, x, u, tau));
      EXPECT_EQ(tr.state, x[st + d]);
      EXPECT_EQ(tr.action, u[st + d]);
      EXPECT_EQ(tr.reward, r[st + d]);
      EXPECT_EQ(tr.next_augmented_state, AugmentedFromHistory(space, x, u, tau + 1));
      EXPECT_EQ(tr.next_state, x[st + d + 1]);
      // The tuple's s̄ is what the agent saw when it chose the tuple's action (at step τ + d_o).
      EXPECT_EQ(tr.augmented_state, seen[static_cast<std::size_t>(tau + d_o)]);
      EXPECT_EQ(tr.action, chosen[static_cast<std::size_t>(tau + d_o)]);
      // The pending window of s̄_{τ+1} is that of s̄_τ shifted by the tuple's action.
      EXPECT_EQ(space.WindowOf(tr.next_augmented_state), space.NextWindow(space.WindowOf(tr.augmented_state), tr.action));
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Delays, SimulatorAlignment,
                         ::testing::Values(DelayCase{0, 0}, DelayCase{1, 0}, DelayCase{3, 0}, DelayCase{0, 1},
                                           DelayCase{0, 3}, DelayCase{1, 2}, DelayCase{2, 2}),
                         DelayCaseName);

TEST(SimulatorTest, SameSeedSameStreamAndNoOpFillers) {
  FiniteMdp mdp;
  ASSERT_TRUE(MakeToyMdp("ring", 0.9, &mdp).ok());
  SimulatorOptions opt;
  opt.observation_delay = 2;
  opt.action_delay = 1;
  opt.filler_action = 1;
  opt.seed = 5;
  opt.record_history = true;
  DelayedEnvironment a, b;
  ASSERT_TRUE(DelayedEnvironment::Create(mdp, opt, &a).ok());
  ASSERT_TRUE(DelayedEnvironment::Create(mdp, opt, &b).ok());
  for (int t = 0; t < 500; ++t) {
    StepOutcome oa, ob;
    ASSERT_TRUE(a.Step(t % 2, &oa).ok());
    ASSERT_TRUE(b.Step(t % 2, &ob).ok());
    EXPECT_FALSE(oa.episode_end);  // continuing mode
    ASSERT_EQ(oa.has_transition, ob.has_transition);
    if (oa.has_transition) {
      EXPECT_EQ(oa.transition.augmented_state, ob.transition.augmented_state);
      EXPECT_EQ(oa.transition.next_state, ob.transition.next_state);
    }
  }
  // The first d = 3 applied actions are the 'No-Op' filler 1.
  for (int k = 0; k < 3; ++k) EXPECT_EQ(a.history_actions()[static_cast<std::size_t>(k)], 1);
  const Eigen::VectorXd law = InitialAugmentedLaw(mdp, a.space(), 1);
  EXPECT_NEAR(law.sum(), 1.0, 1e-12);
  EXPECT_EQ(law[a.space().Index(0, a.space().WindowOf(std::vector<int>{1, 1, 1}))], 1.0);
  EXPECT_NEAR(InitialAugmentedLaw(mdp, a.space(), -1).sum(), 1.0, 1e-12);
}

// The law of the hidden state x_{τ+d} given s̄_τ in the emitted tuples is the contract's
// belief b(s̄_τ) = e_s P_{a_1}..P_{a_d}: the simulator and the exact tabular core agree on
// what s̄ means. 200 000 continuing steps on the ring with a combined delay (d_o = 1,
// d_a = 1); tolerance 0.02 on each probability for augmented states seen >= 2000 times
// (binomial standard error <= 0.011).
TEST(SimulatorTest, HiddenStateFollowsBelief) {
  FiniteMdp mdp;
  ASSERT_TRUE(MakeToyMdp("ring", 0.9, &mdp).ok());
  SimulatorOptions opt;
  opt.observation_delay = 1;
  opt.action_delay = 1;
  opt.seed = 3;
  DelayedEnvironment env;
  ASSERT_TRUE(DelayedEnvironment::Create(mdp, opt, &env).ok());
  const AugmentedSpace& space = env.space();
  const RowMatrix belief = BeliefMatrix(mdp, space);
  RowMatrix counts = RowMatrix::Zero(space.size(), mdp.num_states);
  Rng agent(1);
  for (int t = 0; t < 200000; ++t) {
    StepOutcome out;
    ASSERT_TRUE(env.Step(static_cast<int>(agent.UniformInt(2)), &out).ok());
    if (out.has_transition) counts(out.transition.augmented_state, out.transition.state) += 1.0;
  }
  int checked = 0;
  for (std::int64_t i = 0; i < space.size(); ++i) {
    const double total = counts.row(i).sum();
    if (total < 2000) continue;
    ++checked;
    for (int s = 0; s < mdp.num_states; ++s) EXPECT_NEAR(counts(i, s) / total, belief(i, s), 0.02) << space.Describe(i);
  }
  EXPECT_EQ(checked, space.size());
}

TEST(SimulatorTest, RejectsBadOptions) {
  FiniteMdp mdp;
  ASSERT_TRUE(MakeToyMdp("two-state", 0.9, &mdp).ok());
  DelayedEnvironment env;
  SimulatorOptions opt;
  opt.observation_delay = -1;
  EXPECT_FALSE(DelayedEnvironment::Create(mdp, opt, &env).ok());
  opt.observation_delay = 0;
  opt.filler_action = 2;
  EXPECT_FALSE(DelayedEnvironment::Create(mdp, opt, &env).ok());
  opt.filler_action = -1;
  ASSERT_TRUE(DelayedEnvironment::Create(mdp, opt, &env).ok());
  StepOutcome out;
  EXPECT_FALSE(env.Step(5, &out).ok());
}

}  // namespace
}  // namespace bpql
