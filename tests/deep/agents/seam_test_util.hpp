// Test helper for the per-algorithm files: a tiny task run through the delay wrapper and the
// temporary buffer the way the trainer does, every step handed to an AgentAlgorithm's
// Observe, with a copy of every step and tuple so that a test can say what the replay memory
// must hold.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "deep/agents/agent_algorithm.hpp"  // private header (src/deep)
#include "bpql/deep/agents/delayed_environment.hpp"
#include "bpql/deep/agents/replay_memory.hpp"
#include "bpql/deep/agents/temporary_buffer.hpp"

namespace bpql::deep::testing {

// Observation y_m = (m, 10 * episode + sum of the actions so far), reward r_m = 100 m + c_m,
// terminal after 7 transitions: every value says where it came from.
class CountingEnv final : public Environment {
 public:
  std::string name() const override { return "counting"; }
  int observation_dim() const override { return 2; }
  int action_dim() const override { return 1; }
  const std::vector<double>& action_low() const override { return low_; }
  const std::vector<double>& action_high() const override { return high_; }
  std::vector<double> NoOpAction() const override { return {0.0}; }
  int max_episode_steps() const override { return 50; }
  void Reset(std::uint64_t seed, double* obs) override {
    m_ = 0;
    sum_ = 10.0 * static_cast<double>(seed);
    obs[0] = m_;
    obs[1] = sum_;
  }
  StepResult Step(const double* action, double* obs) override {
    const double r = 100.0 * m_ + action[0];
    ++m_;
    sum_ += action[0];
    obs[0] = m_;
    obs[1] = sum_;
    return {r, m_ == 7, false};
  }

 private:
  std::vector<double> low_{-1.0}, high_{1.0};
  int m_ = 0;
  double sum_ = 0.0;
};

// What one step handed to Observe, copied.
struct StepCopy {
  std::vector<float> observed, action, next_observed;
  float reward = 0.0f;
  bool terminated = false;
};
// A tuple of Algorithm 1, copied.
struct TupleCopy {
  std::vector<float> augmented, state, action, next_augmented, next_state;
  float reward = 0.0f;
  bool terminated = false;
};

// Runs `algorithm` for two episodes of the counting task with observation delay 1 and action
// delay 1 (d = 2), actions c_j = 0.1 (j mod 5) - 0.2, into a replay memory made from its
// ReplayDims (ad-sac: with the auxiliary delay `aux_delay`).
struct SeamRun {
  explicit SeamRun(Algorithm algo, int delay_obs = 1, int delay_act = 1, int aux_delay = 0)
      : delayed(&env, delay_obs, delay_act), buffer(2, 1, delay_obs + delay_act) {
    config.algorithm = algo;
    config.obs_dim = 2;
    config.act_dim = 1;
    config.delay = delay_obs + delay_act;
    config.aux_delay = aux_delay;
    config.hidden.assign(1, 8);  // not `= {8}`: GCC 14 warns falsely (-Warray-bounds) on that assignment
    config.model_hidden.assign(1, 8);
    config.batch_size = 4;
    algorithm = MakeAgentAlgorithm(algo);
    if (algorithm == nullptr) return;
    const AgentAlgorithm::Slots slots = algorithm->ReplayDims(config);
    replay = std::make_unique<ReplayMemory>(slots.augmented, slots.state, 1, 1000);
    Rng rng(1);
    algorithm->Init(config, rng);
    int j = 0;
    for (std::uint64_t episode = 0; episode < 2; ++episode) {
      const double* y0 = delayed.Reset(episode);
      const float noop = 0.0f;
      buffer.Reset(y0, &noop);
      DelayedFeedback f;
      do {
        const float c = 0.1f * static_cast<float>(j++ % 5) - 0.2f;
        const std::vector<float> observed(buffer.latest_state(), buffer.latest_state() + 2);
        const double a = c;
        f = delayed.Step(&a);
        const bool formed = buffer.Push(&c, f.observation, f.reward, f.terminated);
        const std::vector<float> next = {static_cast<float>(f.observation[0]), static_cast<float>(f.observation[1])};
        AgentStep step{observed.data(), &c, static_cast<float>(f.reward), next.data(), f.terminated,
                       formed ? &buffer.transition() : nullptr};
        steps.push_back({observed, {c}, next, step.reward, step.terminated});
        if (formed) {
          const ExpandedTransition& t = buffer.transition();
          const int aug = buffer.augmented_dim();
          tuples.push_back({{t.augmented_state, t.augmented_state + aug},
                            {t.state, t.state + 2},
                            {t.action, t.action + 1},
                            {t.next_augmented_state, t.next_augmented_state + aug},
                            {t.next_state, t.next_state + 2},
                            t.reward,
                            t.terminated});
        }
        algorithm->Observe(step, replay.get());
      } while (!f.done());
    }
  }

