// `bpql train --obs-delay-dist`: a bad distribution, or one that disagrees with --obs-delay,
// is refused up front (exit status 2, one line naming the option and the entry, no run
// folder); a run reports its out-of-order packets; config.json records the distribution, a
// resume keeps it and refuses another, and a damaged one in config.json names its key.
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
  return std::filesystem::temp_directory_path() / ("bpql_train_rdelay_" + std::to_string(getpid()) + "_" + name);
}

constexpr const char* kSmall =
    "train --env cartpole --steps 100 --warmup 20 --update-after 20 --update-every 10 --eval-every 50 "
    "--eval-episodes 1 --hidden 8 --batch 8 --replay 200 --quiet ";

TEST(TrainRandomDelayCommandTest, BadDistributionsAreRefusedNamingTheOptionAndTheEntry) {
  const std::pair<const char*, const char*> cases[] = {
      {"--obs-delay-dist probs:0.5,0.6", "--obs-delay-dist: probs: the entries sum to 1.1, not 1 (within 1e-9)"},
      {"--obs-delay-dist probs:0.5,-0.5,1", "--obs-delay-dist: probs: p1 '-0.5' is negative"},
      {"--obs-delay-dist probs:0.5,nan,0.5", "--obs-delay-dist: probs: p1 'nan' is not a finite number"},
      {"--obs-delay-dist uniform:4:2", "--obs-delay-dist: uniform: LOW 4 is above HIGH 2"},
      {"--obs-delay-dist uniform:0:99999", "--obs-delay-dist: uniform: HIGH '99999' is not a whole number in 0..10000"},
      {"--obs-delay-dist normal:3", "--obs-delay-dist: the distribution must be uniform:LOW:HIGH or probs:p0,...,pD"},
      {"--obs-delay-dist probs:0.5,0.5,0", "--obs-delay-dist: probs: the last entry p2 is 0"},
      {"--obs-delay 2 --obs-delay-dist uniform:0:4", "--obs-delay 2 and --obs-delay-dist uniform:0:4 disagree"},
      {"--algo sac --obs-delay-dist uniform:0:2", "--algo sac is the undelayed reference"},
  };
  for (const auto& [args, expected] : cases) {
    bpql::testing::ExpectTrainRefused(std::string(kSmall).substr(6) + args, expected, TempPath("refused"));
  }
}

TEST(TrainRandomDelayCommandTest, ARunRecordsTheDistributionAndAResumeKeepsIt) {
  const std::filesystem::path dir = TempPath("run");
  std::filesystem::remove_all(dir);
  CliRun r = Cli(std::string(kSmall) + "--obs-delay-dist uniform:0:3 --out " + dir.string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("d=3: final eval"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("random delays uniform:0:3: the agent waited for D = 3; "), std::string::npos) << r.output;
  nlohmann::json config;
  std::ifstream(dir / "config.json") >> config;
  EXPECT_EQ(config.at("obs_delay_dist"), "uniform:0:3");
  EXPECT_EQ(config.at("obs_delay"), 0);
  nlohmann::json summary;
  std::ifstream(dir / "run_summary.json") >> summary;
  EXPECT_TRUE(summary.at("out_of_order_arrivals").is_number_integer()) << summary.dump();
  const std::string resume = "train --resume " + dir.string() + " --quiet ";
  r = Cli(resume + "--obs-delay-dist uniform:0:4");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--obs-delay-dist \"uniform:0:4\" differs from the run's \"uniform:0:3\""), std::string::npos)
      << r.output;
  r = Cli(resume + "--obs-delay-dist uniform:0:3 --steps 150");
  EXPECT_EQ(r.status, 0) << r.output;
  config["obs_delay_dist"] = "probs:0.7";
  std::ofstream(dir / "config.json") << config.dump(2) << "\n";
  r = Cli(resume);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("config.json: --obs-delay-dist: probs: the entries sum to 0.7"), std::string::npos)
      << r.output;
  EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
  std::filesystem::remove_all(dir);
}

}  // namespace
