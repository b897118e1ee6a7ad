// `bpql eval`: a run folder's saved agent evaluated with the run's protocol reproduces the
// checkpoint's evaluation (config.json's episodes) and writes eval-<step>.json; missing or
// damaged folders and wrong options are refused with one line and status 2.
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "bpql/deep/training/run_files.hpp"
#include "cli_run.hpp"

namespace {

using bpql::testing::Cli;
using bpql::testing::CliRun;
namespace fs = std::filesystem;

fs::path TempPath(const std::string& name) {
  return fs::temp_directory_path() / ("bpql_eval_command_" + std::to_string(getpid()) + "_" + name);
}

const char* kTinyRun =
    "train --env pendulum --obs-delay 2 --steps 400 --warmup 100 --update-after 100 --update-every 50 "
    "--eval-every 200 --eval-episodes 3 --hidden 16,16 --batch 32 --replay 5000 --quiet --out ";

nlohmann::json ReadJson(const fs::path& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

TEST(EvalCommandTest, ReproducesTheCheckpointsEvaluationAndWritesIt) {
  const fs::path dir = TempPath("run");
  fs::remove_all(dir);
  CliRun r = Cli(std::string(kTinyRun) + dir.string());
  ASSERT_EQ(r.status, 0) << r.output;
  r = Cli("eval " + dir.string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("checkpoint at step 400"), std::string::npos) << r.output;
  const nlohmann::json doc = ReadJson(dir / "eval-400.json");
  EXPECT_EQ(doc.at("format"), "bpql-eval/1");
  EXPECT_EQ(doc.at("checkpoint_step"), 400);
  EXPECT_EQ(doc.at("episodes"), 3);
  EXPECT_EQ(doc.at("obs_delay"), 2);
  std::vector<bpql::deep::EvalPoint> rows;
  ASSERT_TRUE(bpql::deep::ReadEvalCsv((dir / "eval.csv").string(), &rows).ok());
  // eval.csv writes two decimals; the evaluation itself is exactly the same (TrainedAgentTest).
  for (const auto& [key, value] : {std::pair{"mean", rows.back().mean}, std::pair{"std", rows.back().std},
                                   std::pair{"min", rows.back().min}, std::pair{"max", rows.back().max}})
    EXPECT_NEAR(doc.at(key).get<double>(), value, 0.005 + 1e-12) << key;
  // More episodes: another file content, same name (the checkpoint's step), written whole.
  r = Cli("eval " + dir.string() + " --episodes 5 --quiet");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_TRUE(r.output.empty()) << r.output;
  EXPECT_EQ(ReadJson(dir / "eval-400.json").at("episodes"), 5);
  EXPECT_FALSE(fs::exists(dir / "eval-400.json.tmp"));
  r = Cli("eval " + dir.string() + " --checkpoint 400 --quiet");
  EXPECT_EQ(r.status, 0) << r.output;

  for (const auto& [args, expected] :
       {std::pair<std::string, std::string>{"--checkpoint 200", "keeps its latest checkpoint only, at step 400"},
        {"--episodes 0", "--episodes: 0 is not >= 1"},
        {"--threads 3", "--threads must be 1 or 2, not '3'"}}) {
    r = Cli("eval " + dir.string() + " " + args);
    SCOPED_TRACE(args);
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_NE(r.output.find(expected), std::string::npos) << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
  }
  fs::remove_all(dir / "checkpoint");
  r = Cli("eval " + dir.string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("no checkpoint"), std::string::npos) << r.output;
  r = Cli("eval " + (dir / "missing").string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("config.json"), std::string::npos) << r.output;
  r = Cli("eval");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("name the run folder"), std::string::npos) << r.output;
  fs::remove_all(dir);
}

}  // namespace
