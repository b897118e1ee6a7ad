#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "cli_run.hpp"

namespace {

using bpql::testing::Cli;
using bpql::testing::CliRun;

TEST(TrainCommandTest, WritesRunFolderAndReportsFinalEvaluation) {
  const auto dir = std::filesystem::temp_directory_path() / ("bpql_cli_train_" + std::to_string(getpid()));
  const CliRun r = Cli("train --env pendulum --algo bpql --obs-delay 2 --action-delay 1 --steps 300 --warmup 100 "
                    "--update-after 100 --eval-every 150 --eval-episodes 1 --hidden 8 --batch 16 --quiet --out " +
                    dir.string());
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("final eval"), std::string::npos) << r.output;
  EXPECT_TRUE(std::filesystem::exists(dir / "eval.csv"));
  EXPECT_TRUE(std::filesystem::exists(dir / "config.json"));
  std::filesystem::remove_all(dir);
}

TEST(TrainCommandTest, MujocoTasksTrainWithDelayAndModelFilesAreChecked) {
  const auto dir = std::filesystem::temp_directory_path() / ("bpql_cli_mujoco_" + std::to_string(getpid()));
  CliRun r = Cli("train --env HalfCheetah --algo augmented-sac --obs-delay 2 --action-delay 1 --steps 200 --warmup 100 "
                 "--update-after 100 --eval-every 0 --eval-episodes 1 --hidden 8 --batch 16 --actuator-noise 0.1 --quiet "
                 "--out " + dir.string());
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("HalfCheetah d=3: final eval"), std::string::npos) << r.output;
  std::filesystem::remove_all(dir);
  r = Cli("train --env Hopper --model " + (std::filesystem::path(BPQL_SOURCE_DIR) / "CMakeLists.txt").string() +
          " --out " + dir.string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("CMakeLists.txt: MuJoCo cannot load the model"), std::string::npos) << r.output;
  r = Cli("train --env pendulum --model x.xml --out " + dir.string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir));
}

TEST(TrainCommandTest, BadInputExitsWithTwoAndNamesTheOption) {
  CliRun r = Cli("train --algo ppo --out /tmp/x");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--algo"), std::string::npos) << r.output;
  r = Cli("train --steps 10");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--out"), std::string::npos) << r.output;
  r = Cli("train --hidden 64,x --out /tmp/x");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--hidden"), std::string::npos) << r.output;
  r = Cli("train --env hopper --out /tmp/x");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("hopper"), std::string::npos) << r.output;
  r = Cli("train --obs-delay three --out /tmp/x");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("obs-delay"), std::string::npos) << r.output;
  r = Cli("train --help");
  EXPECT_EQ(r.status, 0);
  EXPECT_NE(r.output.find("--action-delay"), std::string::npos);
}

}  // namespace
