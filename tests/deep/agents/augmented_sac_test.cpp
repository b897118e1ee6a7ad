// Augmented SAC (augmented_sac.cpp): the actor and the critic both on the augmented state.
#include <gtest/gtest.h>

#include "deep/agents/seam_test_util.hpp"

namespace bpql::deep {
namespace {

TEST(AugmentedSacTest, ActorAndCriticSeeTheAugmentedState) {
  testing::SeamRun run(Algorithm::kAugmentedSac);
  ASSERT_NE(run.algorithm, nullptr);
  EXPECT_EQ(run.algorithm->actor_view(), View::kAugmented);
  EXPECT_EQ(run.algorithm->critic_view(), View::kAugmented);
  // Only the augmented states are stored: the original-state slot has dimension 0.
  testing::ExpectReplayHoldsTheTuples(run, /*augmented=*/true, /*state=*/false);
  testing::ExpectActorInput(run, /*augmented=*/true);
  EXPECT_TRUE(run.algorithm->Check(run.config).ok());
  EXPECT_EQ(run.algorithm->model(), nullptr);
}

}  // namespace
}  // namespace bpql::deep
