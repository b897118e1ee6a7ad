// SAC's continuous losses (continuous_sac.cpp), through an agent MakeAgent builds.
#include "deep/agents/continuous_sac.hpp"  // private headers (src/deep)
#include "deep/agents/sac_core.hpp"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "test_util.hpp"

#include "bpql/deep/agents/registry.hpp"
#include "deep/agents/small_config.hpp"

namespace bpql::deep {
namespace {

using testing::SmallConfig;

// A one-step task (every transition terminal) with reward -(a - 0.5)^2 for a unit action a:
// the soft-optimal policy's mean action tends to 0.5 as the temperature falls.
TEST(AgentTest, SacLearnsTheOptimalActionOfAOneStepTask) {
  Rng rng(3);
  std::unique_ptr<Agent> agent;
  ASSERT_TRUE(MakeAgent(SmallConfig(Algorithm::kSac, 2, 1, 0), rng, &agent).ok());
  TemporaryBuffer buffer(2, 1, 0);
  for (int i = 0; i < 2000; ++i) {
    const double s[2] = {rng.Uniform(-1, 1), rng.Uniform(-1, 1)};
    const float fs[2] = {static_cast<float>(s[0]), static_cast<float>(s[1])};
    const float a = static_cast<float>(rng.Uniform(-1, 1));
    ExpandedTransition t;
    t.augmented_state = fs;
    t.state = fs;
    t.action = &a;
    t.reward = -(a - 0.5f) * (a - 0.5f);
    t.next_augmented_state = fs;
    t.next_state = fs;
    t.terminated = true;
    AgentStep step;
    step.tuple = &t;
    agent->Observe(step);
  }
  UpdateStats first, last;
  for (int k = 0; k < 1500; ++k) {
    last = agent->Update(rng);
    if (k == 0) first = last;
  }
  EXPECT_LT(last.critic_loss, first.critic_loss);
  EXPECT_LT(last.alpha, first.alpha);  // entropy above -|A| = -1 drives alpha down
  for (int i = 0; i < 5; ++i) {
    const double s[2] = {rng.Uniform(-1, 1), rng.Uniform(-1, 1)};
    buffer.Reset(s, nullptr);
    float a = 0.0f;
    agent->Act(buffer, true, rng, &a);
    EXPECT_NEAR(a, 0.5f, 0.12f);
  }
}

// The continuous networks: an actor with a mean and a log standard deviation per action
// component, critics of (state, action) with one output, target entropy -|A|.
TEST(ContinuousSacTest, NetworkShapesAndTargetEntropy) {
  const std::unique_ptr<SacLosses> losses = MakeContinuousSacLosses();
  const AgentConfig c = SmallConfig(Algorithm::kBpql, 3, 2, 1);
  EXPECT_EQ(losses->ActorSizes(c, 5), (std::vector<int>{5, 32, 32, 4}));
  EXPECT_EQ(losses->CriticSizes(c, 3), (std::vector<int>{5, 32, 32, 1}));
  EXPECT_EQ(losses->DefaultTargetEntropy(c), -2.0f);
  // FLOPs of an update: target (actor + 2 critics), critic steps (forward and backward without
  // the input gradient), actor step (forward, critics forward with input gradient, backward).
  Rng rng(1);
  std::unique_ptr<Agent> agent;
  ASSERT_TRUE(MakeAgent(c, rng, &agent).ok());
  const double ma = 5 * 32 + 32 * 32 + 32 * 4, mq = 5 * 32 + 32 * 32 + 32 * 1;
  const double macs = (ma + 2 * mq) + 2 * (3 * mq - 5 * 32) + (ma + 4 * mq + 2 * ma - 5 * 32);
  EXPECT_EQ(agent->FlopsPerUpdate(), 2.0 * macs * c.batch_size);
}

}  // namespace
}  // namespace bpql::deep
