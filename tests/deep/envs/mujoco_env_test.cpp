#include "bpql/deep/envs/mujoco_env.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <vector>

#include <gtest/gtest.h>

#include "bpql/deep/envs/env.hpp"
#include "bpql/deep/training/trainer.hpp"
#include "cli_run.hpp"

namespace bpql::deep {
namespace {

std::unique_ptr<MujocoEnvironment> Make(MujocoTask task) {
  std::unique_ptr<MujocoEnvironment> env;
  const Status s = MujocoEnvironment::Create(task, "", &env);
  EXPECT_TRUE(s.ok()) << s.message();
  return env;
}

struct Table2Row {
  const char* name;
  int act, obs;
  double timestep;
};

// The paper's Table 2 (action dimension, state dimension, timestep in seconds). Its Swimmer
// row says 6 for the state, but Swimmer-v3's observation (Gymnasium's definition, which the
// paper's code uses) is qpos[2:] (3) and qvel (5): 8 values, which is what we test.
TEST(MujocoEnvTest, DimensionsAndTimestepsMatchThePapersTable2) {
  const Table2Row rows[] = {{"HalfCheetah", 6, 17, 0.05}, {"Walker2d", 6, 17, 0.008}, {"Hopper", 3, 11, 0.008},
                            {"Swimmer", 2, 8, 0.04},      {"InvertedPendulum", 1, 4, 0.04}, {"Reacher", 2, 11, 0.02}};
  ASSERT_EQ(MujocoTaskNames().size(), 6u);
  for (const Table2Row& row : rows) {
    std::unique_ptr<Environment> env;
    const Status s = MakeEnvironment(row.name, 0.0, 0, &env);
    ASSERT_TRUE(s.ok()) << s.message();
    EXPECT_EQ(env->name(), row.name);
    EXPECT_EQ(env->observation_dim(), row.obs) << row.name;
    EXPECT_EQ(env->action_dim(), row.act) << row.name;
    EXPECT_FALSE(env->discrete());
    EXPECT_NEAR(static_cast<MujocoEnvironment*>(env.get())->dt(), row.timestep, 1e-12) << row.name;
    EXPECT_EQ(env->max_episode_steps(), std::string(row.name) == "Reacher" ? 50 : 1000);
    const double bound = std::string(row.name) == "InvertedPendulum" ? 3.0 : 1.0;
    for (int i = 0; i < row.act; ++i) {
      EXPECT_EQ(env->action_low()[i], -bound);
      EXPECT_EQ(env->action_high()[i], bound);
    }
  }
}

TEST(MujocoEnvTest, ResetIsReproducibleFromASeedAndNearTheInitialPose) {
  for (const std::string& name : MujocoTaskNames()) {
    MujocoTask task;
    ASSERT_TRUE(ParseMujocoTask(name, &task));
    auto a = Make(task), b = Make(task);
    std::vector<double> oa(a->observation_dim()), ob(oa.size()), oc(oa.size());
    a->Reset(11, oa.data());
    b->Reset(11, ob.data());
    EXPECT_EQ(oa, ob) << name;
    std::vector<double> qa(a->qpos(), a->qpos() + a->nq());
    b->Reset(12, oc.data());
    EXPECT_NE(oa, oc) << name;
    // After other episodes, the same seed gives the same start again.
    b->Reset(11, oc.data());
    EXPECT_EQ(oa, oc) << name;
    for (int i = 0; i < a->nq(); ++i) {
      if (task == MujocoTask::kReacher && i >= 2) continue;  // the target: anywhere in a disc of 0.2
      const bool height = i == 1 && (task == MujocoTask::kHopper || task == MujocoTask::kWalker2d);
      EXPECT_LE(std::abs(qa[i] - (height ? 1.25 : 0.0)), 0.1 + 1e-12) << name << " qpos " << i;
    }
    EXPECT_TRUE(a->healthy()) << name;
  }
}

TEST(MujocoEnvTest, ZeroActionRolloutIsDeterministic) {
  for (const std::string& name : MujocoTaskNames()) {
    MujocoTask task;
    ASSERT_TRUE(ParseMujocoTask(name, &task));
    auto a = Make(task), b = Make(task);
    std::vector<double> oa(a->observation_dim()), ob(oa.size());
    const std::vector<double> zero = a->NoOpAction();
    EXPECT_EQ(zero, std::vector<double>(zero.size(), 0.0));
    a->Reset(3, oa.data());
    b->Reset(3, ob.data());
    for (int t = 0; t < 200; ++t) {
      const StepResult ra = a->Step(zero.data(), oa.data()), rb = b->Step(zero.data(), ob.data());
      ASSERT_EQ(oa, ob) << name << " step " << t;
      ASSERT_EQ(ra.reward, rb.reward);
      ASSERT_EQ(ra.terminated, rb.terminated);
      for (double v : oa) ASSERT_TRUE(std::isfinite(v)) << name;
      if (ra.terminated || ra.truncated) break;
    }
  }
}

TEST(MujocoEnvTest, InvertedPendulumTerminatesWhenThePoleTiltsPastPoint2) {
  auto env = Make(MujocoTask::kInvertedPendulum);
  std::vector<double> obs(4);
  const double zero = 0.0;
  env->Reset(0, obs.data());
  StepResult r = env->Step(&zero, obs.data());
  EXPECT_FALSE(r.terminated);
  EXPECT_EQ(r.reward, 1.0);
  const double tilted[2] = {0.0, 0.25}, still[2] = {0.0, 0.0};
  env->SetState(tilted, still);
  r = env->Step(&zero, obs.data());
  EXPECT_GT(std::abs(obs[1]), 0.2);
  EXPECT_TRUE(r.terminated);
  EXPECT_EQ(r.reward, 1.0);  // v4: the terminating step is rewarded too
  const double slight[2] = {0.0, 0.1};
  env->SetState(slight, still);
  EXPECT_FALSE(env->Step(&zero, obs.data()).terminated);
  // Left alone, the pole falls: some step of the episode terminates it, each step paid 1.
  env->Reset(5, obs.data());
  int steps = 0;
  double total = 0.0;
  do {
    r = env->Step(&zero, obs.data());
    total += r.reward;
    ++steps;
  } while (!r.terminated && !r.truncated);
  EXPECT_TRUE(r.terminated);
  EXPECT_LT(steps, 1000);
  EXPECT_EQ(total, steps);
}

TEST(MujocoEnvTest, HopperAndWalkerHealthChecksTerminate) {
  for (MujocoTask task : {MujocoTask::kHopper, MujocoTask::kWalker2d}) {
    auto env = Make(task);
    const std::string name = env->name();
    std::vector<double> obs(env->observation_dim()), act(env->NoOpAction());
    env->Reset(0, obs.data());
    EXPECT_TRUE(env->healthy());
    StepResult r = env->Step(act.data(), obs.data());
    EXPECT_FALSE(r.terminated) << name;
    EXPECT_NEAR(r.reward, 1.0, 0.5) << name;  // healthy bonus, small velocity
    std::vector<double> q(env->qpos(), env->qpos() + env->nq()), v(env->nv(), 0.0);
    const double min_z = task == MujocoTask::kHopper ? 0.7 : 0.8;
    const double max_angle = task == MujocoTask::kHopper ? 0.2 : 1.0;
    // Too low.
    std::vector<double> low = q;
    low[1] = min_z - 0.1;
    env->SetState(low.data(), v.data());
    EXPECT_FALSE(env->healthy()) << name;
    EXPECT_TRUE(env->Step(act.data(), obs.data()).terminated) << name;
    // Tilted too far (at full height).
    std::vector<double> tilted = q;
    tilted[1] = 1.25;
    tilted[2] = max_angle + 0.1;
    env->SetState(tilted.data(), v.data());
    EXPECT_FALSE(env->healthy()) << name;
    EXPECT_TRUE(env->Step(act.data(), obs.data()).terminated) << name;
    tilted[2] = -(max_angle + 0.1);
    env->SetState(tilted.data(), v.data());
    EXPECT_FALSE(env->healthy()) << name;
    // Walker2d only: too high.
    if (task == MujocoTask::kWalker2d) {
      std::vector<double> high = q;
      high[1] = 2.1;
      env->SetState(high.data(), v.data());
      EXPECT_FALSE(env->healthy());
    } else {  // Hopper only: a state component out of (-100, 100).
      std::vector<double> fast(env->nv(), 0.0);
      fast[3] = 150.0;
      env->SetState(q.data(), fast.data());
      EXPECT_FALSE(env->healthy());
    }
    // Left alone from a reset, the body falls over and the episode terminates.
    env->Reset(1, obs.data());
    int steps = 0;
    do {
      r = env->Step(act.data(), obs.data());
      ++steps;
    } while (!r.terminated && !r.truncated);
    EXPECT_TRUE(r.terminated) << name;
    EXPECT_LT(steps, 1000) << name;
  }
}

TEST(MujocoEnvTest, RewardsFollowGymnasiumFormulas) {
  // HalfCheetah: forward velocity of rootx over dt, minus 0.1 |a|^2 (no termination).
  auto cheetah = Make(MujocoTask::kHalfCheetah);
  std::vector<double> obs(17);
  cheetah->Reset(2, obs.data());
  const std::vector<double> a = {0.5, -0.5, 0.25, 1.0, -1.0, 0.0};
  double sq = 0.0;
  for (double x : a) sq += x * x;
  const double x0 = cheetah->qpos()[0];
  StepResult r = cheetah->Step(a.data(), obs.data());
  EXPECT_NEAR(r.reward, (cheetah->qpos()[0] - x0) / 0.05 - 0.1 * sq, 1e-9);
  EXPECT_EQ(obs[0], cheetah->qpos()[1]);  // rootx excluded from the observation
  // Actions beyond the control range move the body as the clipped action does, but the
  // control cost is charged on the action as given.
  auto c1 = Make(MujocoTask::kHalfCheetah), c2 = Make(MujocoTask::kHalfCheetah);
  std::vector<double> o1(17), o2(17);
  c1->Reset(4, o1.data());
  c2->Reset(4, o2.data());
  const std::vector<double> big(6, 3.0), clipped(6, 1.0);
  const StepResult r1 = c1->Step(big.data(), o1.data()), r2 = c2->Step(clipped.data(), o2.data());
  EXPECT_EQ(o1, o2);
  EXPECT_NEAR(r2.reward - r1.reward, 0.1 * (54.0 - 6.0), 1e-9);

  // Reacher: -|fingertip - target| before the step, minus |a|^2; the observation's last 3
  // values are that vector after the step; 50 steps, no termination.
  auto reacher = Make(MujocoTask::kReacher);
  std::vector<double> ro(11);
  reacher->Reset(6, ro.data());
  const double goal = std::hypot(reacher->qpos()[2], reacher->qpos()[3]);
  EXPECT_LT(goal, 0.2);
  EXPECT_EQ(reacher->qvel()[2], 0.0);
  EXPECT_EQ(ro[4], reacher->qpos()[2]);
  const double dist = std::sqrt(ro[8] * ro[8] + ro[9] * ro[9] + ro[10] * ro[10]);
  const double u[2] = {0.3, -0.4};
  r = reacher->Step(u, ro.data());
  EXPECT_NEAR(r.reward, -dist - 0.25, 1e-12);
  EXPECT_NEAR(ro[0] * ro[0] + ro[2] * ro[2], 1.0, 1e-12);
  for (int t = 2; t <= 50; ++t) {
    r = reacher->Step(u, ro.data());
    EXPECT_FALSE(r.terminated);
    EXPECT_EQ(r.truncated, t == 50);
  }

  // Swimmer: velocity of the first slider over dt minus 1e-4 |a|^2; 1000 steps.
  auto swimmer = Make(MujocoTask::kSwimmer);
  std::vector<double> so(8);
  swimmer->Reset(8, so.data());
  const double s0 = swimmer->qpos()[0];
  const double w[2] = {1.0, -1.0};
  r = swimmer->Step(w, so.data());
  EXPECT_NEAR(r.reward, (swimmer->qpos()[0] - s0) / 0.04 - 2e-4, 1e-12);
  EXPECT_EQ(so[0], swimmer->qpos()[2]);
  int steps = 1;
  while (!r.truncated) {
    r = swimmer->Step(w, so.data());
    EXPECT_FALSE(r.terminated);
    ++steps;
  }
  EXPECT_EQ(steps, 1000);
}

TEST(MujocoEnvTest, ActuatorNoiseMakesTheTaskStochasticButReproducible) {
  std::unique_ptr<Environment> a, b, clean;
  ASSERT_TRUE(MakeEnvironment("InvertedPendulum", 0.15, 9, &a).ok());
  ASSERT_TRUE(MakeEnvironment("InvertedPendulum", 0.15, 9, &b).ok());
  ASSERT_TRUE(MakeEnvironment("InvertedPendulum", 0.0, 9, &clean).ok());
  std::vector<double> oa(4), ob(4), oc(4);
  a->Reset(1, oa.data());
  b->Reset(1, ob.data());
  clean->Reset(1, oc.data());
  const double zero = 0.0;
  for (int t = 0; t < 5; ++t) {
    a->Step(&zero, oa.data());
    b->Step(&zero, ob.data());
    clean->Step(&zero, oc.data());
  }
  EXPECT_EQ(oa, ob);
  EXPECT_NE(oa, oc);
  ASSERT_TRUE(MakeEnvironment("HalfCheetah", 0.1, 9, &a).ok());
  EXPECT_EQ(a->action_dim(), 6);
}

TEST(MujocoEnvTest, BadOrUnfittingModelsGiveOneLineErrorsNamingTheFile) {
  std::unique_ptr<MujocoEnvironment> env;
  Status s = MujocoEnvironment::CreateFromString(MujocoTask::kHopper, "<mujoco><worldbody><body>", "broken.xml", &env);
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.message().find("broken.xml: MuJoCo cannot load the model"), 0u) << s.message();
  EXPECT_EQ(s.message().find('\n'), std::string::npos) << s.message();

