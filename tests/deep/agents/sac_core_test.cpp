// The SAC machinery every agent shares (sac_core.cpp), through the agents MakeAgent builds:
// checkpoints, allocation-free updates, and the thread count each agent carries.
#include "deep/agents/sac_core.hpp"  // private header (src/deep)

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "test_util.hpp"

#include "bpql/deep/agents/registry.hpp"
#include "deep/nn/gemm.hpp"  // private header (src/deep)
#include "deep/agents/small_config.hpp"

namespace bpql::deep {
namespace {

using testing::DelayedAlgorithms;
using testing::SmallConfig;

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

using bpql::testing::MinorFaults;

// An agent of the paper's sizes (HalfCheetah-sized states, d = 9, 256x256, batch 256) with 300
// identical tuples in its replay memory, and what it needs to act.
struct PaperSizedAgent {
  explicit PaperSizedAgent(Algorithm algo, int threads = 1) : rng(5) {
    AgentConfig c = SmallConfig(algo, 17, 6, 9);
    c.threads = threads;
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
  for (Algorithm algo : DelayedAlgorithms()) {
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
    for (Algorithm algo : DelayedAlgorithms()) {
      PaperSizedAgent a(algo, threads);
      ASSERT_TRUE(a.ok);
      for (int k = 0; k < 3; ++k) a.ActObserveUpdate();
      const long before = MallocCalls();
      for (int k = 0; k < 10; ++k) a.ActObserveUpdate();
      EXPECT_EQ(MallocCalls() - before, 0) << AlgorithmName(algo) << ", threads " << threads;
    }
  }
}

// With two threads the twin critics and the two actor passes run side by side, and the
// actor's products are split by rows: the same updates up to float rounding, for every agent.
TEST(AgentTest, TwoThreadUpdatesMatchOneThread) {
  for (Algorithm algo : DelayedAlgorithms()) {
    std::vector<UpdateStats> runs[2];
    for (int threads : {1, 2}) {
      Rng rng(21);
      AgentConfig c = SmallConfig(algo, 5, 2, 3);
      c.threads = threads;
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
    for (int k = 0; k < 5; ++k) {
      const UpdateStats &a = runs[0][k], &b = runs[1][k];
      EXPECT_NEAR(a.critic_loss, b.critic_loss, 1e-4f * (1.0f + std::abs(a.critic_loss))) << AlgorithmName(algo);
      EXPECT_NEAR(a.actor_loss, b.actor_loss, 1e-4f * (1.0f + std::abs(a.actor_loss))) << AlgorithmName(algo);
      EXPECT_NEAR(a.alpha, b.alpha, 1e-6f) << AlgorithmName(algo);
      EXPECT_NEAR(a.model_loss, b.model_loss, 1e-4f * (1.0f + std::abs(a.model_loss))) << AlgorithmName(algo);
    }
  }
}


// Fills `agent`'s replay memory with the same 300 random tuples (obs 5, act 2, d 3).
void FillReplay(Agent& agent) {
  Rng data(3);
  std::vector<float> aug(5 + 6), s(5), act(2), aug2(5 + 6), s2(5);
  for (int i = 0; i < 300; ++i) {
    for (auto* v : {&aug, &aug2, &s, &s2}) for (float& x : *v) x = static_cast<float>(data.Normal());
    for (float& x : act) x = static_cast<float>(data.Uniform(-1, 1));
    ExpandedTransition t{aug.data(), s.data(), act.data(), static_cast<float>(data.Normal()), aug2.data(), s2.data(),
                         i % 50 == 49};
    AgentStep step{s.data(), act.data(), t.reward, s2.data(), t.terminated, &t};
    agent.Observe(step);
  }
}

// The thread count is the agent's own, not the process's: a one-thread and a two-thread agent
// updated in turn give, each, the same bits as when it runs alone.
TEST(SacCoreTest, EachAgentKeepsItsOwnThreadCount) {
  for (bool discrete : {false, true}) {
    auto config = [&](int threads) {
      AgentConfig c = SmallConfig(Algorithm::kBpql, 5, 2, 3);
      c.hidden = {128, 128};
      c.batch_size = 128;
      c.discrete = discrete;
      c.threads = threads;
      return c;
    };
    std::vector<float> alone[2], together[2];
    for (int threads : {1, 2}) {
      Rng rng(21);
      std::unique_ptr<Agent> agent;
      ASSERT_TRUE(MakeAgent(config(threads), rng, &agent).ok());
      EXPECT_EQ(agent->config().threads, threads);
      FillReplay(*agent);
      for (int k = 0; k < 4; ++k) alone[threads - 1].push_back(agent->Update(rng).critic_loss);
    }
    Rng rng1(21), rng2(21);
    std::unique_ptr<Agent> one, two;
    ASSERT_TRUE(MakeAgent(config(1), rng1, &one).ok());
    ASSERT_TRUE(MakeAgent(config(2), rng2, &two).ok());
    FillReplay(*one);
    FillReplay(*two);
    for (int k = 0; k < 4; ++k) {
      together[1].push_back(two->Update(rng2).critic_loss);
      together[0].push_back(one->Update(rng1).critic_loss);
    }
    EXPECT_EQ(alone[0], together[0]) << "discrete " << discrete;
    EXPECT_EQ(alone[1], together[1]) << "discrete " << discrete;
  }
}

// A loaded checkpoint keeps the agent's thread count (the files hold none): a two-thread agent
// that saved and loaded itself updates exactly like one that did not.
TEST(SacCoreTest, LoadKeepsTheAgentsThreadCount) {
  AgentConfig c = SmallConfig(Algorithm::kDelayedSac, 5, 2, 3);
  c.hidden = {128, 128};
  c.model_hidden = {128, 128};
  c.batch_size = 128;
  c.threads = 2;
  Rng r1(8), r2(8);
  std::unique_ptr<Agent> a, b;
  ASSERT_TRUE(MakeAgent(c, r1, &a).ok());
  ASSERT_TRUE(MakeAgent(c, r2, &b).ok());
  const auto dir = std::filesystem::temp_directory_path() / ("bpql_sac_core_test_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  ASSERT_TRUE(b->Save(dir.string()).ok());
  ASSERT_TRUE(b->Load(dir.string()).ok());
  std::filesystem::remove_all(dir);
  FillReplay(*a);
  FillReplay(*b);
  for (int k = 0; k < 3; ++k) {
    const UpdateStats x = a->Update(r1), y = b->Update(r2);
    EXPECT_EQ(x.critic_loss, y.critic_loss);
    EXPECT_EQ(x.actor_loss, y.actor_loss);
    EXPECT_EQ(x.model_loss, y.model_loss);
  }
}

}  // namespace
}  // namespace bpql::deep
