// End-to-end checks of `bpql learn` and `bpql sweep` through the real executable.
#include <gtest/gtest.h>
#include <unistd.h>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "cli_run.hpp"

namespace {

namespace fs = std::filesystem;

struct CliRun {
  int status;
  std::string err;
};

class LearnCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("bpql_learn_cli_" + std::to_string(::getpid()) + "_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  CliRun Bpql(const std::string& args) const {
    const std::string err = Path("stderr.txt");
    const std::string command = bpql::testing::CliPath() + " " + args + " > " + Path("stdout.txt") + " 2> " + err;
    const int raw = std::system(command.c_str());
    std::ifstream in(err);
    std::stringstream text;
    text << in.rdbuf();
    bpql::testing::ExpectNoSanitizerReport(args, text.str());
    return {WEXITSTATUS(raw), text.str()};
  }
  static nlohmann::json ReadJson(const std::string& path) {
    std::ifstream in(path);
    return nlohmann::json::parse(in);
  }
  fs::path dir_;
};

// Evaluation mode with a policy that never takes action 1: beta_q is n x m with null
// exactly at the never-visited pairs, beside both exact fixed points; the curve has one row
// per report.
TEST_F(LearnCliTest, LearnEvaluationJsonHasNullForUnvisitedPairs) {
  {
    std::ofstream policy(Path("policy.json"));
    policy << R"({"format": "bpql-policy/1", "num_states": 2, "num_actions": 2, "delay": 1,
                 "probabilities": [[1, 0], [1, 0], [1, 0], [1, 0]]})";
  }
  const CliRun r = Bpql("learn --toy two-state --delay 1 --policy " + Path("policy.json") +
                     " --steps 20000 --alpha 0 --json " + Path("out.json") + " --curve " + Path("curve.csv") +
                     " --curve-points 10");
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json doc = ReadJson(Path("out.json"));
  EXPECT_EQ(doc["format"], "bpql-learn/1");
  EXPECT_EQ(doc["steps"], 20000);
  EXPECT_EQ(doc["evaluation_mode"], true);
  ASSERT_EQ(doc["beta_q"].size(), 2u);
  for (int s = 0; s < 2; ++s) {
    ASSERT_EQ(doc["beta_q"][s].size(), 2u);
    EXPECT_TRUE(doc["beta_q"][s][0].is_number());
    EXPECT_TRUE(doc["beta_q"][s][1].is_null());
    EXPECT_GT(doc["visits"][s][0].get<double>(), 0.0);
    EXPECT_EQ(doc["visits"][s][1].get<double>(), 0.0);
    EXPECT_TRUE(doc["beta_q_sampled"][s][1].is_null());  // zero stationary weight
    EXPECT_TRUE(doc["beta_q_projected"][s][0].is_number());
  }
  EXPECT_TRUE(doc["distance_to_sampled"]["w"].is_number());
  EXPECT_TRUE(doc["distance_to_projected"]["max_abs"].is_number());
  std::ifstream curve(Path("curve.csv"));
  std::string line;
  int rows = -1;
  std::getline(curve, line);
  EXPECT_EQ(line, "step,w_distance_sampled,w_distance_projected,max_abs_sampled,max_abs_projected");
  for (rows = 0; std::getline(curve, line);) ++rows;
  EXPECT_EQ(rows, 10);
}

TEST_F(LearnCliTest, LearnRejectsBadInputWithExitStatus2) {
  CliRun r = Bpql("learn --algo sac");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--algo"), std::string::npos) << r.err;
  r = Bpql("learn --policy " + Path("missing.json"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("missing.json"), std::string::npos) << r.err;
  r = Bpql("learn --steps -5");
  EXPECT_EQ(r.status, 2);
  r = Bpql("learn --algo model-based --policy uniform");
  EXPECT_EQ(r.status, 2);
  r = Bpql("sweep --algos bpql,sac");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--algos"), std::string::npos) << r.err;
}

// A small sweep writes one CSV row per (delay, column) and a PNG.
TEST_F(LearnCliTest, SweepWritesCsvAndPlot) {
  const CliRun r = Bpql("sweep --toy two-state --max-delay 1 --seeds 2 --steps 3000 --algos bpql,normal --csv " +
                     Path("sweep.csv") + " --plot " + Path("sweep.png") + " --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  std::ifstream csv(Path("sweep.csv"));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "delay,total_delay,algorithm,mean,std,min,max,runs");
  int rows = 0;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 2 * (4 + 2));  // delays 0..1 x (optimal, uniform, 2 policy iterations, 2 learners)
  std::ifstream png(Path("sweep.png"), std::ios::binary);
  char magic[4] = {};
  png.read(magic, 4);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
}

}  // namespace
