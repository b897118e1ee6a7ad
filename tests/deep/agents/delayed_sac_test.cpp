// Delayed-SAC (delayed_sac.cpp): SAC on true transitions, acting on the state a learned
// forward model predicts d steps ahead.
#include <gtest/gtest.h>

#include "deep/agents/sac_core.hpp"  // private header (src/deep)
#include "deep/agents/seam_test_util.hpp"

namespace bpql::deep {
namespace {

TEST(DelayedSacTest, LearnsOnTrueTransitionsAndActsOnThePredictedState) {
  testing::SeamRun run(Algorithm::kDelayedSac);
  ASSERT_NE(run.algorithm, nullptr);
  EXPECT_EQ(run.algorithm->actor_view(), View::kState);
  EXPECT_EQ(run.algorithm->critic_view(), View::kState);
  testing::ExpectReplayHoldsTheTuples(run, /*augmented=*/false, /*state=*/true);
  // Acting: y_{j-d} rolled through the pending actions, y <- y + model(y, c).
  Mlp* model = run.algorithm->model();
  ASSERT_NE(model, nullptr);
  ASSERT_NE(run.algorithm->model_adam(), nullptr);
  EXPECT_EQ(model->sizes(), (std::vector<int>{3, 8, 2}));
  Eigen::MatrixXf in(3, 1);
  in(0, 0) = run.buffer.latest_state()[0];
  in(1, 0) = run.buffer.latest_state()[1];
  MlpCache cache = model->MakeCache(1);
  for (int i = 0; i < run.config.delay; ++i) {
    in(2, 0) = run.buffer.pending_action(i)[0];
    model->Forward(in, cache);
    in.topRows(2) += cache.output();
  }
  Eigen::MatrixXf input = Eigen::MatrixXf::Zero(2, 1);
  run.algorithm->ActorInput(run.buffer, &input);
  EXPECT_EQ(input(0, 0), in(0, 0));
  EXPECT_EQ(input(1, 0), in(1, 0));
  EXPECT_NE(input(0, 0), run.buffer.latest_state()[0]);  // the model moved it
}

// The model's step lowers its loss on a minibatch of true transitions.
TEST(DelayedSacTest, ModelStepsLowerTheModelLoss) {
  testing::SeamRun run(Algorithm::kDelayedSac);
  ReplayMemory::Batch batch;
  run.replay->MakeBatch(run.config.batch_size, &batch);
  Rng rng(2);
  run.replay->Sample(rng, &batch);
  const SacNetworks unused;  // Delayed-SAC's model learns from the minibatch alone
  const float first = run.algorithm->Learn(batch, unused);
  float last = first;
  for (int k = 0; k < 200; ++k) last = run.algorithm->Learn(batch, unused);
  EXPECT_GT(first, 0.0f);
  EXPECT_LT(last, 0.5f * first);
  // Forward, and backward without the first layer's input gradient: 3 passes less 3 * 8.
  EXPECT_EQ(run.algorithm->LearnMacsPerSample(), 3.0 * (3 * 8 + 8 * 2) - 3 * 8);
}

}  // namespace
}  // namespace bpql::deep