  s = MujocoEnvironment::CreateFromString(MujocoTask::kHopper, BuiltInMujocoModel(MujocoTask::kInvertedPendulum),
                                          "pendulum.xml", &env);
  EXPECT_EQ(s.message(), "pendulum.xml: does not fit Hopper: needs 3 actuators, the model has 1");
  // (Only the structure is checked: HalfCheetah's model, 9 joints and 6 motors, would pass as
  // Walker2d's.)
  s = MujocoEnvironment::CreateFromString(MujocoTask::kReacher, BuiltInMujocoModel(MujocoTask::kSwimmer),
                                          "swimmer.xml", &env);
  EXPECT_EQ(s.message(),
            "swimmer.xml: does not fit Reacher: needs 4 position and 4 velocity coordinates (joints), the model has 5 "
            "and 5");
  EXPECT_FALSE(env);

  const auto dir = std::filesystem::temp_directory_path() / ("bpql_mujoco_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string missing = (dir / "missing.xml").string();
  std::unique_ptr<Environment> any;
  s = MakeEnvironment("Hopper", missing, 0.0, 0, &any);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);  // ReadRegularFile's refusal: bad input
  EXPECT_NE(s.message().find(missing), std::string::npos) << s.message();
  s = MakeEnvironment("pendulum", missing, 0.0, 0, &any);
  EXPECT_FALSE(s.ok());

