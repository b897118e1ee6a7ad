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

#include "resume_check.hpp"
#include "run_folder_files.hpp"

#include "bpql/deep/training/run_files.hpp"
#include "bpql/deep/training/trainer.hpp"

namespace bpql::deep {
namespace {

using testing::ExpectResumeMatchesStraightRun;
using testing::ReadText;
using testing::ScratchRoot;
using testing::SmallDelayedRun;

TrainConfig VdpoRun(const std::string& env, long steps) {
  TrainConfig c = SmallDelayedRun(env, Algorithm::kVdpo, steps);
  return c;
}

TEST(TrainerVdpoTest, ResumeContinuesAVdpoRunExactly) {
  for (const char* env : {"pendulum", "cartpole"}) {
    SCOPED_TRACE(env);
    TrainConfig c = VdpoRun(env, 1200);
    const auto base = ScratchRoot() / ("bpql_vdpo_resume_" + std::to_string(getpid()) + env);
    ASSERT_TRUE(ExpectResumeMatchesStraightRun(c, base, 700));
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
