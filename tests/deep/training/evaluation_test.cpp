// The pieces shared by training and evaluation: action vectors to environment actions,
// episode starts, and the evaluation's summary, which is reproducible.
#include "deep/training/evaluation.hpp"  // private header (src/deep)

#include <cmath>

#include <gtest/gtest.h>

namespace bpql::deep {
namespace {

TEST(TrainEvaluationTest, SummariseGivesMeanPopulationStdAndExtremes) {
  const EvalPoint p = Summarise(300, {1.0, 2.0, 6.0});
  EXPECT_EQ(p.step, 300);
  EXPECT_DOUBLE_EQ(p.mean, 3.0);
  EXPECT_DOUBLE_EQ(p.std, std::sqrt(14.0 / 3.0));
  EXPECT_EQ(p.min, 1.0);
  EXPECT_EQ(p.max, 6.0);
}

TEST(TrainEvaluationTest, DiscreteActionsAreOneHotAndMapToTheirIndex) {
  std::unique_ptr<Environment> env;
  ASSERT_TRUE(MakeEnvironment("cartpole", "", 0.0, 0, &env).ok());
  const ActionCodec codec(*env);
  ASSERT_TRUE(codec.discrete());
  ASSERT_EQ(codec.width(), 2);
  float agent[2];
  double action = -1;
  Rng rng(3);
  for (int k = 0; k < 20; ++k) {
    codec.Random(rng, agent);
    EXPECT_EQ(agent[0] + agent[1], 1.0f);
    codec.ToEnv(agent, &action);
    EXPECT_EQ(action, agent[1] == 1.0f ? 1.0 : 0.0);
  }
  codec.NoOp(agent);
  EXPECT_EQ(agent[0] + agent[1], 1.0f);
}

TEST(TrainEvaluationTest, ContinuousActionsSpanTheBoundsAndTheNoOpMapsBack) {
  std::unique_ptr<Environment> env;
  ASSERT_TRUE(MakeEnvironment("pendulum", "", 0.0, 0, &env).ok());
  const ActionCodec codec(*env);
  ASSERT_FALSE(codec.discrete());
  float unit = 1.0f;
  double action = 0;
  codec.ToEnv(&unit, &action);
  EXPECT_NEAR(action, env->action_high()[0], 1e-6);
  codec.NoOp(&unit);
  codec.ToEnv(&unit, &action);
  EXPECT_NEAR(action, env->NoOpAction()[0], 1e-6);
  EXPECT_NE(EpisodeSeed(0, 1), EpisodeSeed(0, 2));
  EXPECT_NE(EpisodeSeed(1, 0), EpisodeSeed(2, 0));
}

TEST(TrainEvaluationTest, TheSameChooserGivesTheSameEvaluationWithRandomStartsToo) {
  TrainConfig c;
  c.obs_delay = 2;
  c.eval_episodes = 2;
  c.random_start_actions = true;
  auto evaluate = [&](std::uint64_t seed) {
    Rng rng(seed);
    std::unique_ptr<Environment> env;
    EXPECT_TRUE(MakeEnvironment(c.env, "", 0.0, 0, &env).ok());
    const ActionCodec codec(*env);
    EvalPoint p;
    EXPECT_TRUE(RunEvaluation(c, 42, [&](const TemporaryBuffer&, float* a) { codec.Random(rng, a); }, &p).ok());
    return p;
  };
  const EvalPoint a = evaluate(5), b = evaluate(5);
  EXPECT_EQ(a.step, 42);
  EXPECT_EQ(a.mean, b.mean);
  EXPECT_EQ(a.std, b.std);
  EXPECT_LT(a.max, 0.0);  // pendulum's returns are costs
  EvalPoint r1, r2;
  ASSERT_TRUE(EvaluateRandomPolicy(c, &r1).ok());
  ASSERT_TRUE(EvaluateRandomPolicy(c, &r2).ok());
  EXPECT_EQ(r1.mean, r2.mean);
}

}  // namespace
}  // namespace bpql::deep
