// BPQL (bpql.cpp): the actor on the augmented state, the beta critic on the original state,
// both from Algorithm 1's tuples.
#include <gtest/gtest.h>

#include "deep/agents/seam_test_util.hpp"

namespace bpql::deep {
namespace {

TEST(BpqlTest, ActorSeesTheAugmentedStateAndTheBetaCriticTheOriginalState) {
  testing::SeamRun run(Algorithm::kBpql);
  ASSERT_NE(run.algorithm, nullptr);
  EXPECT_EQ(run.algorithm->actor_view(), View::kAugmented);
  EXPECT_EQ(run.algorithm->critic_view(), View::kState);
  // The replay holds each tuple's augmented states (for the actor and the target's action)
  // and its original states (for the beta critic), and only the tuples.
  testing::ExpectReplayHoldsTheTuples(run, /*augmented=*/true, /*state=*/true);
  testing::ExpectActorInput(run, /*augmented=*/true);
  EXPECT_TRUE(run.algorithm->Check(run.config).ok());
  EXPECT_EQ(run.algorithm->model(), nullptr);
}

}  // namespace
}  // namespace bpql::deep
