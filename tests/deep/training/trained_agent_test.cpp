#include "bpql/deep/training/trained_agent.hpp"

#include <cmath>
#include <deque>
#include <filesystem>
#include <vector>

#include <gtest/gtest.h>

#include "bpql/deep/agents/delayed_environment.hpp"
#include "bpql/deep/training/run_files.hpp"
#include "bpql/deep/training/trainer.hpp"
#include "run_folder_files.hpp"
#include "tiny_train_run.hpp"

namespace bpql::deep {
namespace {

namespace fs = std::filesystem;

fs::path Scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("bpql_trained_agent_test_" + name);
  fs::remove_all(dir);
  return dir;
}

// The deep tests' tiny run on `env` with these delays, evaluated at 300 and 600 steps on two
// episodes.
TrainConfig TinyRun(const std::string& env, int obs_delay, int action_delay, const fs::path& dir) {
  TrainConfig c = testing::TinyTrainRun(dir);
  c.env = env;
  c.obs_delay = obs_delay;
  c.action_delay = action_delay;
  c.eval_every = 300;
  c.eval_episodes = 2;
  return c;
}

// One episode acted on by TrainedAgent::Act from the augmented state in the task's
// coordinates, kept the way a user would keep it (the latest observation and the actions
// sent since), on the evaluation's seed: its return.
double EpisodeByHand(TrainedAgent& agent, std::uint64_t seed) {
  const TrainConfig& c = agent.config();
  std::unique_ptr<Environment> env;
  EXPECT_TRUE(MakeEnvironment(c.env, 0.0, 0, &env).ok());
  DelayedEnvironment delayed(env.get(), c.obs_delay, c.action_delay);
  const double* y = delayed.Reset(seed);
  std::vector<double> observation(y, y + env->observation_dim());
  std::deque<std::vector<double>> pending(agent.delay(), env->NoOpAction());
  std::vector<double> augmented, action(static_cast<std::size_t>(agent.action_dim()));
  Rng unused(0);
  for (;;) {
    augmented = observation;
    for (const auto& a : pending) augmented.insert(augmented.end(), a.begin(), a.end());
    EXPECT_EQ(static_cast<int>(augmented.size()), agent.augmented_dim());
    const Status s = agent.Act(augmented.data(), true, unused, action.data());
    EXPECT_TRUE(s.ok()) << s.message();
    const DelayedFeedback f = delayed.Step(action.data());
    observation.assign(f.observation, f.observation + env->observation_dim());
    if (agent.delay() > 0) {
      pending.pop_front();
      pending.push_back(action);
    }
    if (f.done()) break;
  }
  return delayed.true_return();
}

// A loaded agent evaluates to exactly its checkpoint's eval.csv row, and acting on augmented
// states in the task's coordinates, episode by episode, gives the same returns: the
// conversion from the task's actions to the agent's (unit box, one-hot) loses nothing.
TEST(TrainedAgentTest, ReproducesTheCheckpointsEvaluation) {
  struct Case {
    const char* env;
    int obs_delay, action_delay;
  };
  for (const Case& k : {Case{"pendulum", 2, 1}, Case{"cartpole", 1, 1}, Case{"pendulum", 0, 0}}) {
    SCOPED_TRACE(k.env);
    const fs::path dir = Scratch(std::string(k.env) + std::to_string(k.obs_delay));
    TrainConfig c = TinyRun(k.env, k.obs_delay, k.action_delay, dir);
    if (k.obs_delay + k.action_delay == 0) c.agent.algorithm = Algorithm::kSac;
    TrainResult r;
    ASSERT_TRUE(Train(c, &r).ok());
    std::unique_ptr<TrainedAgent> agent;
    Status s = TrainedAgent::Load(dir.string(), 1, &agent);
    ASSERT_TRUE(s.ok()) << s.message();
    EXPECT_EQ(agent->checkpoint_step(), 600);
    EXPECT_EQ(agent->delay(), k.obs_delay + k.action_delay);
    EvalPoint p;
    ASSERT_TRUE(agent->Evaluate(c.eval_episodes, &p).ok());
    const EvalPoint& last = r.evals.back();
    EXPECT_EQ(p.step, last.step);
    EXPECT_EQ(p.mean, last.mean);
    EXPECT_EQ(p.std, last.std);
    EXPECT_EQ(p.min, last.min);
    EXPECT_EQ(p.max, last.max);
    const double first = EpisodeByHand(*agent, agent->evaluation_seed(0));
    const double second = EpisodeByHand(*agent, agent->evaluation_seed(1));
    EXPECT_EQ(std::min(first, second), last.min);
    EXPECT_EQ(std::max(first, second), last.max);
    EXPECT_EQ(agent->Evaluate(0, &p).code(), StatusCode::kInvalidArgument);
    fs::remove_all(dir);
  }
}

// Pending actions outside the bounds act as the clipped ones (the task clips what it is
// given); a non-finite entry or a non-index discrete action is refused naming the entry.
TEST(TrainedAgentTest, ActClipsActionsAndRefusesBadEntries) {
  const fs::path dir = Scratch("act");
  TrainResult r;
  ASSERT_TRUE(Train(TinyRun("pendulum", 2, 0, dir), &r).ok());
  std::unique_ptr<TrainedAgent> agent;
  ASSERT_TRUE(TrainedAgent::Load(dir.string(), 1, &agent).ok());
  ASSERT_EQ(agent->augmented_dim(), 5);
  Rng rng(3);
  double a = 0, b = 0, c = 0, sampled = 0;
  const double inside[5] = {0.6, 0.8, -1.5, 2.0, -2.0}, outside[5] = {0.6, 0.8, -1.5, 9.0, -1e300};
  ASSERT_TRUE(agent->Act(inside, true, rng, &a).ok());
  ASSERT_TRUE(agent->Act(outside, true, rng, &b).ok());
  ASSERT_TRUE(agent->Act(inside, true, rng, &c).ok());
  EXPECT_EQ(a, b);
  EXPECT_EQ(a, c);  // the mean action draws nothing
  EXPECT_LE(std::abs(a), 2.0);
  ASSERT_TRUE(agent->Act(inside, false, rng, &sampled).ok());
  EXPECT_NE(sampled, a);
  EXPECT_LE(std::abs(sampled), 2.0);
  double bad[5] = {0.6, 0.8, -1.5, std::nan(""), 0.0};
  Status s = agent->Act(bad, true, rng, &a);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("entry 3 (pending action 1 of 2)"), std::string::npos) << s.message();
  bad[3] = 0.0;
  bad[1] = INFINITY;
  s = agent->Act(bad, true, rng, &a);
  EXPECT_NE(s.message().find("entry 1"), std::string::npos) << s.message();
  fs::remove_all(dir);