  // A model file that fits loads and behaves as the built-in model it copies.
  const std::string file = (dir / "hopper.xml").string();
  std::ofstream(file) << BuiltInMujocoModel(MujocoTask::kHopper);
  ASSERT_TRUE(MakeEnvironment("Hopper", file, 0.0, 0, &any).ok());
  auto built_in = Make(MujocoTask::kHopper);
  std::vector<double> o1(11), o2(11);
  any->Reset(5, o1.data());
  built_in->Reset(5, o2.data());
  const double act[3] = {0.2, -0.3, 0.4};
  for (int t = 0; t < 20; ++t) {
    any->Step(act, o1.data());
    built_in->Step(act, o2.data());
  }
  EXPECT_EQ(o1, o2);
  std::ofstream(file) << "<mujoco><worldbody><geom type='sphere' size='0.1'/></worldbody></mujoco>";
  s = MakeEnvironment("Hopper", file, 0.0, 0, &any);
  EXPECT_EQ(s.message(), file + ": does not fit Hopper: needs 3 actuators, the model has 0");
  std::filesystem::remove_all(dir);
}

// Models that MuJoCo accepts only with a warning, cannot compile, or that blow up: MuJoCo's
// handlers are the toolkit's, so its words come back in the Status and nowhere else.
std::string InvertedPendulumWith(const std::string& from, const std::string& to) {
  std::string xml = BuiltInMujocoModel(MujocoTask::kInvertedPendulum);
  const std::size_t at = xml.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return xml.replace(at, from.size(), to);
}

TEST(MujocoEnvTest, ANanSizeIsRefusedWithMujocosMessage) {
  std::unique_ptr<MujocoEnvironment> env;
  const Status s = MujocoEnvironment::CreateFromString(
      MujocoTask::kInvertedPendulum, InvertedPendulumWith("size=\"0.049 0.3\"", "size=\"nan 0.3\""), "nan.xml", &env);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message().find("nan.xml: MuJoCo cannot load the model: "), 0u) << s.message();
  EXPECT_NE(s.message().find("XML contains a 'NaN'"), std::string::npos) << s.message();
  EXPECT_EQ(s.message().find('\n'), std::string::npos) << s.message();
  EXPECT_FALSE(env);
}

