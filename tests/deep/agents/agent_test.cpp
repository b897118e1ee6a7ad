#include "bpql/deep/agents/agent.hpp"

#include <unistd.h>

#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "test_util.hpp"

#include "deep/nn/gemm.hpp"  // private header (src/deep)
#include "bpql/deep/nn/parallel.hpp"

namespace bpql::deep {
namespace {

AgentConfig SmallConfig(Algorithm algorithm, int obs_dim, int act_dim, int delay) {
  AgentConfig c;
  c.algorithm = algorithm;
  c.obs_dim = obs_dim;
  c.act_dim = act_dim;
  c.delay = delay;
  c.hidden = {32, 32};
  c.model_hidden = {32, 32};
  c.batch_size = 64;
  c.replay_capacity = 5000;
  c.lr = 1e-3f;
  return c;
}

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

TEST(AgentTest, SaveLoadRestoresTheSamePolicy) {
  Rng rng(1), other(2);
  std::unique_ptr<Agent> a, b;
  const AgentConfig c = SmallConfig(Algorithm::kBpql, 3, 1, 2);
  ASSERT_TRUE(MakeAgent(c, rng, &a).ok());
  ASSERT_TRUE(MakeAgent(c, other, &b).ok());
  const auto dir = std::filesystem::temp_directory_path() / ("bpql_agent_test_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  ASSERT_TRUE(a->Save(dir.string()).ok());
  ASSERT_TRUE(b->Load(dir.string()).ok());
  TemporaryBuffer buffer(3, 1, 2);
  const double y0[3] = {0.3, -0.2, 1.0};
  const float noop = 0.25f;
  buffer.Reset(y0, &noop);
  float x = 0, y = 0;
  a->Act(buffer, true, rng, &x);
  b->Act(buffer, true, rng, &y);
  EXPECT_EQ(x, y);
  // A differently shaped agent refuses the files.
  std::unique_ptr<Agent> wrong;
  ASSERT_TRUE(MakeAgent(SmallConfig(Algorithm::kBpql, 3, 1, 4), rng, &wrong).ok());
  const Status s = wrong->Load(dir.string());
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("actor.bin"), std::string::npos) << s.message();
  std::filesystem::remove_all(dir);
}

TEST(AgentTest, ConfigurationErrorsAreReported) {
  Rng rng(0);
  std::unique_ptr<Agent> agent;
  EXPECT_FALSE(MakeAgent(SmallConfig(Algorithm::kSac, 3, 1, 2), rng, &agent).ok());
  EXPECT_FALSE(MakeAgent(SmallConfig(Algorithm::kBpql, 0, 1, 2), rng, &agent).ok());
  Algorithm algo;
  EXPECT_TRUE(ParseAlgorithm("augmented-sac", &algo).ok());
  EXPECT_EQ(algo, Algorithm::kAugmentedSac);
  EXPECT_EQ(AlgorithmName(algo), "augmented-sac");
  EXPECT_FALSE(ParseAlgorithm("td3", &algo).ok());
}

using bpql::testing::MinorFaults;

// An agent of the paper's sizes (HalfCheetah-sized states, d = 9, 256x256, batch 256) with 300
// identical tuples in its replay memory, and what it needs to act.
struct PaperSizedAgent {
  explicit PaperSizedAgent(Algorithm algo) : rng(5) {
    AgentConfig c = SmallConfig(algo, 17, 6, 9);
    c.hidden = {256, 256};
    c.model_hidden = {256, 256};
    c.batch_size = 256;
    c.replay_capacity = 512;
    ok = MakeAgent(c, rng, &agent).ok();
    if (!ok) return;
    buffer.Reset(first.data(), noop.data());
    for (int i = 0; i < 300; ++i) agent->Observe(step);
  }
  // One training step: act on the buffer's augmented state, store a tuple, update.
  void ActObserveUpdate() {
    agent->Act(buffer, false, rng, chosen.data());
    agent->Observe(step);
    agent->Update(rng);
  }

