// The project's built-in MJCF models (src/deep/envs/mujoco_models.cpp): every one loads, fits
// its task and has the dimensions that mujoco_env.hpp documents (Gymnasium's v4 tasks).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include "bpql/deep/envs/mujoco_env.hpp"

namespace bpql::deep {
namespace {

struct Documented {
  MujocoTask task;
  const char* name;
  int nq, nv, obs, act, frame_skip;
  double timestep;
  int max_steps;
};

// mujoco_env.hpp's table, and the joints of Gymnasium's models: the cart and the pole; the
// cheetah's root (3) and six leg joints; the hopper's root (3) and three; the walker's root
// and six; the swimmer's root (3) and two; the reacher's two arm joints and the target's two.
const Documented kModels[] = {
    {MujocoTask::kInvertedPendulum, "InvertedPendulum", 2, 2, 4, 1, 2, 0.02, 1000},
    {MujocoTask::kHalfCheetah, "HalfCheetah", 9, 9, 17, 6, 5, 0.01, 1000},
    {MujocoTask::kHopper, "Hopper", 6, 6, 11, 3, 4, 0.002, 1000},
    {MujocoTask::kWalker2d, "Walker2d", 9, 9, 17, 6, 4, 0.002, 1000},
    {MujocoTask::kSwimmer, "Swimmer", 5, 5, 8, 2, 4, 0.01, 1000},
    {MujocoTask::kReacher, "Reacher", 4, 4, 11, 2, 2, 0.01, 50},
};

TEST(MujocoModelsTest, EveryBuiltInModelLoadsWithItsDocumentedDimensions) {
  ASSERT_EQ(MujocoTaskNames().size(), std::size(kModels));
  for (const Documented& d : kModels) {
    SCOPED_TRACE(d.name);
    EXPECT_EQ(MujocoTaskName(d.task), d.name);
    MujocoTask parsed;
    ASSERT_TRUE(ParseMujocoTask(d.name, &parsed));
    EXPECT_EQ(parsed, d.task);
    std::unique_ptr<MujocoEnvironment> env;
    const Status st = MujocoEnvironment::CreateFromString(d.task, BuiltInMujocoModel(d.task), "built-in", &env);
    ASSERT_TRUE(st.ok()) << st.message();
    EXPECT_TRUE(env->Health().ok()) << env->Health().message();
    EXPECT_EQ(env->nq(), d.nq);
    EXPECT_EQ(env->nv(), d.nv);
    EXPECT_EQ(env->observation_dim(), d.obs);
    EXPECT_EQ(env->action_dim(), d.act);
    EXPECT_EQ(env->frame_skip(), d.frame_skip);
    EXPECT_NEAR(env->dt(), d.frame_skip * d.timestep, 1e-15);
    EXPECT_EQ(env->max_episode_steps(), d.max_steps);
    ASSERT_EQ(env->action_low().size(), static_cast<std::size_t>(d.act));
    for (int i = 0; i < d.act; ++i) EXPECT_LT(env->action_low()[i], env->action_high()[i]);
    // The initial pose is a healthy, finite state.
    std::vector<double> obs(static_cast<std::size_t>(d.obs));
    env->Reset(1, obs.data());
    for (double v : obs) EXPECT_TRUE(std::isfinite(v));
    EXPECT_TRUE(env->healthy());
  }
}

// The built-in model is what Create loads without a file, and the same text as a file loads
// to the same environment: a built-in model is an ordinary MJCF model.
TEST(MujocoModelsTest, BuiltInModelsAreWhatCreateLoadsAndOrdinaryMjcf) {
  const std::filesystem::path file =
      std::filesystem::temp_directory_path() / ("bpql_mujoco_models_" + std::to_string(::getpid()) + ".xml");
  std::set<std::string> texts;
  for (const Documented& d : kModels) {
    SCOPED_TRACE(d.name);
    const std::string xml = BuiltInMujocoModel(d.task);
    EXPECT_EQ(xml.rfind("<mujoco model=\"bpql-", 0), 0u) << xml.substr(0, 40);
    texts.insert(xml);
    std::ofstream(file) << xml;
    std::unique_ptr<MujocoEnvironment> built_in, from_string, from_file;
    ASSERT_TRUE(MujocoEnvironment::Create(d.task, "", &built_in).ok());
    ASSERT_TRUE(MujocoEnvironment::CreateFromString(d.task, xml, "text", &from_string).ok());
    const Status st = MujocoEnvironment::Create(d.task, file.string(), &from_file);
    ASSERT_TRUE(st.ok()) << st.message();
    std::vector<double> a(static_cast<std::size_t>(d.obs)), b(a.size()), c(a.size());
    built_in->Reset(7, a.data());
    from_string->Reset(7, b.data());
    from_file->Reset(7, c.data());
    EXPECT_EQ(a, b);
    EXPECT_EQ(a, c);
    const std::vector<double> action = built_in->NoOpAction();
    for (int step = 0; step < 5; ++step) {
      built_in->Step(action.data(), a.data());
      from_file->Step(action.data(), c.data());
    }
    EXPECT_EQ(a, c) << "the same physics";
  }
  std::filesystem::remove(file);
  EXPECT_EQ(texts.size(), std::size(kModels)) << "every task has its own model";
}

}  // namespace
}  // namespace bpql::deep