TEST(MujocoEnvTest, ASimulationThatBlowsUpEndsTheEpisodeAndReportsNonFinite) {
  std::unique_ptr<MujocoEnvironment> env;
  const std::string xml = InvertedPendulumWith("gear=\"100\" ctrllimited=\"true\" ctrlrange=\"-3 3\"",
                                               "gear=\"1e30\" ctrllimited=\"true\" ctrlrange=\"-1e30 1e30\"");
  ASSERT_TRUE(MujocoEnvironment::CreateFromString(MujocoTask::kInvertedPendulum, xml, "blow.xml", &env).ok());
  std::vector<double> obs(4);
  env->Reset(0, obs.data());
  EXPECT_TRUE(env->Health().ok());
  const double push[1] = {1e29};
  const StepResult r = env->Step(push, obs.data());
  EXPECT_TRUE(r.terminated);
  const Status h = env->Health();
  EXPECT_EQ(h.code(), StatusCode::kNonFinite);
  EXPECT_EQ(h.message().find("blow.xml: the simulation became unstable at step 1 of the episode (MuJoCo: "), 0u)
      << h.message();
  EXPECT_NE(h.message().find("The simulation is unstable"), std::string::npos) << h.message();
  env->Reset(1, obs.data());  // a new episode starts sound
  EXPECT_TRUE(env->Health().ok());
  const double zero[1] = {0.0};
  env->Step(zero, obs.data());
  EXPECT_TRUE(env->Health().ok());
}

