// vdpo through the trainer: an interrupted run resumed with ResumeTraining ends with the same
// files, byte for byte, as an uninterrupted one (checkpoint and resume point, the delayed actor
// model.bin and its optimiser state, the replay memory of both slots included), continuous
// and discrete; losses.csv's model_loss column is the behaviour-cloning loss.
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "run_folder_files.hpp"

#include "bpql/deep/training/run_files.hpp"
#include "bpql/deep/training/trainer.hpp"

namespace bpql::deep {
namespace {

using bpql::testing::ComparableTree;
using bpql::testing::Differences;

std::filesystem::path ScratchRoot() {
  std::error_code ec;
  if (std::filesystem::is_directory("/dev/shm", ec) && access("/dev/shm", W_OK) == 0) return "/dev/shm";
  return std::filesystem::temp_directory_path();
}

std::string ReadText(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TrainConfig VdpoRun(const std::string& env, long steps) {
  TrainConfig c;
  c.env = env;
  c.agent.algorithm = Algorithm::kVdpo;
  c.obs_delay = 2;
  c.action_delay = 1;
  c.steps = steps;
  c.seed = 0;
  c.warmup_steps = 250;
  c.update_after = 250;
  c.update_every = 2;
  c.eval_every = 300;
  c.eval_episodes = 2;
  c.log_every = 100;
  c.agent.hidden = {16, 16};
  c.agent.batch_size = 32;
  c.agent.replay_capacity = 100000;
  return c;
}

TEST(TrainerVdpoTest, ResumeContinuesAVdpoRunExactly) {
  for (const char* env : {"pendulum", "cartpole"}) {
    SCOPED_TRACE(env);
    TrainConfig c = VdpoRun(env, 1200);
    const auto base = ScratchRoot() / ("bpql_vdpo_resume_" + std::to_string(getpid()) + env);
    std::filesystem::remove_all(base);
    c.run_dir = (base / "straight").string();
    TrainResult straight, first, resumed;
    ASSERT_TRUE(Train(c, &straight).ok());
    c.run_dir = (base / "interrupted").string();
    c.steps = 700;
    ASSERT_TRUE(Train(c, &first).ok());
    ASSERT_TRUE(std::filesystem::exists(base / "interrupted" / "resume" / "state.json"));
    const Status s = ResumeTraining(c.run_dir, 1200, false, &resumed);
    ASSERT_TRUE(s.ok()) << s.message();
    EXPECT_EQ(Differences(ComparableTree(base / "straight"), ComparableTree(base / "interrupted")), "");
    ASSERT_EQ(resumed.evals.size(), straight.evals.size());
    EXPECT_EQ(resumed.evals.back().mean, straight.evals.back().mean);
    EXPECT_TRUE(std::filesystem::exists(base / "straight" / "checkpoint" / "model.bin"));
    const nlohmann::json doc = nlohmann::json::parse(ReadText(base / "straight" / "config.json"));
    EXPECT_EQ(doc.at("algo"), "vdpo");
    // losses.csv: the model_loss column (the sixth) is the behaviour-cloning KL, positive and
    // finite on every row logged after learning started.
    std::istringstream losses(ReadText(base / "straight" / "losses.csv"));
    std::string line;
    std::getline(losses, line);
    ASSERT_NE(line.find("model_loss"), std::string::npos) << line;
    int rows = 0;
    while (std::getline(losses, line)) {
      std::istringstream fields(line);
      std::string field;
      std::getline(fields, field, ',');
      if (std::stol(field) < 300) continue;  // updates start after step 250
      for (int i = 1; i < 6; ++i) std::getline(fields, field, ',');
      const double kl = std::stod(field);
      EXPECT_TRUE(std::isfinite(kl)) << line;
      EXPECT_GT(kl, 0.0) << line;
      ++rows;
    }
    EXPECT_GE(rows, 5);
    std::filesystem::remove_all(base);
  }
}

}  // namespace
}  // namespace bpql::deep
