// SAC (sac.cpp): the undelayed reference, on true states and true transitions.
#include <gtest/gtest.h>

#include "deep/agents/seam_test_util.hpp"

namespace bpql::deep {
namespace {

TEST(SacTest, ActorAndCriticSeeTheTrueStateOfTrueTransitions) {
  testing::SeamRun run(Algorithm::kSac, 0, 0);
  ASSERT_NE(run.algorithm, nullptr);
  EXPECT_EQ(run.algorithm->actor_view(), View::kState);
  EXPECT_EQ(run.algorithm->critic_view(), View::kState);
  testing::ExpectReplayHoldsTheTuples(run, /*augmented=*/false, /*state=*/true);
  testing::ExpectActorInput(run, /*augmented=*/false);
  EXPECT_TRUE(run.algorithm->Check(run.config).ok());
}

TEST(SacTest, RefusesADelay) {
  testing::SeamRun run(Algorithm::kSac);
  const Status s = run.algorithm->Check(run.config);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message().rfind("--algo sac is the undelayed reference: it needs zero delay", 0), 0u) << s.message();
}

}  // namespace
}  // namespace bpql::deep
