// End-to-end checks of `bpql learn` and `bpql sweep` through the real executable.
#include <gtest/gtest.h>
#include <unistd.h>
#include <nlohmann/json.hpp>

#include <algorithm>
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

// Nothing that a user writes (a path, an MDP's name) reaches gnuplot as code: a name built to
// call gnuplot's system() is drawn as text, and the file it would create never appears.
TEST_F(LearnCliTest, SweepPlotPassesNamesToGnuplotAsData) {
  const std::string pwned = Path("PWNED");
  const std::string mdp = Path("named.json");
  std::ofstream(mdp) << R"({"format": "bpql-mdp/1", "name": "n\".system(\"touch )" << pwned
                     << R"(\").\"", "num_states": 2, "num_actions": 2, "discount": 0.9,
    "transitions": [[0,0,0,0.5],[0,0,1,0.5],[0,1,1,1.0],[1,0,0,1.0],[1,1,0,0.25],[1,1,1,0.75]],
    "rewards": [[1.0, 0.0], [0.0, 0.5]]})";
  // gnuplot runs in this process's working folder: a relative `touch PWNED` would land here.
  const std::string quoted_png = Path("q'.system('touch PWNED').'.png");
  const CliRun r = Bpql("sweep --mdp " + mdp + " --max-delay 1 --seeds 1 --steps 500 --algos bpql --plot \"" +
                        quoted_png + "\" --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_FALSE(fs::exists(pwned));
  EXPECT_FALSE(fs::exists("PWNED"));
  EXPECT_TRUE(fs::exists(quoted_png));
  // No side files beside the picture, no temporary left behind.
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir_)) files += entry.is_regular_file() ? 1 : 0;
  EXPECT_EQ(files, 4) << "named.json, the picture, stdout.txt and stderr.txt only";
}

// Outputs are checked before the learning runs, and a sweep that fails leaves no output.
TEST_F(LearnCliTest, SweepChecksItsOutputsFirst) {
  CliRun r = Bpql("sweep --toy two-state --max-delay 1 --seeds 1 --steps 500 --csv " + Path("missing/x.csv"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("does not exist"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("delay 0 done"), std::string::npos) << "refused before any learning: " << r.err;
  r = Bpql("sweep --toy two-state --max-delay 1 --seeds 1 --steps 500 --plot " + Path("p.gif"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(".png, .svg or .pdf"), std::string::npos) << r.err;
  // The CSV is staged with the picture: when the picture cannot be written neither appears.
  fs::create_directories(Path("taken.png"));
  r = Bpql("sweep --toy two-state --max-delay 0 --seeds 1 --steps 500 --algos bpql --csv " + Path("s.csv") + " --plot " +
           Path("taken.png") + " --quiet");
  EXPECT_EQ(r.status, 2);
  EXPECT_FALSE(fs::exists(Path("s.csv")));
}

// Options outside their documented range are refused before any work, naming the option.
TEST_F(LearnCliTest, LearnOptionsOutsideTheirRangeAreRefused) {
  const std::pair<const char*, const char*> cases[] = {
      {"--step-exponent 0.3", "--step-exponent"},         {"--step-exponent 1.5", "--step-exponent"},
      {"--step-exponent nan", "--step-exponent"},         {"--target-entropy nan", "--target-entropy"},
      {"--target-entropy inf", "--target-entropy"},       {"--auto-alpha --target-entropy 5", "--target-entropy"},
      {"--step-offset inf", "--step-offset"},             {"--auto-alpha --alpha-rate inf", "--alpha-rate"},
      {"--alpha 1e400", "--alpha"},
  };
  for (const auto& [bad, option] : cases) {
    const CliRun r = Bpql(std::string("learn --toy ring --delay 1 --steps 100 ") + bad);
    EXPECT_EQ(r.status, 2) << bad << ": " << r.err;
    EXPECT_NE(r.err.find(option), std::string::npos) << bad << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
}

}  // namespace
