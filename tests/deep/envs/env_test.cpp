#include "bpql/deep/envs/env.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

namespace bpql::deep {
namespace {

TEST(EnvTest, ResetIsReproducibleAndSeedDependent) {
  for (const auto& name : EnvironmentNames()) {
    std::unique_ptr<Environment> a, b;
    ASSERT_TRUE(MakeEnvironment(name, 0.0, 0, &a).ok());
    ASSERT_TRUE(MakeEnvironment(name, 0.0, 0, &b).ok());
    std::vector<double> oa(a->observation_dim()), ob(a->observation_dim()), oc(a->observation_dim());
    a->Reset(42, oa.data());
    b->Reset(42, ob.data());
    EXPECT_EQ(oa, ob) << name;
    b->Reset(43, oc.data());
    EXPECT_NE(oa, oc) << name;
    // Same seed, same actions: same trajectory.
    const std::vector<double> act = a->NoOpAction();
    a->Reset(7, oa.data());
    b->Reset(7, ob.data());
    for (int t = 0; t < 50; ++t) {
      const StepResult ra = a->Step(act.data(), oa.data()), rb = b->Step(act.data(), ob.data());
      EXPECT_EQ(oa, ob) << name;
      EXPECT_EQ(ra.reward, rb.reward) << name;
      if (ra.terminated) break;
    }
  }
}

TEST(EnvTest, PendulumRewardBoundsObservationAndTimeLimit) {
  Pendulum env;
  double obs[3];
  Rng rng(1);
  // Worst cost: pi^2 + 0.1 * 8^2 + 0.001 * 2^2.
  const double worst = std::numbers::pi * std::numbers::pi + 6.4 + 0.004;
  for (int episode = 0; episode < 5; ++episode) {
    env.Reset(static_cast<std::uint64_t>(episode), obs);
    EXPECT_LE(std::abs(env.theta()), std::numbers::pi);
    EXPECT_LE(std::abs(env.theta_dot()), 1.0);
    for (int t = 1; t <= 200; ++t) {
      const double u = rng.Uniform(-3.0, 3.0);  // beyond the bounds: clipped
      const StepResult r = env.Step(&u, obs);
      EXPECT_LE(r.reward, 0.0);
      EXPECT_GE(r.reward, -worst);
      EXPECT_NEAR(obs[0] * obs[0] + obs[1] * obs[1], 1.0, 1e-12);
      EXPECT_LE(std::abs(obs[2]), 8.0);
      EXPECT_FALSE(r.terminated);
      EXPECT_EQ(r.truncated, t == 200);
    }
  }
}

TEST(EnvTest, PendulumStepFollowsGymnasiumFormulas) {
  Pendulum env;
  double obs[3];
  // One step against Gymnasium's semi-implicit Euler update and cost, written out here.
  env.Reset(3, obs);
  const double th = env.theta(), thd = env.theta_dot();
  const double u = 1.5;
  const StepResult r = env.Step(&u, obs);
  double norm = std::fmod(th + std::numbers::pi, 2 * std::numbers::pi);
  if (norm < 0) norm += 2 * std::numbers::pi;
  norm -= std::numbers::pi;
  EXPECT_NEAR(r.reward, -(norm * norm + 0.1 * thd * thd + 0.001 * u * u), 1e-12);
  const double new_thd = std::clamp(thd + (15.0 * std::sin(th) + 3.0 * u) * 0.05, -8.0, 8.0);
  EXPECT_NEAR(env.theta_dot(), new_thd, 1e-12);
  EXPECT_NEAR(env.theta(), th + new_thd * 0.05, 1e-12);
}

TEST(EnvTest, CartPoleTerminatesAtTwelveDegreesAndPaysOnePerStep) {
  CartPole env;
  double obs[4];
  env.Reset(0, obs);
  const double push = 1.0;
  int t = 0;
  StepResult r;
  do {
    r = env.Step(&push, obs);
    ++t;
    EXPECT_EQ(r.reward, 1.0);
    if (!r.terminated) {
      EXPECT_LE(std::abs(obs[2]), CartPole::kThetaThreshold);
      EXPECT_LE(std::abs(obs[0]), CartPole::kXThreshold);
    }
  } while (!r.terminated && t < 500);
  ASSERT_TRUE(r.terminated);
  EXPECT_TRUE(std::abs(obs[2]) > CartPole::kThetaThreshold || std::abs(obs[0]) > CartPole::kXThreshold);
  EXPECT_LT(t, 60);  // always pushing right topples the pole quickly
  EXPECT_NEAR(CartPole::kThetaThreshold, 0.20943951, 1e-8);
}

TEST(EnvTest, CartPoleBalancedByASimpleControllerTruncatesAt500) {
  CartPole env;
  double obs[4];
  env.Reset(1, obs);
  StepResult r;
  int t = 0;
  do {
    const double a = (obs[2] + 0.5 * obs[3]) > 0 ? 1.0 : 0.0;  // push towards the lean
    r = env.Step(&a, obs);
    ++t;
  } while (!r.terminated && !r.truncated);
  EXPECT_FALSE(r.terminated);
  EXPECT_TRUE(r.truncated);
  EXPECT_EQ(t, 500);
}

TEST(EnvTest, MountainCarGoalIsTerminalWithBonusAndActionCost) {
  MountainCarContinuous env;
  double obs[2];
  env.Reset(0, obs);
  EXPECT_GE(obs[0], -0.6);
  EXPECT_LE(obs[0], -0.4);
  EXPECT_EQ(obs[1], 0.0);
  // Bang-bang energy pumping reaches the goal well inside the time limit.
  double total = 0.0;
  StepResult r;
  int t = 0;
  do {
    const double a = obs[1] >= 0 ? 1.0 : -1.0;
    r = env.Step(&a, obs);
    total += r.reward;
    ++t;
    EXPECT_LE(std::abs(obs[1]), 0.07);
  } while (!r.terminated && !r.truncated);
  ASSERT_TRUE(r.terminated);
  EXPECT_GE(obs[0], 0.45);
  EXPECT_NEAR(total, 100.0 - 0.1 * t, 1e-9);
}

TEST(EnvTest, ActuatorNoiseChangesOutcomesReproducibly) {
  std::unique_ptr<Environment> a, b, clean;
  ASSERT_TRUE(MakeEnvironment("pendulum", 0.3, 5, &a).ok());
  ASSERT_TRUE(MakeEnvironment("pendulum", 0.3, 5, &b).ok());
  ASSERT_TRUE(MakeEnvironment("pendulum", 0.0, 5, &clean).ok());
  double oa[3], ob[3], oc[3];
  a->Reset(1, oa);
  b->Reset(1, ob);
  clean->Reset(1, oc);
  const double u = 0.0;
  for (int t = 0; t < 10; ++t) {
    a->Step(&u, oa);
    b->Step(&u, ob);
    clean->Step(&u, oc);
  }
  EXPECT_EQ(oa[2], ob[2]);
  EXPECT_NE(oa[2], oc[2]);
  std::unique_ptr<Environment> bad;
  EXPECT_FALSE(MakeEnvironment("cartpole", 0.1, 0, &bad).ok());
  const Status unknown = MakeEnvironment("hopper", 0.0, 0, &bad);
  EXPECT_FALSE(unknown.ok());
  EXPECT_NE(unknown.message().find("hopper"), std::string::npos);
}


// A registered task is built by MakeEnvironment like a built-in one, a fresh instance per
// call; names are checked; unregistering removes it.
TEST(EnvTest, RegisteredEnvironmentIsBuiltByNameUntilUnregistered) {
  int made = 0;
  ASSERT_TRUE(RegisterEnvironment("test:my-pendulum", [&made](std::unique_ptr<Environment>* env) {
                ++made;
                *env = std::make_unique<Pendulum>();
                return Status::Ok();
              }).ok());
  const std::vector<std::string> names = EnvironmentNames();
  EXPECT_NE(std::find(names.begin(), names.end(), "test:my-pendulum"), names.end());
  std::unique_ptr<Environment> a, b;
  ASSERT_TRUE(MakeEnvironment("test:my-pendulum", 0.0, 0, &a).ok());
  ASSERT_TRUE(MakeEnvironment("test:my-pendulum", 0.3, 1, &b).ok());
  EXPECT_EQ(made, 2);
  EXPECT_NE(a.get(), b.get());
  EXPECT_NE(dynamic_cast<ActuatorNoise*>(b.get()), nullptr);  // the noise applies to it as to a built-in task
  // It behaves as the task its factory makes.
  Pendulum reference;
  double x[3], y[3];
  a->Reset(7, x);
  reference.Reset(7, y);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(x[i], y[i]);

  // A factory's error is MakeEnvironment's.
  ASSERT_TRUE(RegisterEnvironment("test:broken", [](std::unique_ptr<Environment>*) {
                return Status::InvalidArgument("broken on purpose");
              }).ok());
  std::unique_ptr<Environment> c;
  Status s = MakeEnvironment("test:broken", 0.0, 0, &c);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "broken on purpose");
  UnregisterEnvironment("test:broken");

  UnregisterEnvironment("test:my-pendulum");
  s = MakeEnvironment("test:my-pendulum", 0.0, 0, &c);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("unknown environment 'test:my-pendulum'"), std::string::npos) << s.message();
  UnregisterEnvironment("test:my-pendulum");  // nothing registered: nothing happens
  // A run of bpql.train on a Python environment names it so; only Python makes it again.
  // (The command line hands a Gymnasium task's run to Python before it gets here.)
  s = MakeEnvironment("python:MyTask", 0.0, 0, &c);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "'python:MyTask' is a Python environment (bpql.train's): only Python makes it again: "
                         "bpql.load_agent(RUN, env=...).evaluate(), bpql.resume(RUN, env=...)");

  auto factory = [](std::unique_ptr<Environment>* env) {
    *env = std::make_unique<CartPole>();
    return Status::Ok();
  };
  for (const char* bad : {"", "pendulum", "HalfCheetah", "has space", "semi;colon", "quote'"}) {
    s = RegisterEnvironment(bad, factory);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << bad;
  }
  EXPECT_EQ(RegisterEnvironment(std::string(101, 'x'), factory).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(RegisterEnvironment("test:empty", EnvironmentFactory()).code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace bpql::deep
