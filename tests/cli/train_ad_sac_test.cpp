// `bpql train --algo ad-sac --aux-delay n`: n outside [0, the total delay], or given to another
// algorithm, is refused (exit status 2, one line naming --aux-delay, no run folder); a run
// records n in config.json and --resume refuses another n.
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_run.hpp"
#include "train_refusal.hpp"

namespace {

using bpql::testing::Cli;
using bpql::testing::CliRun;

std::filesystem::path TempPath(const std::string& name) {
  return bpql::testing::SuiteTempPath("bpql_ad_sac_cli", name);
}

void ExpectRefused(const std::string& args, const std::string& expected) {
  bpql::testing::ExpectTrainRefused(args + " --quiet", expected, TempPath("refused"));
}

TEST(TrainAdSacCommandTest, AnAuxiliaryDelayOutsideZeroToTheTotalDelayIsRefused) {
  ExpectRefused("--env pendulum --algo ad-sac --obs-delay 2 --action-delay 1 --aux-delay 4",
                "--aux-delay: 4 is more than the total delay 3 (--obs-delay + --action-delay)");
  ExpectRefused("--env pendulum --algo ad-sac --obs-delay 2 --aux-delay -1", "--aux-delay: -1 is not >= 0");
  ExpectRefused("--env pendulum --algo ad-sac --obs-delay 2 --aux-delay two", "--aux-delay");
  ExpectRefused("--env pendulum --algo ad-sac --aux-delay 1", "--aux-delay: 1 is more than the total delay 0");
}

TEST(TrainAdSacCommandTest, AnAuxiliaryDelayForAnotherAlgorithmIsRefused) {
  for (const char* algo : {"bpql", "augmented-sac", "normal-sac", "delayed-sac"})
    ExpectRefused(std::string("--env pendulum --algo ") + algo + " --obs-delay 3 --aux-delay 1",
                  std::string("--aux-delay: 1 is given, but only --algo ad-sac has an auxiliary delay (--algo is ") + algo +
                      ")");
  // 0, the default, is every algorithm's.
  const std::filesystem::path out = TempPath("bpql0");
  std::filesystem::remove_all(out);
  const CliRun r = Cli("train --env pendulum --algo bpql --obs-delay 1 --aux-delay 0 --steps 60 --warmup 30 "
                       "--update-after 30 --eval-episodes 1 --hidden 8 --batch 8 --quiet --out " + out.string());
  EXPECT_EQ(r.status, 0) << r.output;
  std::filesystem::remove_all(out);
}

TEST(TrainAdSacCommandTest, ARunRecordsTheAuxiliaryDelayAndResumeRefusesAnother) {
  const std::filesystem::path dir = TempPath("run");
  std::filesystem::remove_all(dir);
  CliRun r = Cli("train --env cartpole --algo ad-sac --obs-delay 3 --aux-delay 1 --steps 100 --warmup 20 "
                 "--update-after 20 --update-every 10 --eval-every 50 --eval-episodes 1 --hidden 8 --batch 8 "
                 "--replay 200 --quiet --out " + dir.string());
  ASSERT_EQ(r.status, 0) << r.output;
  nlohmann::json config;
  std::ifstream(dir / "config.json") >> config;
  EXPECT_EQ(config.at("algo"), "ad-sac");
  EXPECT_EQ(config.at("aux_delay"), 1);
  r = Cli("train --resume " + dir.string() + " --quiet --steps 150 --aux-delay 2");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--aux-delay 2 differs from the run's 1"), std::string::npos) << r.output;
  r = Cli("train --resume " + dir.string() + " --quiet --steps 150 --aux-delay 1");
  EXPECT_EQ(r.status, 0) << r.output;
  std::filesystem::remove_all(dir);
}

TEST(TrainAdSacCommandTest, HelpListsTheOptionOnItsOwnLine) {
  const CliRun r = Cli("train --help");
  EXPECT_EQ(r.status, 0);
  EXPECT_NE(r.output.find("--aux-delay"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("ad-sac"), std::string::npos);
}

}  // namespace
