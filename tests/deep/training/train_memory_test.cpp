#include "bpql/deep/training/train_memory.hpp"

#include <malloc.h>

#include <cmath>
#include <limits>
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "bpql/deep/agents/agent.hpp"
#include "bpql/deep/agents/delayed_environment.hpp"
#include "bpql/deep/agents/temporary_buffer.hpp"
#include "bpql/deep/agents/registry.hpp"
#include "bpql/deep/envs/env.hpp"
#include "bpql/deep/training/trainer.hpp"

namespace bpql::deep {
namespace {

// Bytes the heap holds for the process (all arenas, mmap'd chunks included), chunk headers
// counted: a slight overcount of what the program asked for.
std::uint64_t HeapInUse() {
  const struct mallinfo2 m = mallinfo2();
  return m.uordblks + m.hblkhd;
}

TrainConfig Config(Algorithm algo, int delay, std::vector<int> hidden, int batch, long replay) {
  TrainConfig c;
  c.obs_delay = delay;
  c.agent.algorithm = algo;
  c.agent.hidden = std::move(hidden);
  c.agent.model_hidden = {96, 96};
  c.agent.batch_size = batch;
  c.agent.replay_capacity = replay;
  return c;
}

// What the agent of `c` on a task of `shape` really holds after it was built, its replay
// memory partly filled and one update run (which allocates the per-thread sampling and
// product scratch on first use).
std::uint64_t MeasureAgentBytes(const TrainConfig& c, const TrainShape& shape) {
  AgentConfig ac = c.agent;
  ac.obs_dim = shape.obs_dim;
  ac.act_dim = shape.act_width;
  ac.discrete = shape.discrete;
  ac.delay = c.obs_delay + c.action_delay;
  const int aug = ac.obs_dim + ac.delay * ac.act_dim;
  std::vector<float> state(static_cast<std::size_t>(aug), 0.1f), action(static_cast<std::size_t>(ac.act_dim), 0.0f);
  action[0] = 1.0f;  // one-hot for a discrete agent
  ExpandedTransition t;
  t.augmented_state = t.next_augmented_state = state.data();
  t.state = t.next_state = state.data();
  t.action = action.data();
  AgentStep step;
  step.observed_state = step.next_observed_state = state.data();
  step.action = action.data();
  step.tuple = &t;
  Rng rng(7);
  auto build_and_update = [&](std::unique_ptr<Agent>* agent) {
    EXPECT_TRUE(MakeAgent(ac, rng, agent).ok());
    for (int i = 0; i < 2 * ac.batch_size; ++i) (*agent)->Observe(step);
    (*agent)->Update(rng);
  };
  // A first agent takes the per-thread scratch (kept by the threads, counted apart in the
  // estimate); the second one then holds only its own memory.
  {
    std::unique_ptr<Agent> warm;
    build_and_update(&warm);
  }
  const std::uint64_t before = HeapInUse();
  std::unique_ptr<Agent> agent;
  build_and_update(&agent);
  const std::uint64_t after = HeapInUse();
  return after > before ? after - before : 0;
}

// The estimate against the bytes the agent holds, for configurations of every agent kind:
// everything the agent allocates is counted (measured <= estimate), and the estimate is
// within 10% of it (malloc's chunk headers are in the measurement, small vectors and
// the Adam and temperature scalars in neither). The per-thread scratch is an upper bound
// by construction (gemm.cpp's block sizes) and not measured here.
TEST(TrainMemoryTest, EstimateBoundsTheBytesTheAgentHoldsWithin10Percent) {
  struct Case {
    TrainConfig config;
    TrainShape shape;
  };
  const TrainShape pendulum{3, 1, 1, false}, cheetah{17, 6, 6, false}, cartpole{4, 2, 1, true};
  std::vector<Case> cases = {
      {Config(Algorithm::kAugmentedSac, 5, {128, 128}, 64, 20000), cheetah},
      {Config(Algorithm::kNormalSac, 2, {96, 64}, 32, 30000), cheetah},
      {Config(Algorithm::kSac, 0, {128, 128, 128}, 64, 20000), pendulum},
  };
  // Every algorithm of the registry on a continuous and a discrete task (sac undelayed,
  // ad-sac with the auxiliary delay n = d).
  for (Algorithm algo : RegisteredAlgorithms())
    for (const TrainShape& shape : {cheetah, cartpole}) {
      Case k{Config(algo, algo == Algorithm::kSac ? 0 : 3, {128, 128}, 64, 20000), shape};
      if (algo == Algorithm::kAdSac) k.config.agent.aux_delay = 3;  // n = d: a hand-made tuple carries it
      cases.push_back(k);
    }
  for (const Case& k : cases) {
    TrainMemory m;
    ASSERT_TRUE(EstimateTrainMemory(k.config, k.shape, &m).ok());
    EXPECT_FALSE(m.overflow);
    const double estimate = static_cast<double>(m.networks + m.activations + m.replay);
    const double measured = static_cast<double>(MeasureAgentBytes(k.config, k.shape));
    SCOPED_TRACE(AlgorithmName(k.config.agent.algorithm) + " obs " + std::to_string(k.shape.obs_dim) + ": estimate " +
                 std::to_string(estimate) + ", measured " + std::to_string(measured));
    EXPECT_GE(estimate, measured);
    EXPECT_LE(estimate, 1.10 * measured);
  }
}

// The delay buffers of one environment (the estimate counts two: training and evaluation).
TEST(TrainMemoryTest, DelayBuffersAreCountedWithin35Percent) {
  TrainConfig c = Config(Algorithm::kBpql, 400, {8}, 8, 100);
  c.action_delay = 100;
  TrainMemory m;
  ASSERT_TRUE(EstimateTrainMemory(c, {3, 1, 1, false}, &m).ok());
  Pendulum env;
  const std::uint64_t before = HeapInUse();
  auto delayed = std::make_unique<DelayedEnvironment>(&env, 400, 100);
  auto buffer = std::make_unique<TemporaryBuffer>(3, 1, 500);
  const double measured = static_cast<double>(HeapInUse() - before);
  const double estimate = static_cast<double>(m.delay) / 2;
  EXPECT_GE(estimate, measured);
  EXPECT_LE(estimate, 1.35 * measured) << "estimate " << estimate << " measured " << measured;
}

TEST(TrainMemoryTest, GrowsWithReplayBatchAndDelayAsTheBuffersDo) {
  const TrainShape shape{3, 1, 1, false};
  TrainMemory small, big;
  ASSERT_TRUE(EstimateTrainMemory(Config(Algorithm::kBpql, 3, {256, 256}, 256, 1000000), shape, &small).ok());
  // A replay entry of bpql with d = 3: two augmented states (6 values), two states (3), the
  // action, reward and flag: 21 floats.
  ASSERT_TRUE(EstimateTrainMemory(Config(Algorithm::kBpql, 3, {256, 256}, 256, 2000000), shape, &big).ok());
  EXPECT_EQ(big.replay - small.replay, 1000000u * 21 * sizeof(float));
  EXPECT_EQ(big.networks, small.networks);
  // One more delay step widens both augmented states of every entry by one action.
  ASSERT_TRUE(EstimateTrainMemory(Config(Algorithm::kBpql, 4, {256, 256}, 256, 1000000), shape, &big).ok());
  EXPECT_EQ(big.replay - small.replay, 1000000u * 2 * sizeof(float) + 256u * 2 * sizeof(float));
  EXPECT_GT(big.networks, small.networks);  // the actor's input is one wider
}

TEST(TrainMemoryTest, SizesThatOverflowAnIntIndexAreRefusedNamingTheOption) {
  const TrainShape shape{3, 1, 1, false};
  TrainMemory m;
  // 46341^2 > 2^31 - 1: the parameter offsets of Mlp would wrap.
  Status s = EstimateTrainMemory(Config(Algorithm::kBpql, 0, {46341, 46341}, 256, 1000), shape, &m);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message().find("--hidden 46341,46341: "), 0u) << s.message();
  // 46340^2 + ... fits an int and is left to the memory check.
  EXPECT_TRUE(EstimateTrainMemory(Config(Algorithm::kBpql, 0, {46340}, 256, 1000), shape, &m).ok());
  TrainConfig c = Config(Algorithm::kDelayedSac, 0, {64}, 256, 1000);
  c.agent.model_hidden = {65536, 65536};
  s = EstimateTrainMemory(c, shape, &m);
  EXPECT_EQ(s.message().find("--model-hidden 65536,65536: "), 0u) << s.message();
  // batch x widest layer: 100000000 x 256 values.
  s = EstimateTrainMemory(Config(Algorithm::kBpql, 0, {256, 256}, 100000000, 200000000), shape, &m);
  EXPECT_EQ(s.message().find("--batch 100000000: "), 0u) << s.message();
  // The augmented state of a delay of 2^30 + 1 (and the action ring of 2d + 1 actions).
  s = EstimateTrainMemory(Config(Algorithm::kNormalSac, 1 << 30, {8}, 8, 100), shape, &m);
  EXPECT_EQ(s.message().find("--obs-delay 1073741824 and --action-delay 0: "), 0u) << s.message();
  c = Config(Algorithm::kBpql, std::numeric_limits<int>::max(), {8}, 8, 100);
  c.action_delay = std::numeric_limits<int>::max();
  EXPECT_EQ(EstimateTrainMemory(c, shape, &m).code(), StatusCode::kInvalidArgument);
  // A delay of a million fits the int indices but the network input bound (2^20) not.
  s = EstimateTrainMemory(Config(Algorithm::kBpql, 1100000, {8}, 8, 100), shape, &m);
  EXPECT_NE(s.message().find("wider than the 1048576 a network input may have"), std::string::npos) << s.message();
  // normal-sac's networks never see the augmented state: only the buffers grow.
  EXPECT_TRUE(EstimateTrainMemory(Config(Algorithm::kNormalSac, 1100000, {8}, 8, 100), shape, &m).ok());
}

TEST(TrainMemoryTest, CountsThatPass2To64SaturateAndAreFlagged) {
  const TrainShape shape{3, 1, 1, false};
  TrainMemory m;
  ASSERT_TRUE(EstimateTrainMemory(Config(Algorithm::kBpql, 1000, {8}, 8, std::numeric_limits<long>::max()), shape, &m).ok());
  EXPECT_TRUE(m.overflow);
  EXPECT_EQ(m.total(), std::numeric_limits<std::uint64_t>::max());
  ASSERT_TRUE(EstimateTrainMemory(Config(Algorithm::kBpql, 0, {8}, 8, 3000000000L), shape, &m).ok());
  EXPECT_FALSE(m.overflow);
  EXPECT_GT(m.replay, 3000000000ULL * 9 * sizeof(float) - 1);
}

// ValidateTrainConfig: every scalar in its range, finite; the message names the option.
TEST(TrainMemoryTest, ValidateTrainConfigRefusesNonFiniteAndOutOfRangeSettings) {
  auto message = [](void (*edit)(TrainConfig&)) {
    TrainConfig c = Config(Algorithm::kBpql, 1, {8}, 8, 100);
    c.steps = 100;
    edit(c);
    const Status s = ValidateTrainConfig(c);
    return s.ok() ? std::string("ok") : s.message();
  };
  EXPECT_EQ(message([](TrainConfig&) {}), "ok");
  EXPECT_EQ(message([](TrainConfig& c) { c.agent.lr = INFINITY; }), "--lr: inf is not a finite positive number");
  EXPECT_EQ(message([](TrainConfig& c) { c.agent.lr = NAN; }), "--lr: nan is not a finite positive number");
  EXPECT_EQ(message([](TrainConfig& c) { c.agent.lr = 0; }), "--lr: 0 is not a finite positive number");
  EXPECT_EQ(message([](TrainConfig& c) { c.agent.initial_alpha = -1; }), "--alpha: -1 is not a finite positive number");
  EXPECT_EQ(message([](TrainConfig& c) { c.agent.gamma = 1.5f; }), "--gamma: 1.5 is not in [0, 1]");
  EXPECT_EQ(message([](TrainConfig& c) { c.agent.gamma = NAN; }), "--gamma: nan is not in [0, 1]");
  EXPECT_EQ(message([](TrainConfig& c) { c.agent.polyak = -0.5f; }), "--polyak: -0.5 is not in [0, 1]");
  EXPECT_EQ(message([](TrainConfig& c) { c.actuator_noise = NAN; }), "--actuator-noise: nan is not a finite number >= 0");
  EXPECT_EQ(message([](TrainConfig& c) { c.actuator_noise = INFINITY; }), "--actuator-noise: inf is not a finite number >= 0");
  EXPECT_EQ(message([](TrainConfig& c) { c.agent.batch_size = 0; }), "--batch: 0 is not positive");
  EXPECT_EQ(message([](TrainConfig& c) { c.agent.replay_capacity = -5; }), "--replay: -5 is not positive");
  EXPECT_EQ(message([](TrainConfig& c) { c.update_every = 0; }), "--update-every: 0 is not positive");
  EXPECT_EQ(message([](TrainConfig& c) { c.warmup_steps = -1; }), "--warmup: -1 is not >= 0");
  EXPECT_EQ(message([](TrainConfig& c) { c.agent.batch_size = 200; }),
            "--batch 200 is larger than --replay 100 (the minibatch is drawn from the replay memory)");
  EXPECT_EQ(message([](TrainConfig& c) { c.agent.hidden = {}; }), "--hidden: at least one hidden layer is needed");
}

TEST(TrainMemoryTest, ValidateTrainConfigRefusesRequestsAboveTheMemoryLimitWithTheEstimate) {
  TrainConfig c = Config(Algorithm::kBpql, 3, {256, 256}, 256, 1000000);
  c.memory_limit_bytes = 64ULL << 20;  // the replay memory alone is 80 MiB
  Status s = ValidateTrainConfig(c);
  EXPECT_EQ(s.code(), StatusCode::kResourceExhausted);
  EXPECT_NE(s.message().find("needs about"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("replay memory 80.1 MiB"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("64.0 MiB"), std::string::npos) << s.message();
  EXPECT_EQ(s.message().find('\n'), std::string::npos);
  c.memory_limit_bytes = 1ULL << 30;
  EXPECT_TRUE(ValidateTrainConfig(c).ok());
  c.agent.replay_capacity = std::numeric_limits<long>::max();
  c.obs_delay = 100000;
  s = ValidateTrainConfig(c);
  EXPECT_EQ(s.code(), StatusCode::kResourceExhausted);
  EXPECT_NE(s.message().find("more than 2^64 bytes"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace bpql::deep