  const fs::path discrete = Scratch("act_discrete");
  ASSERT_TRUE(Train(TinyRun("cartpole", 1, 0, discrete), &r).ok());
  ASSERT_TRUE(TrainedAgent::Load(discrete.string(), 1, &agent).ok());
  ASSERT_TRUE(agent->discrete());
  double action = -1;
  const double ok[5] = {0.01, 0.0, 0.02, 0.0, 1.0};
  ASSERT_TRUE(agent->Act(ok, true, rng, &action).ok());
  EXPECT_TRUE(action == 0.0 || action == 1.0);
  for (double wrong : {2.0, 0.5, -1.0}) {
    const double state[5] = {0.01, 0.0, 0.02, 0.0, wrong};
    s = agent->Act(state, true, rng, &action);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << wrong;
    EXPECT_NE(s.message().find("is not one of 0..1"), std::string::npos) << s.message();
  }
  fs::remove_all(discrete);
}

// A folder without config.json, eval.csv or checkpoint/ is refused naming what is missing.
TEST(TrainedAgentTest, RefusesAnIncompleteRunFolder) {
  const fs::path dir = Scratch("incomplete");
  TrainResult r;
  ASSERT_TRUE(Train(TinyRun("pendulum", 1, 0, dir), &r).ok());
  std::unique_ptr<TrainedAgent> agent;
  EXPECT_EQ(TrainedAgent::Load(dir.string(), 0, &agent).code(), StatusCode::kInvalidArgument);
  fs::remove_all(dir / "checkpoint");
  Status s = TrainedAgent::Load(dir.string(), 1, &agent);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("checkpoint"), std::string::npos) << s.message();
  fs::remove(dir / "config.json");
  s = TrainedAgent::Load(dir.string(), 1, &agent);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("config.json"), std::string::npos) << s.message();
  EXPECT_EQ(agent, nullptr);
  fs::remove_all(dir);
}

// A registered task trains exactly as the built-in task its factory makes: the same curve
// and losses (config.json differs only by the name).
TEST(TrainedAgentTest, RegisteredTaskTrainsLikeTheBuiltInOne) {
  ASSERT_TRUE(RegisterEnvironment("test:pendulum", [](std::unique_ptr<Environment>* env) {
                *env = std::make_unique<Pendulum>();
                return Status::Ok();
              }).ok());
  const fs::path built_in = Scratch("builtin"), registered = Scratch("registered");
  TrainResult r;
  ASSERT_TRUE(Train(TinyRun("pendulum", 1, 1, built_in), &r).ok());
  ASSERT_TRUE(Train(TinyRun("test:pendulum", 1, 1, registered), &r).ok());
  EXPECT_EQ(testing::ReadFile(built_in / "eval.csv"), testing::ReadFile(registered / "eval.csv"));
  for (const char* file : {"losses.csv", "episodes.csv"})  // but for their wall-time columns
    EXPECT_EQ(testing::ComparableTree(built_in).at(file), testing::ComparableTree(registered).at(file)) << file;
  std::unique_ptr<TrainedAgent> agent;
  ASSERT_TRUE(TrainedAgent::Load(registered.string(), 1, &agent).ok());
  UnregisterEnvironment("test:pendulum");
  // Without its registration the run's task cannot be built, so its agent is not loaded.
  Status s = TrainedAgent::Load(registered.string(), 1, &agent);
  EXPECT_NE(s.message().find("unknown environment 'test:pendulum'"), std::string::npos) << s.message();
  fs::remove_all(built_in);
  fs::remove_all(registered);
}

}  // namespace
}  // namespace bpql::deep