  // Every stored entry, in the order of the Adds (one column each).
  ReplayMemory::Batch Entries() const {
    ReplayMemory::Batch batch;
    replay->MakeBatch(static_cast<int>(replay->size()) * 40, &batch);
    Rng rng(5);
    replay->Sample(rng, &batch);
    ReplayMemory::Batch ordered;
    replay->MakeBatch(static_cast<int>(replay->size()), &ordered);
    for (std::size_t b = 0; b < batch.drawn.size(); ++b) {
      const long i = batch.drawn[b];
      const Eigen::Index col = static_cast<Eigen::Index>(b);
      if (batch.actor_state.rows() > 0) {
        ordered.actor_state.col(i) = batch.actor_state.col(col);
        ordered.next_actor_state.col(i) = batch.next_actor_state.col(col);
      }
      if (batch.critic_state.rows() > 0) {
        ordered.critic_state.col(i) = batch.critic_state.col(col);
        ordered.next_critic_state.col(i) = batch.next_critic_state.col(col);
      }
      ordered.action.col(i) = batch.action.col(col);
      ordered.reward[i] = batch.reward[col];
      ordered.not_terminated[i] = batch.not_terminated[col];
      ordered.drawn[static_cast<std::size_t>(i)] = 1;
    }
    return ordered;
  }

  static std::vector<float> Column(const Eigen::MatrixXf& m, Eigen::Index i) {
    return {m.col(i).data(), m.col(i).data() + m.rows()};
  }

  CountingEnv env;
  DelayedEnvironment delayed;
  TemporaryBuffer buffer;
  AgentConfig config;
  std::unique_ptr<AgentAlgorithm> algorithm;
  std::unique_ptr<ReplayMemory> replay;
  std::vector<StepCopy> steps;
  std::vector<TupleCopy> tuples;
};

// The replay memory holds exactly the tuples, in the slots the views need (augmented states in
// the first, original states in the second; a slot no view needs has dimension 0).
inline void ExpectReplayHoldsTheTuples(const SeamRun& run, bool augmented, bool state) {
  ASSERT_EQ(run.replay->size(), static_cast<long>(run.tuples.size()));
  ASSERT_GT(run.tuples.size(), 4u);
  const ReplayMemory::Batch e = run.Entries();
  EXPECT_EQ(e.actor_state.rows(), augmented ? 2 + run.config.delay : 0);
  EXPECT_EQ(e.critic_state.rows(), state ? 2 : 0);
  for (std::size_t i = 0; i < run.tuples.size(); ++i) {
    const TupleCopy& t = run.tuples[i];
    const auto col = static_cast<Eigen::Index>(i);
    ASSERT_EQ(e.drawn[i], 1) << "entry " << i << " never drawn";
    if (augmented) {
      EXPECT_EQ(SeamRun::Column(e.actor_state, col), t.augmented) << i;
      EXPECT_EQ(SeamRun::Column(e.next_actor_state, col), t.next_augmented) << i;
    }
    if (state) {
      EXPECT_EQ(SeamRun::Column(e.critic_state, col), t.state) << i;
      EXPECT_EQ(SeamRun::Column(e.next_critic_state, col), t.next_state) << i;
    }
    EXPECT_EQ(e.action(0, col), t.action[0]) << i;
    EXPECT_EQ(e.reward[col], t.reward) << i;
    EXPECT_EQ(e.not_terminated[col], t.terminated ? 0.0f : 1.0f) << i;
  }
}

// The actor's input when acting: the buffer's augmented state or its latest observed state.
inline void ExpectActorInput(SeamRun& run, bool augmented) {
  const int dim = ViewDim(run.algorithm->actor_view(), run.config);
  Eigen::MatrixXf input = Eigen::MatrixXf::Zero(dim, 1);
  run.algorithm->ActorInput(run.buffer, &input);
  const float* expected = augmented ? run.buffer.augmented_state() : run.buffer.latest_state();
  EXPECT_EQ(dim, augmented ? run.buffer.augmented_dim() : 2);
  for (int i = 0; i < dim; ++i) EXPECT_EQ(input(i, 0), expected[i]) << i;
}

}  // namespace bpql::deep::testing
