// The seam's defaults (agent_algorithm.cpp), on an algorithm that states only its views.
#include "deep/agents/agent_algorithm.hpp"  // private header (src/deep)
#include "deep/agents/sac_core.hpp"  // private header (src/deep)

#include <vector>

#include <gtest/gtest.h>

namespace bpql::deep {
namespace {

class Views final : public AgentAlgorithm {
 public:
  Views(View actor, View critic) : actor_(actor), critic_(critic) {}
  View actor_view() const override { return actor_; }
  View critic_view() const override { return critic_; }

 private:
  View actor_, critic_;
};

AgentConfig Config() {
  AgentConfig c;
  c.obs_dim = 3;
  c.act_dim = 2;
  c.delay = 4;
  return c;
}

TEST(AgentAlgorithmTest, ViewDimensions) {
  EXPECT_EQ(ViewDim(View::kAugmented, Config()), 3 + 4 * 2);
  EXPECT_EQ(ViewDim(View::kState, Config()), 3);
}

// A slot exists when some view needs it.
TEST(AgentAlgorithmTest, ReplaySlotsFollowTheViews) {
  const AgentConfig c = Config();
  const auto both = Views(View::kAugmented, View::kState).ReplayDims(c);
  EXPECT_EQ(both.augmented, 11);
  EXPECT_EQ(both.state, 3);
  const auto augmented = Views(View::kAugmented, View::kAugmented).ReplayDims(c);
  EXPECT_EQ(augmented.augmented, 11);
  EXPECT_EQ(augmented.state, 0);
  const auto state = Views(View::kState, View::kState).ReplayDims(c);
  EXPECT_EQ(state.augmented, 0);
  EXPECT_EQ(state.state, 3);
}

// By default a step is stored only when it carries a tuple, with the slots the views need.
TEST(AgentAlgorithmTest, DefaultObserveStoresTheTupleInTheNeededSlots) {
  AgentConfig c = Config();
  c.delay = 1;  // augmented dimension 5
  const std::vector<float> aug = {1, 2, 3, 4, 5}, next_aug = {6, 7, 8, 9, 10}, y = {11, 12, 13},
                           next_y = {14, 15, 16}, act = {0.5f, -0.5f}, other = {-1, -2, -3};
  const ExpandedTransition t{aug.data(), y.data(), act.data(), 2.5f, next_aug.data(), next_y.data(), true};
  for (View critic : {View::kState, View::kAugmented}) {
    const Views algorithm(View::kAugmented, critic);
    const auto slots = algorithm.ReplayDims(c);
    ReplayMemory replay(slots.augmented, slots.state, 2, 8);
    AgentStep step{other.data(), act.data(), 9.0f, other.data(), false, nullptr};
    algorithm.Observe(step, &replay);
    EXPECT_EQ(replay.size(), 0);  // no tuple, nothing stored
    step.tuple = &t;
    algorithm.Observe(step, &replay);
    ASSERT_EQ(replay.size(), 1);
    ReplayMemory::Batch batch;
    replay.MakeBatch(1, &batch);
    Rng rng(1);
    replay.Sample(rng, &batch);
    for (int i = 0; i < 5; ++i) {
      EXPECT_EQ(batch.actor_state(i, 0), aug[i]);
      EXPECT_EQ(batch.next_actor_state(i, 0), next_aug[i]);
    }
    if (critic == View::kState) {
      for (int i = 0; i < 3; ++i) {
        EXPECT_EQ(batch.critic_state(i, 0), y[i]);
        EXPECT_EQ(batch.next_critic_state(i, 0), next_y[i]);
      }
    } else {
      EXPECT_EQ(batch.critic_state.rows(), 0);
    }
    EXPECT_EQ(batch.action(1, 0), -0.5f);
    EXPECT_EQ(batch.reward[0], 2.5f);  // the tuple's reward, not the step's
    EXPECT_EQ(batch.not_terminated[0], 0.0f);
  }
}

// By default the SAC actor acts, on the buffer's augmented state or on its latest state, and
// nothing is added to SAC.
TEST(AgentAlgorithmTest, DefaultActorInputAndNoAdditions) {
  TemporaryBuffer buffer(3, 2, 4);
  const double y0[3] = {0.25, 0.5, 0.75};
  const float noop[2] = {-0.125f, 0.625f};
  buffer.Reset(y0, noop);
  for (View view : {View::kAugmented, View::kState}) {
    Views algorithm(view, View::kState);
    Matrix input = Matrix::Zero(ViewDim(view, Config()), 1);
    algorithm.ActorInput(buffer, &input);
    for (Eigen::Index i = 0; i < input.rows(); ++i) EXPECT_EQ(input(i, 0), buffer.augmented_state()[i]);
    EXPECT_EQ(input.rows(), view == View::kAugmented ? 11 : 3);
    EXPECT_EQ(algorithm.model(), nullptr);
    EXPECT_EQ(algorithm.model_adam(), nullptr);
    EXPECT_EQ(algorithm.LearnMacsPerSample(), 0.0);
    EXPECT_TRUE(algorithm.Check(Config()).ok());
    ReplayMemory::Batch batch;
    EXPECT_EQ(algorithm.Learn(batch, SacNetworks{}), 0.0f);
    float action[2] = {0.5f, 0.5f};
    Rng rng(1);
    EXPECT_FALSE(algorithm.Act(buffer, true, rng, action));  // the SAC actor acts
    EXPECT_EQ(action[0], 0.5f);
    EXPECT_EQ(action[1], 0.5f);
  }
}

}  // namespace
}  // namespace bpql::deep
