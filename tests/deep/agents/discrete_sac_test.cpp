// SAC's discrete losses (discrete_sac.cpp), through agents MakeAgent builds.
#include "deep/agents/discrete_sac.hpp"  // private headers (src/deep)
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

using bpql::testing::MinorFaults;

using testing::SmallConfig;

// A one-step task with 3 actions paying 0, 1 and 0.3 (terminal): discrete SAC's greedy
// action becomes arm 1, and its Q-values approach the payoffs.
TEST(DiscreteAgentTest, DiscreteSacFindsTheBestArmOfAOneStepTask) {
  Rng rng(9);
  AgentConfig c = SmallConfig(Algorithm::kSac, 2, 3, 0);
  c.discrete = true;
  std::unique_ptr<Agent> agent;
  ASSERT_TRUE(MakeAgent(c, rng, &agent).ok());
  const float payoff[3] = {0.0f, 1.0f, 0.3f};
  for (int i = 0; i < 1500; ++i) {
    const float s[2] = {static_cast<float>(rng.Uniform(-1, 1)), static_cast<float>(rng.Uniform(-1, 1))};
    const int arm = static_cast<int>(rng.UniformInt(3));
    float a[3] = {0, 0, 0};
    a[arm] = 1.0f;
    ExpandedTransition t{s, s, a, payoff[arm], s, s, true};
    AgentStep step;
    step.tuple = &t;
    agent->Observe(step);
  }
  UpdateStats first, last;
  for (int k = 0; k < 1000; ++k) {
    last = agent->Update(rng);
    if (k == 0) first = last;
  }
  EXPECT_LT(last.critic_loss, 0.1f * first.critic_loss);
  TemporaryBuffer buffer(2, 3, 0);
  for (int i = 0; i < 5; ++i) {
    const double s[2] = {rng.Uniform(-1, 1), rng.Uniform(-1, 1)};
    buffer.Reset(s, nullptr);
    float a[3];
    agent->Act(buffer, true, rng, a);
    EXPECT_EQ(a[1], 1.0f);
    EXPECT_EQ(a[0] + a[1] + a[2], 1.0f);
  }
}

TEST(DiscreteAgentTest, DiscreteUpdatesTouchNoNewPages) {
  ConfigureAllocator();
  for (Algorithm algo : {Algorithm::kBpql, Algorithm::kAugmentedSac, Algorithm::kDelayedSac}) {
    Rng rng(5);
    AgentConfig c = SmallConfig(algo, 4, 2, 15);
    c.discrete = true;
    c.hidden = {256, 256};
    c.batch_size = 256;
    c.replay_capacity = 512;
    std::unique_ptr<Agent> agent;
    ASSERT_TRUE(MakeAgent(c, rng, &agent).ok());
    std::vector<float> aug(4 + 30, 0.1f), s(4, 0.2f), act = {1.0f, 0.0f};
    ExpandedTransition t{aug.data(), s.data(), act.data(), 1.0f, aug.data(), s.data(), false};
    AgentStep step{s.data(), act.data(), 1.0f, s.data(), false, &t};
    for (int i = 0; i < 300; ++i) agent->Observe(step);
    for (int k = 0; k < 3; ++k) agent->Update(rng);
    const long before = MinorFaults();
    for (int k = 0; k < 10; ++k) agent->Update(rng);
    EXPECT_LE(MinorFaults() - before, 4) << AlgorithmName(algo);
  }
}

// Softmax and log-softmax of logits far apart stay finite and normalised.
TEST(DiscreteSacTest, SoftmaxIsStableAndNormalised) {
  Matrix logits(3, 2);
  logits << 1000.0f, 0.0f, 999.0f, 1.0f, -1000.0f, 2.0f;
  Matrix p(3, 2), log_p(3, 2);
  Softmax(logits, &p, &log_p);
  // Logits near 1000 are known to a float's spacing there (6e-5), and so is log Z.
  for (int b = 0; b < 2; ++b) {
    EXPECT_NEAR(p.col(b).sum(), 1.0f, 1e-4f);
    for (int k = 0; k < 3; ++k) {
      EXPECT_TRUE(std::isfinite(log_p(k, b)));
      EXPECT_NEAR(std::exp(log_p(k, b)), p(k, b), 1e-6f);
    }
  }
  EXPECT_NEAR(log_p(0, 0) - log_p(1, 0), 1.0f, 1e-4f);
  EXPECT_NEAR(p(2, 1) / p(1, 1), std::exp(1.0f), 1e-4f);
}

// The discrete networks: K logits, critics of the state with K outputs, target entropy
// 0.5 log K.
TEST(DiscreteSacTest, NetworkShapesAndTargetEntropy) {
  const std::unique_ptr<SacLosses> losses = MakeDiscreteSacLosses();
  AgentConfig c = SmallConfig(Algorithm::kBpql, 3, 4, 1);
  c.discrete = true;
  EXPECT_EQ(losses->ActorSizes(c, 7), (std::vector<int>{7, 32, 32, 4}));
  EXPECT_EQ(losses->CriticSizes(c, 3), (std::vector<int>{3, 32, 32, 4}));
  EXPECT_EQ(losses->DefaultTargetEntropy(c), 0.5f * std::log(4.0f));
}

}  // namespace
}  // namespace bpql::deep