// The CLI in a folder of its own: exit status, one line, no MUJOCO_LOG.TXT, nothing of
// MuJoCo's on stdout.
TEST(MujocoModelCommandTest, BadModelsAreRefusedAndUnstableRunsEndWithStatus3) {
  const auto dir = std::filesystem::temp_directory_path() / ("bpql_mujoco_cli_" + std::to_string(getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "nan.xml") << InvertedPendulumWith("size=\"0.049 0.3\"", "size=\"nan 0.3\"");
  std::ofstream(dir / "blow.xml") << InvertedPendulumWith("gear=\"100\" ctrllimited=\"true\" ctrlrange=\"-3 3\"",
                                                          "gear=\"1e30\" ctrllimited=\"true\" ctrlrange=\"-1e30 1e30\"");
  std::filesystem::create_directories(dir / "folder.xml");
  const auto cwd = std::filesystem::current_path();
  std::filesystem::current_path(dir);
  auto run = [](const std::string& model) {
    return bpql::testing::Cli("train --env InvertedPendulum --model " + model +
                              " --steps 300 --warmup 100 --update-after 100 --eval-every 0 --eval-episodes 1 --hidden 8 "
                              "--batch 16 --replay 1000 --quiet --out run");
  };
  struct Case {
    const char* model;
    int status;
    const char* expected;
  };
  const Case cases[] = {
      {"nan.xml", 2, "bpql train: --model: nan.xml: MuJoCo cannot load the model: "},
      {"blow.xml", 3, "bpql train: step 1: blow.xml: the simulation became unstable at step 1 of the episode (MuJoCo: "},
      {"folder.xml", 2, "bpql train: --model: folder.xml: is a folder"},
      {"/dev/zero", 2, "bpql train: --model: /dev/zero: is "},
  };
  for (const Case& k : cases) {
    const bpql::testing::CliRun r = run(k.model);
    EXPECT_EQ(r.status, k.status) << k.model << ": " << r.output;
    // A relative --model is resolved to its absolute path (so that --resume finds it).
    std::string expected = k.expected;
    if (k.model[0] != '/') expected.replace(expected.find(k.model), std::string(k.model).size(), (dir / k.model).string());
    EXPECT_EQ(r.output.find(expected), 0u) << k.model << ": " << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
    EXPECT_EQ(r.output.find("WARNING"), std::string::npos) << r.output;
    EXPECT_FALSE(std::filesystem::exists(dir / "MUJOCO_LOG.TXT")) << k.model;
  }
  std::filesystem::current_path(cwd);
  std::filesystem::remove_all(dir);
}

// The CI learning check on MuJoCo. BPQL on InvertedPendulum with an observation delay of 3,
// seed 0, 5,000 agent steps (1,000 random warm-up steps, then one update per step), 64x64
// networks, 10 evaluation episodes with the mean action. A uniformly random policy keeps the
// pole up for 9.5 steps on the same delayed episodes (the 3 no-op steps included); BPQL reaches 78 (seeds 0-2 at 4,000 steps: 86,
// 88, 101; at 10,000: 92, 90, 95), so the thresholds leave a wide margin. About 5 s on one core.
TEST(MujocoEnvTest, BpqlOnInvertedPendulumWithDelay3ImprovesOverRandom) {
  TrainConfig c;
  c.env = "InvertedPendulum";
  c.agent.algorithm = Algorithm::kBpql;
  c.obs_delay = 3;
  c.steps = 5000;
  c.seed = 0;
  c.warmup_steps = 1000;
  c.update_after = 1000;
  c.update_every = 1;
  c.eval_every = 0;
  c.eval_episodes = 10;
  c.agent.hidden = {64, 64};
  EvalPoint random;
  ASSERT_TRUE(EvaluateRandomPolicy(c, &random).ok());
  EXPECT_LT(random.mean, 15.0);
  TrainResult result;
  const Status s = Train(c, &result);
  ASSERT_TRUE(s.ok()) << s.message();
  ASSERT_EQ(result.evals.size(), 1u);
  EXPECT_GT(result.evals[0].mean, 40.0) << "random policy: " << random.mean;
  EXPECT_GT(result.evals[0].mean, 4.0 * random.mean);
  std::printf("InvertedPendulum d=3: random policy %.1f, BPQL after 5k steps %.1f (%.1f s)\n", random.mean,
              result.evals[0].mean, result.seconds);
}

}  // namespace
}  // namespace bpql::deep