  Rng rng;
  bool ok = false;
  std::unique_ptr<Agent> agent;
  std::vector<float> aug = std::vector<float>(17 + 54, 0.1f), s = std::vector<float>(17, 0.2f),
                     act = std::vector<float>(6, 0.0f), noop = std::vector<float>(6, 0.0f), chosen = std::vector<float>(6);
  std::vector<double> first = std::vector<double>(17, 0.3);
  ExpandedTransition t{aug.data(), s.data(), act.data(), 1.0f, aug.data(), s.data(), false};
  AgentStep step{s.data(), act.data(), 1.0f, s.data(), false, &t};
  TemporaryBuffer buffer{17, 6, 9};
};

// Every agent's update is allocation-free: after warm-up, updates of the paper-sized
// networks touch no new pages.
TEST(AgentTest, UpdatesTouchNoNewPagesForEveryAlgorithm) {
  ConfigureAllocator();
  for (Algorithm algo : {Algorithm::kBpql, Algorithm::kAugmentedSac, Algorithm::kNormalSac,
                         Algorithm::kDelayedSac}) {
    PaperSizedAgent a(algo);
    ASSERT_TRUE(a.ok);
    for (int k = 0; k < 3; ++k) a.agent->Update(a.rng);
    const long before = MinorFaults();
    for (int k = 0; k < 10; ++k) a.agent->Update(a.rng);
    EXPECT_LE(MinorFaults() - before, 4) << AlgorithmName(algo);
  }
}

// Training alternates acting (batch 1) and updating (batch 256): after a warm-up neither
// calls malloc at all, on one thread or two, for every agent (the kernel's packing buffers,
// the noise and squashed-Gaussian scratch only grow; the worker thread allocates nothing).
TEST(AgentTest, ActingAndUpdatingCallNoMalloc) {
  using bpql::testing::MallocCalls;
  // Without the AVX-512 kernel (not built, no AVX-512, BPQL_GEMM=eigen) the products are Eigen's, whose GEMM takes its blocking
  // workspace from malloc on every call; there only the page faults are bounded (above).
  if (!GemmAvailable()) GTEST_SKIP() << "AVX-512 kernel not available: Eigen's GEMM mallocs its workspace";
  for (int threads : {1, 2}) {
    SetMlpThreads(threads);
    for (Algorithm algo : {Algorithm::kBpql, Algorithm::kAugmentedSac, Algorithm::kNormalSac,
                           Algorithm::kDelayedSac}) {
      PaperSizedAgent a(algo);
      ASSERT_TRUE(a.ok);
      for (int k = 0; k < 3; ++k) a.ActObserveUpdate();
      const long before = MallocCalls();
      for (int k = 0; k < 10; ++k) a.ActObserveUpdate();
      EXPECT_EQ(MallocCalls() - before, 0) << AlgorithmName(algo) << ", threads " << threads;
    }
  }
  SetMlpThreads(1);
}

// With two threads the twin critics and the two actor passes run side by side, and the
// actor's products are split by rows: the same updates up to float rounding, for every agent.
TEST(AgentTest, TwoThreadUpdatesMatchOneThread) {
  for (Algorithm algo : {Algorithm::kBpql, Algorithm::kAugmentedSac, Algorithm::kNormalSac,
                         Algorithm::kDelayedSac}) {
    std::vector<UpdateStats> runs[2];
    for (int threads : {1, 2}) {
      SetMlpThreads(threads);
      Rng rng(21);
      AgentConfig c = SmallConfig(algo, 5, 2, 3);
      c.hidden = {128, 128};  // wide enough that the actor's products are split
      c.batch_size = 128;
      std::unique_ptr<Agent> agent;
      ASSERT_TRUE(MakeAgent(c, rng, &agent).ok());
      Rng data(3);
      std::vector<float> aug(5 + 6), s(5), act(2), aug2(5 + 6), s2(5);
      for (int i = 0; i < 400; ++i) {
        for (auto* v : {&aug, &aug2, &s, &s2}) for (float& x : *v) x = static_cast<float>(data.Normal());
        for (float& x : act) x = static_cast<float>(data.Uniform(-1, 1));
        ExpandedTransition t{aug.data(), s.data(), act.data(), static_cast<float>(data.Normal()), aug2.data(),
                             s2.data(), i % 50 == 49};
        AgentStep step{s.data(), act.data(), t.reward, s2.data(), t.terminated, &t};
        agent->Observe(step);
      }
      for (int k = 0; k < 5; ++k) runs[threads - 1].push_back(agent->Update(rng));
    }
    SetMlpThreads(1);
    for (int k = 0; k < 5; ++k) {
      const UpdateStats &a = runs[0][k], &b = runs[1][k];
      EXPECT_NEAR(a.critic_loss, b.critic_loss, 1e-4f * (1.0f + std::abs(a.critic_loss))) << AlgorithmName(algo);
      EXPECT_NEAR(a.actor_loss, b.actor_loss, 1e-4f * (1.0f + std::abs(a.actor_loss))) << AlgorithmName(algo);
      EXPECT_NEAR(a.alpha, b.alpha, 1e-6f) << AlgorithmName(algo);
      EXPECT_NEAR(a.model_loss, b.model_loss, 1e-4f * (1.0f + std::abs(a.model_loss))) << AlgorithmName(algo);
    }
  }
}

}  // namespace
}  // namespace bpql::deep

namespace bpql::deep {
namespace {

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

}  // namespace
}  // namespace bpql::deep
