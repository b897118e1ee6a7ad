// Normal SAC (normal_sac.cpp): the delay ignored; every step's arrived observation is stored
// with the action just taken.
#include <gtest/gtest.h>

#include "deep/agents/seam_test_util.hpp"

namespace bpql::deep {
namespace {

TEST(NormalSacTest, StoresEveryStepsDelayedObservationWithTheActionJustTaken) {
  testing::SeamRun run(Algorithm::kNormalSac);
  ASSERT_NE(run.algorithm, nullptr);
  EXPECT_EQ(run.algorithm->actor_view(), View::kState);
  EXPECT_EQ(run.algorithm->critic_view(), View::kState);
  // One entry per step, tuple or not (more steps than tuples: the first d form none).
  ASSERT_EQ(run.replay->size(), static_cast<long>(run.steps.size()));
  EXPECT_GT(run.steps.size(), run.tuples.size());
  const ReplayMemory::Batch e = run.Entries();
  EXPECT_EQ(e.actor_state.rows(), 0);
  for (std::size_t i = 0; i < run.steps.size(); ++i) {
    const testing::StepCopy& s = run.steps[i];
    const auto col = static_cast<Eigen::Index>(i);
    EXPECT_EQ(testing::SeamRun::Column(e.critic_state, col), s.observed) << i;
    EXPECT_EQ(testing::SeamRun::Column(e.next_critic_state, col), s.next_observed) << i;
    EXPECT_EQ(e.action(0, col), s.action[0]) << i;
    EXPECT_EQ(e.reward[col], s.reward) << i;
    EXPECT_EQ(e.not_terminated[col], s.terminated ? 0.0f : 1.0f) << i;
  }
  // It acts on the latest observation as if it were current.
  testing::ExpectActorInput(run, /*augmented=*/false);
}

}  // namespace
}  // namespace bpql::deep
