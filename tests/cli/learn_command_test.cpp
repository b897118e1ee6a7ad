// End-to-end checks of `bpql learn` through the real executable.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <fstream>
#include <string>

#include "command_folder.hpp"

namespace {

class LearnCliTest : public bpql::testing::CommandFolderTest {
 protected:
  LearnCliTest() : CommandFolderTest("bpql_learn_cli") {}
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
  const Run r = Bpql("learn --toy two-state --delay 1 --policy " + Path("policy.json") +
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
  Run r = Bpql("learn --algo sac");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--algo"), std::string::npos) << r.err;
  r = Bpql("learn --policy " + Path("missing.json"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("missing.json"), std::string::npos) << r.err;
  r = Bpql("learn --steps -5");
  EXPECT_EQ(r.status, 2);
  r = Bpql("learn --algo model-based --policy uniform");
  EXPECT_EQ(r.status, 2);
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
    const Run r = Bpql(std::string("learn --toy ring --delay 1 --steps 100 ") + bad);
    EXPECT_EQ(r.status, 2) << bad << ": " << r.err;
    EXPECT_NE(r.err.find(option), std::string::npos) << bad << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
}

}  // namespace
