// AD-SAC (ad_sac.cpp): the actor on the d-delayed augmented state, the critic on the n-delayed
// augmented state (y_{m-n}, c_{m-n}, ..., c_{m-1}) formed in hindsight from the tuple's buffer;
// n = 0 is BPQL and n = d Augmented SAC, bit for bit (docs/ad-sac.md).
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "bpql/deep/agents/registry.hpp"
#include "deep/agents/seam_test_util.hpp"
#include "deep/agents/small_config.hpp"

namespace bpql::deep {
namespace {

TEST(AdSacTest, ActorSeesTheAugmentedStateAndTheCriticTheAuxiliaryState) {
  testing::SeamRun run(Algorithm::kAdSac, 1, 1, /*aux_delay=*/0);
  ASSERT_NE(run.algorithm, nullptr);
  EXPECT_EQ(run.algorithm->actor_view(), View::kAugmented);
  EXPECT_EQ(run.algorithm->critic_view(), View::kAuxAugmented);
  // n = 0: the replay holds what BPQL's holds (augmented states and original states).
  testing::ExpectReplayHoldsTheTuples(run, /*augmented=*/true, /*state=*/true);
  testing::ExpectActorInput(run, /*augmented=*/true);
  EXPECT_TRUE(run.algorithm->Check(run.config).ok());
  EXPECT_EQ(run.algorithm->model(), nullptr);
  // The slots: the augmented state (obs + d act) and the n-delayed one (obs + n act).
  AgentConfig c = run.config;
  for (int n = 0; n <= c.delay; ++n) {
    c.aux_delay = n;
    EXPECT_EQ(ViewDim(View::kAuxAugmented, c), 2 + n);
    const AgentAlgorithm::Slots slots = run.algorithm->ReplayDims(c);
    EXPECT_EQ(slots.augmented, 2 + c.delay);
    EXPECT_EQ(slots.state, 2 + n);
  }
}

TEST(AdSacTest, CheckRefusesAnAuxiliaryDelayOutsideZeroToD) {
  std::unique_ptr<AgentAlgorithm> a = MakeAgentAlgorithm(Algorithm::kAdSac);
  ASSERT_NE(a, nullptr);
  AgentConfig c = testing::SmallConfig(Algorithm::kAdSac, 3, 1, 4);
  for (int n : {0, 2, 4}) {
    c.aux_delay = n;
    EXPECT_TRUE(a->Check(c).ok()) << n;
  }
  for (const auto& [n, message] : {std::pair{-1, "--aux-delay: -1 is not >= 0"},
                                   std::pair{5, "--aux-delay: 5 is more than the total delay 4"}}) {
    c.aux_delay = n;
    const Status s = a->Check(c);
    EXPECT_FALSE(s.ok()) << n;
    EXPECT_EQ(s.message().rfind(message, 0), 0u) << s.message();
  }
  // MakeAgent refuses an auxiliary delay for any other algorithm.
  Rng rng(1);
  std::unique_ptr<Agent> agent;
  AgentConfig b = testing::SmallConfig(Algorithm::kBpql, 3, 1, 4);
  b.aux_delay = 1;
  const Status s = MakeAgent(b, rng, &agent);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("only --algo ad-sac has an auxiliary delay (--algo is bpql)"), std::string::npos)
      << s.message();
  b.aux_delay = 0;
  EXPECT_TRUE(MakeAgent(b, rng, &agent).ok());
}

// The counting task (seam_test_util.hpp) with d = 3 (observation delay 2, action delay 1), run
// with its own record of every episode's states y_0, y_1, ... (in the order they arrived) and
// actions c_0, c_1, ... (the d no-ops first): the stored critic states of tuple m are the
// hand-built (y_{m-n}, c_{m-n}, ..., c_{m-1}) and (y_{m+1-n}, c_{m+1-n}, ..., c_m), for each n.
TEST(AdSacTest, CriticStateIsTheHandBuiltNDelayedAugmentedState) {
  constexpr int kObs = 2, kD = 3;
  for (int n = 0; n <= kD; ++n) {
    SCOPED_TRACE("n = " + std::to_string(n));
    testing::CountingEnv env;
    DelayedEnvironment delayed(&env, 2, 1);
    TemporaryBuffer buffer(kObs, 1, kD);
    AgentConfig config = testing::SmallConfig(Algorithm::kAdSac, kObs, 1, kD);
    config.aux_delay = n;
    std::unique_ptr<AgentAlgorithm> algorithm = MakeAgentAlgorithm(Algorithm::kAdSac);
    ASSERT_TRUE(algorithm->Check(config).ok());
    Rng rng(1);
    algorithm->Init(config, rng);
    const AgentAlgorithm::Slots slots = algorithm->ReplayDims(config);
    ReplayMemory replay(slots.augmented, slots.state, 1, 1000);
    std::vector<std::vector<float>> expected, expected_next, expected_aug;
    int j = 0;
    for (std::uint64_t episode = 0; episode < 2; ++episode) {
      const double* y0 = delayed.Reset(episode);
      const float noop = 0.0f;
      buffer.Reset(y0, &noop);
      std::vector<std::vector<float>> y = {{static_cast<float>(y0[0]), static_cast<float>(y0[1])}};
      std::vector<float> c(kD, noop);
      DelayedFeedback f;
      do {
        const float a = 0.1f * static_cast<float>(j++ % 5) - 0.2f;
        const double applied = a;
        f = delayed.Step(&applied);
        c.push_back(a);
        y.push_back({static_cast<float>(f.observation[0]), static_cast<float>(f.observation[1])});
        const bool formed = buffer.Push(&a, f.observation, f.reward, f.terminated);
        const long m = static_cast<long>(y.size()) - 2;  // the transition y_m -> y_{m+1} arrived
        if (formed) {
          auto build = [&](long k) {
            std::vector<float> v = y[static_cast<std::size_t>(k - n)];
            for (long i = k - n; i < k; ++i) v.push_back(c[static_cast<std::size_t>(i)]);
            return v;
          };
          expected.push_back(build(m));
          expected_next.push_back(build(m + 1));
          // Sanity of the record: y_m is the tuple's state, s̄_m its augmented state.
          const ExpandedTransition& t = buffer.transition();
          EXPECT_EQ(std::vector<float>(t.state, t.state + kObs), y[static_cast<std::size_t>(m)]);
          std::vector<float> aug = y[static_cast<std::size_t>(m - kD)];
          for (long i = m - kD; i < m; ++i) aug.push_back(c[static_cast<std::size_t>(i)]);
          EXPECT_EQ(std::vector<float>(t.augmented_state, t.augmented_state + kObs + kD), aug);
          expected_aug.push_back(aug);
        }
        AgentStep step{y[y.size() - 2].data(), &a, static_cast<float>(f.reward), y.back().data(), f.terminated,
                       formed ? &buffer.transition() : nullptr};
        algorithm->Observe(step, &replay);
      } while (!f.done());
    }
    ASSERT_GT(expected.size(), 4u);
    ASSERT_EQ(replay.size(), static_cast<long>(expected.size()));
    // Every entry, by drawing many times and placing each draw at its index.
    ReplayMemory::Batch batch;
    replay.MakeBatch(static_cast<int>(replay.size()) * 40, &batch);
    Rng draw(5);
    replay.Sample(draw, &batch);
    ASSERT_EQ(batch.critic_state.rows(), kObs + n);
    std::vector<bool> seen(expected.size(), false);
    for (std::size_t b = 0; b < batch.drawn.size(); ++b) {
      const auto i = static_cast<std::size_t>(batch.drawn[b]);
      const auto col = static_cast<Eigen::Index>(b);
      seen[i] = true;
      EXPECT_EQ(testing::SeamRun::Column(batch.critic_state, col), expected[i]) << i;
      EXPECT_EQ(testing::SeamRun::Column(batch.next_critic_state, col), expected_next[i]) << i;
      EXPECT_EQ(testing::SeamRun::Column(batch.actor_state, col), expected_aug[i]) << i;
    }
    for (std::size_t i = 0; i < seen.size(); ++i) EXPECT_TRUE(seen[i]) << "entry " << i << " never drawn";
  }
}

// What an agent did on a scripted run: every action, every update's statistics, and the bytes
// of every file of its saved state.
struct Trace {
  std::vector<float> actions, stats;
  std::map<std::string, std::string> files;
};

std::string ReadBytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Runs the agent of `c` (seed 7) for `steps` agent steps on random observations and rewards
// (seed 11; episodes of 25 steps), through a real TemporaryBuffer: act (sampled), push, observe,
// and one update per step once the replay memory holds a minibatch.
Trace RunScripted(const AgentConfig& c, int steps) {
  Trace trace;
  Rng rng(7), world(11);
  std::unique_ptr<Agent> agent;
  const Status made = MakeAgent(c, rng, &agent);
  EXPECT_TRUE(made.ok()) << made.message();
  if (!made.ok()) return trace;
  TemporaryBuffer buffer(c.obs_dim, c.act_dim, c.delay);
  std::vector<double> obs(static_cast<std::size_t>(c.obs_dim));
  std::vector<float> noop(static_cast<std::size_t>(c.act_dim), 0.0f), action(noop.size()), observed(obs.size()),
      arrived(obs.size());
  if (c.discrete) noop[0] = 1.0f;
  auto fill = [&] {
    for (std::size_t i = 0; i < obs.size(); ++i) {
      obs[i] = world.Normal();
      arrived[i] = static_cast<float>(obs[i]);
    }
  };
  fill();
  buffer.Reset(obs.data(), noop.data());
  for (int k = 0; k < steps; ++k) {
    std::copy(buffer.latest_state(), buffer.latest_state() + c.obs_dim, observed.begin());
    agent->Act(buffer, false, rng, action.data());
    trace.actions.insert(trace.actions.end(), action.begin(), action.end());
    fill();
    const float reward = static_cast<float>(world.Normal());
    const bool terminated = k % 25 == 24;
    const bool formed = buffer.Push(action.data(), obs.data(), reward, terminated);
    AgentStep step{observed.data(), action.data(), reward, arrived.data(), terminated,
                   formed ? &buffer.transition() : nullptr};
    agent->Observe(step);
    if (agent->replay_size() >= c.batch_size) {
      const UpdateStats s = agent->Update(rng);
      trace.stats.insert(trace.stats.end(), {s.critic_loss, s.actor_loss, s.alpha, s.entropy, s.model_loss});
    }
    if (terminated) {
      fill();
      buffer.Reset(obs.data(), noop.data());
    }
  }
  const auto dir = std::filesystem::temp_directory_path() /
                   ("bpql_ad_sac_test_" + std::to_string(getpid()) + "_" + AlgorithmName(c.algorithm) + "_" +
                    std::to_string(c.aux_delay) + (c.discrete ? "_k" : ""));
  std::filesystem::create_directories(dir);
  EXPECT_TRUE(agent->Save(dir.string()).ok());
  EXPECT_TRUE(agent->SaveReplay((dir / "replay.bin").string()).ok());
  for (const auto& entry : std::filesystem::directory_iterator(dir))
    if (entry.path().filename() != "replay.bin") trace.files[entry.path().filename().string()] = ReadBytes(entry.path());
  std::filesystem::remove_all(dir);
  return trace;
}

// Bit for bit (memcmp: -0 and 0, NaN payloads all count).
bool SameBits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

AgentConfig Config(Algorithm algo, bool discrete, int aux_delay) {
  AgentConfig c = testing::SmallConfig(algo, 3, discrete ? 3 : 2, 3);
  c.discrete = discrete;
  c.hidden = {16, 16};
  c.batch_size = 16;
  c.aux_delay = aux_delay;
  return c;
}

// n = 0 is BPQL and n = d Augmented SAC: the same actions, update statistics, networks and
// optimiser states, bit for bit, over 182 updates, for continuous and discrete actions. At
// 0 < n < d the critic sees a different state, and the run differs from both (the comparison
// can fail).
TEST(AdSacTest, ZeroIsBpqlAndDIsAugmentedSacBitForBit) {
  for (bool discrete : {false, true}) {
    SCOPED_TRACE(discrete ? "discrete" : "continuous");
    constexpr int kSteps = 200;
    const Trace bpql = RunScripted(Config(Algorithm::kBpql, discrete, 0), kSteps);
    const Trace augmented = RunScripted(Config(Algorithm::kAugmentedSac, discrete, 0), kSteps);
    const Trace zero = RunScripted(Config(Algorithm::kAdSac, discrete, 0), kSteps);
    const Trace d = RunScripted(Config(Algorithm::kAdSac, discrete, 3), kSteps);
    const Trace middle = RunScripted(Config(Algorithm::kAdSac, discrete, 1), kSteps);
    ASSERT_GE(bpql.stats.size(), 5u * 150);
    EXPECT_TRUE(SameBits(zero.actions, bpql.actions));
    EXPECT_TRUE(SameBits(zero.stats, bpql.stats));
    EXPECT_EQ(zero.files, bpql.files);
    EXPECT_TRUE(SameBits(d.actions, augmented.actions));
    EXPECT_TRUE(SameBits(d.stats, augmented.stats));
    EXPECT_EQ(d.files, augmented.files);
    EXPECT_GE(bpql.files.size(), 6u);  // five networks and the optimiser state (and the temperature)
    // Controls: the two references differ, and so does the middle delay from each.
    EXPECT_FALSE(SameBits(bpql.stats, augmented.stats));
    EXPECT_FALSE(SameBits(middle.stats, bpql.stats));
    EXPECT_FALSE(SameBits(middle.stats, augmented.stats));
  }
}

// A saved ad-sac agent loads into a fresh one of the same configuration (the same policy,
// the same replay entries); an agent of another auxiliary delay refuses the files.
TEST(AdSacTest, SaveLoadRestoresAgentAndReplayAndOtherDelaysRefuseThem) {
  const AgentConfig c = Config(Algorithm::kAdSac, false, 2);
  Rng rng(1), other(2);
  std::unique_ptr<Agent> a, b, wrong;
  ASSERT_TRUE(MakeAgent(c, rng, &a).ok());
  ASSERT_TRUE(MakeAgent(c, other, &b).ok());
  TemporaryBuffer buffer(c.obs_dim, c.act_dim, c.delay);
  std::vector<double> y = {0.3, -0.2, 1.0};
  const std::vector<float> noop = {0.0f, 0.0f};
  buffer.Reset(y.data(), noop.data());
  std::vector<float> act = {0.5f, -0.25f};
  for (int k = 0; k < 40; ++k) {
    y[0] += 0.1;
    const bool formed = buffer.Push(act.data(), y.data(), 1.0, false);
    AgentStep step{buffer.latest_state(), act.data(), 1.0f, buffer.latest_state(), false,
                   formed ? &buffer.transition() : nullptr};
    a->Observe(step);
  }
  ASSERT_EQ(a->replay_size(), 40 - c.delay);
  for (int k = 0; k < 3; ++k) a->Update(rng);
  const auto dir = std::filesystem::temp_directory_path() / ("bpql_ad_sac_save_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  ASSERT_TRUE(a->Save(dir.string()).ok());
  ASSERT_TRUE(a->SaveReplay((dir / "replay.bin").string()).ok());
  ASSERT_TRUE(b->Load(dir.string()).ok());
  ASSERT_TRUE(b->LoadReplay((dir / "replay.bin").string()).ok());
  EXPECT_EQ(b->replay_size(), a->replay_size());
  float x[2], z[2];
  a->Act(buffer, true, rng, x);
  b->Act(buffer, true, rng, z);
  EXPECT_EQ(x[0], z[0]);
  EXPECT_EQ(x[1], z[1]);
  // The same updates from here (same generator state for both).
  Rng ra(9), rb(9);
  for (int k = 0; k < 3; ++k) {
    const UpdateStats sa = a->Update(ra), sb = b->Update(rb);
    EXPECT_EQ(sa.critic_loss, sb.critic_loss);
    EXPECT_EQ(sa.actor_loss, sb.actor_loss);
  }
  AgentConfig w = c;
  w.aux_delay = 1;
  ASSERT_TRUE(MakeAgent(w, rng, &wrong).ok());
  EXPECT_FALSE(wrong->Load(dir.string()).ok());
  EXPECT_FALSE(wrong->LoadReplay((dir / "replay.bin").string()).ok());
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace bpql::deep
