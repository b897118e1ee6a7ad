// `bpql train --algo vdpo`: its refusals (exit status 2, one line naming the option, no run
// folder), its name in config.json and --help, and --resume refusing another algorithm.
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
  return bpql::testing::SuiteTempPath("bpql_vdpo_cli", name);
}

void ExpectRefused(const std::string& args, const std::string& expected) {
  bpql::testing::ExpectTrainRefused(args + " --quiet", expected, TempPath("refused"));
}

TEST(TrainVdpoCommandTest, BadOptionsAreRefused) {
  ExpectRefused("--env pendulum --algo vdpo --obs-delay 3 --aux-delay 1",
                "--aux-delay: 1 is given, but only --algo ad-sac has an auxiliary delay (--algo is vdpo)");
  ExpectRefused("--env pendulum --algo vdpo --obs-delay -1", "--obs-delay");
  ExpectRefused("--env pendulum --algo vdpo --obs-delay 3 --hidden 0", "--hidden");
  // The delayed actor's input is the augmented state: too wide for a network, as for bpql
  // (whose actor sees it too), although vdpo's reference sees only the observation.
  ExpectRefused("--env pendulum --algo vdpo --obs-delay 1048574",
                "the augmented state of 1048577 values is wider than the 1048576 a network input may have");
  ExpectRefused("--env pendulum --algo vpdo", "unknown algorithm 'vpdo'");
}

TEST(TrainVdpoCommandTest, ARunRecordsTheAlgorithmAndResumeRefusesAnother) {
  const std::filesystem::path dir = TempPath("run");
  std::filesystem::remove_all(dir);
  CliRun r = Cli("train --env cartpole --algo vdpo --obs-delay 2 --steps 100 --warmup 20 --update-after 20 "
                 "--update-every 10 --eval-every 50 --eval-episodes 1 --hidden 8 --batch 8 --replay 200 --quiet "
                 "--out " + dir.string());
  ASSERT_EQ(r.status, 0) << r.output;
  nlohmann::json config;
  std::ifstream(dir / "config.json") >> config;
  EXPECT_EQ(config.at("algo"), "vdpo");
  EXPECT_TRUE(std::filesystem::exists(dir / "checkpoint" / "model.bin")) << "the delayed actor is checkpointed";
  r = Cli("train --resume " + dir.string() + " --quiet --steps 150 --algo bpql");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--algo"), std::string::npos) << r.output;
  r = Cli("train --resume " + dir.string() + " --quiet --steps 150");
  EXPECT_EQ(r.status, 0) << r.output;
  std::filesystem::remove_all(dir);
}

TEST(TrainVdpoCommandTest, HelpNamesTheAlgorithm) {
  const CliRun r = Cli("train --help");
  EXPECT_EQ(r.status, 0);
  EXPECT_NE(r.output.find("vdpo (docs/vdpo.md)"), std::string::npos) << r.output;
}

}  // namespace
