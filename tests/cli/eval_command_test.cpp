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
       {std::pair<std::string, std::string>{"--checkpoint 200", "--checkpoint 200: " + dir.string() + " keeps the "
                                                                "checkpoints of steps 400 (the latest; --checkpoint-every keeps others)"},
        {"--checkpoint 4OO", "--checkpoint must be latest, best or the step of an evaluation, not '4OO'"},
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

// Checkpoints kept beside the latest (--checkpoint-every, --keep, the best one): each is
// evaluated with the run's protocol to its own evaluation's eval.csv row; a step whose
// checkpoint was not kept is refused, naming those that were.
TEST(EvalCommandTest, KeptAndBestCheckpointsReproduceTheirEvaluations) {
  const fs::path dir = TempPath("kept");
  std::string every_100 = kTinyRun;
  every_100.replace(every_100.find("--eval-every 200"), 16, "--eval-every 100");
  fs::remove_all(dir);
  CliRun r = Cli(every_100 + dir.string() + " --checkpoint-every 200 --keep 1");
  ASSERT_EQ(r.status, 0) << r.output;
  std::vector<bpql::deep::EvalPoint> rows;
  ASSERT_TRUE(bpql::deep::ReadEvalCsv((dir / "eval.csv").string(), &rows).ok());
  ASSERT_EQ(rows.size(), 4u);  // steps 100, 200, 300, 400
  // --keep 1: of step-200 and step-400 only the later is left; the best is the first argmax.
  EXPECT_FALSE(fs::exists(dir / "checkpoints" / "step-200"));
  EXPECT_TRUE(fs::is_directory(dir / "checkpoints" / "step-400"));
  EXPECT_TRUE(fs::is_directory(dir / "checkpoints" / "best"));
  std::size_t best = 0;
  for (std::size_t i = 1; i < rows.size(); ++i)
    if (rows[i].mean > rows[best].mean) best = i;
  for (const auto& [choice, row] : {std::pair<std::string, std::size_t>{"best", best}, {"400", 3}, {"latest", 3}}) {
    SCOPED_TRACE(choice);
    r = Cli("eval " + dir.string() + " --quiet --checkpoint " + choice);
    ASSERT_EQ(r.status, 0) << r.output;
    const nlohmann::json doc = ReadJson(dir / ("eval-" + std::to_string(rows[row].step) + ".json"));
    EXPECT_EQ(doc.at("checkpoint_step"), rows[row].step);
    EXPECT_NEAR(doc.at("mean").get<double>(), rows[row].mean, 0.005 + 1e-12);
    EXPECT_NEAR(doc.at("std").get<double>(), rows[row].std, 0.005 + 1e-12);
  }
  r = Cli("eval " + dir.string() + " --checkpoint 200");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("keeps the checkpoints of steps 400 (the latest"), std::string::npos) << r.output;
  // Without --keep every one is kept; --checkpoint-every must be a multiple of --eval-every.
  fs::remove_all(dir);
  r = Cli(every_100 + dir.string() + " --checkpoint-every 200");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_TRUE(fs::is_directory(dir / "checkpoints" / "step-200"));
  r = Cli("eval " + dir.string() + " --quiet --checkpoint 200");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NEAR(ReadJson(dir / "eval-200.json").at("mean").get<double>(), rows[1].mean, 0.005 + 1e-12);
  fs::remove_all(dir);
  r = Cli(every_100 + dir.string() + " --checkpoint-every 150");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--checkpoint-every 150: checkpoints are saved at evaluations, so it must be a multiple of "
                          "--eval-every (100)"),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir / "config.json"));
  fs::remove_all(dir);
}

}  // namespace
