// `bpql report`: experiment folders grouped into agents and tasks, each agent's aggregate
// metrics equal to those of its seeds' scores (aggregate_metrics.hpp), written as JSON; the
// refusals are one line with status 2.
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "bpql/deep/training/aggregate_metrics.hpp"
#include "cli_run.hpp"

namespace {

using bpql::testing::Cli;
using bpql::testing::CliRun;
namespace fs = std::filesystem;

const std::string kTiny =
    "train --env pendulum --obs-delay 1 --steps 400 --warmup 100 --update-after 100 --update-every 50 --eval-every 200 "
    "--eval-episodes 1 --hidden 16,16 --batch 32 --replay 5000 --quiet --seeds 0,1,2";

TEST(ReportCommandTest, AgentsAreComparedWithTheMetricsOfTheirSeedsScores) {
  const fs::path base = fs::temp_directory_path() / ("bpql_report_" + std::to_string(getpid()));
  fs::remove_all(base);
  for (const char* algo : {"bpql", "augmented-sac"}) {
    const CliRun r = Cli(kTiny + " --algo " + algo + " --out " + (base / algo).string());
    ASSERT_EQ(r.status, 0) << r.output;
  }
  const std::string json = (base / "report.json").string();
  CliRun r = Cli("report " + (base / "bpql").string() + " " + (base / "augmented-sac").string() + " --reps 200 --json " +
                 json);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("P(bpql d=1 > augmented-sac d=1) = "), std::string::npos) << r.output;
  std::ifstream in(json);
  const nlohmann::json doc = nlohmann::json::parse(in);
  EXPECT_EQ(doc.at("format"), "bpql-report/1");
  EXPECT_EQ(doc.at("tasks"), nlohmann::json::array({"pendulum"}));
  for (const char* agent : {"bpql d=1", "augmented-sac d=1"}) {
    SCOPED_TRACE(agent);
    const nlohmann::json& a = doc.at("agents").at(agent);
    const bpql::deep::ScoreMatrix scores = a.at("scores").get<bpql::deep::ScoreMatrix>();
    ASSERT_EQ(scores.size(), 1u);
    ASSERT_EQ(scores[0].size(), 3u);
    // The scores are the seeds' final evaluations (summary.csv), unnormalised for one task.
    std::ifstream summary(base / (std::string(agent).substr(0, std::string(agent).find(' '))) / "summary.csv");
    std::string line;
    std::getline(summary, line);
    for (double score : scores[0]) {
      std::getline(summary, line);
      EXPECT_DOUBLE_EQ(score, std::stod(line.substr(line.find(',', line.find(',') + 1) + 1)));
    }
    const auto m = bpql::deep::ComputeAggregateMetrics(scores);
    EXPECT_DOUBLE_EQ(a.at("iqm").at("point").get<double>(), m.iqm);
    EXPECT_DOUBLE_EQ(a.at("mean").at("point").get<double>(), m.mean);
    EXPECT_LE(a.at("iqm").at("ci95")[0].get<double>(), m.iqm);
  }
  const auto& p = doc.at("probability_of_improvement");
  ASSERT_EQ(p.size(), 2u);
  EXPECT_DOUBLE_EQ(p[0].at("p").get<double>() + p[1].at("p").get<double>(), 1.0);
  // The picture: a PNG from gnuplot; another extension is refused before anything runs.
  r = Cli("report " + (base / "bpql").string() + " " + (base / "augmented-sac").string() + " --reps 50 --plot " +
          (base / "report.png").string());
  ASSERT_EQ(r.status, 0) << r.output;
  std::ifstream png(base / "report.png", std::ios::binary);
  std::string magic(4, '\0');
  png.read(magic.data(), 4);
  EXPECT_EQ(magic, "\x89PNG");
  r = Cli("report " + (base / "bpql").string() + " --plot " + (base / "report.txt").string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_FALSE(fs::exists(base / "report.txt"));
  // Normalised by a reference file: (x - random) / (reference - random).
  std::ofstream(base / "ref.json") << R"({"pendulum": {"random": -1200, "reference": -150}})";
  r = Cli("report " + (base / "bpql").string() + " --reps 50 --reference " + (base / "ref.json").string() + " --json " +
          json);
  ASSERT_EQ(r.status, 0) << r.output;
  std::ifstream again(json);
  const nlohmann::json normalised = nlohmann::json::parse(again);
  const double raw = doc.at("agents").at("bpql d=1").at("scores")[0][0].get<double>();
  EXPECT_NEAR(normalised.at("agents").at("bpql d=1").at("scores")[0][0].get<double>(), (raw + 1200) / 1050, 1e-12);
  // Refusals: not an experiment, a reference without the task, a malformed reference.
  fs::create_directories(base / "plain");
  for (const auto& [args, says] :
       {std::pair<std::string, std::string>{(base / "plain").string(), "not an experiment folder"},
        {(base / "bpql").string() + " --reference " + (base / "none.json").string(), "none.json"},
        {(base / "bpql").string() + " --reps 0", "--reps: 0 is not"}}) {
    SCOPED_TRACE(args);
    const CliRun bad = Cli("report " + args);
    EXPECT_EQ(bad.status, 2) << bad.output;
    EXPECT_NE(bad.output.find(says), std::string::npos) << bad.output;
    EXPECT_EQ(std::count(bad.output.begin(), bad.output.end(), '\n'), 1) << bad.output;
  }
  std::ofstream(base / "other.json") << R"({"cartpole": {"random": 0, "reference": 500}})";
  const CliRun missing = Cli("report " + (base / "bpql").string() + " --reference " + (base / "other.json").string());
  EXPECT_EQ(missing.status, 2) << missing.output;
  EXPECT_NE(missing.output.find("no reference for task 'pendulum'"), std::string::npos) << missing.output;
  // Two tasks: their returns have no common scale without --reference; an agent missing one is
  // refused by name.
  std::string cartpole = kTiny;
  cartpole.replace(cartpole.find("pendulum"), 8, "cartpole");
  ASSERT_EQ(Cli(cartpole + " --algo bpql --out " + (base / "bpql-cartpole").string()).status, 0);
  const CliRun scales = Cli("report " + (base / "bpql").string() + " " + (base / "bpql-cartpole").string());
  EXPECT_EQ(scales.status, 2) << scales.output;
  EXPECT_NE(scales.output.find("the folders hold 2 tasks, whose returns have no common scale: give --reference"),
            std::string::npos)
      << scales.output;
  const CliRun lacking = Cli("report " + (base / "bpql").string() + " " + (base / "bpql-cartpole").string() + " " +
                             (base / "augmented-sac").string());
  EXPECT_EQ(lacking.status, 2) << lacking.output;
  EXPECT_NE(lacking.output.find("agent 'augmented-sac d=1' has no experiment on task 'cartpole'"), std::string::npos)
      << lacking.output;
  fs::remove_all(base);
}

}  // namespace
