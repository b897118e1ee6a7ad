// The options shared by `bpql learn` and `bpql sweep` (src/cli/learn_options.cpp): their
// defaults, their checks and how they reach the learner and the simulator.
#include "cli/learn_options.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "bpql/tabular/learn_settings.hpp"
#include "cli/option_rows.hpp"
#include "cli/parse_options.hpp"

namespace bpql::cli {
namespace {

namespace po = boost::program_options;

Status ParseLearn(const std::vector<std::string>& words, LearnArgs* args, double exploration = 0.0) {
  args->exploration = exploration;  // the command's default, set before the rows are registered
  po::options_description desc("test");
  AddLearnOptions(desc, *args);
  po::variables_map vm;
  BPQL_RETURN_IF_ERROR(ParseArguments("learn", desc, words, &vm));
  return ApplyLearnOptions(vm, args);
}

// The rows read without their range checks, so that the library's own checks can be seen.
Status ParseLearnRowsOnly(const std::vector<std::string>& words, LearnArgs* args) {
  po::options_description desc("test");
  AddLearnOptions(desc, *args);
  po::variables_map vm;
  BPQL_RETURN_IF_ERROR(ParseArguments("learn", desc, words, &vm));
  BPQL_RETURN_IF_ERROR(ApplyOptionRows(LearnSettingRows(), vm, args));
  FinishLearnSettings(args);
  return Status::Ok();
}

// The run's rows (--delay, --algo, --seed, --curve-points: bpql.learn's delay, algo, seed,
// curve_points): every learner's name is read as its kind and written back as its name, the
// defaults are LearnRunSettings', and values outside a row are refused naming it.
TEST(LearnOptionsTest, TheRunTableReadsEveryLearnerAndRefusesOutsideItsRows) {
  const auto rows = LearnRunRows();
  const LearnRunSettings defaults;
  ASSERT_NE(FindOption(rows, "algo"), nullptr);
  EXPECT_EQ(OptionText(*FindOption(rows, "algo"), defaults), "bpql");
  EXPECT_EQ(OptionText(*FindOption(rows, "delay"), defaults), "2");
  EXPECT_EQ(OptionText(*FindOption(rows, "curve-points"), defaults), "100");
  for (LearnerKind kind : AllLearnerKinds()) {
    LearnRunSettings run;
    ASSERT_TRUE(ParseOptionText(*FindOption(rows, "algo"), LearnerKindName(kind), &run).ok()) << LearnerKindName(kind);
    EXPECT_EQ(run.algo, kind);
    EXPECT_EQ(OptionText(*FindOption(rows, "algo"), run), LearnerKindName(kind));
  }
  LearnRunSettings run;
  EXPECT_EQ(ParseOptionText(*FindOption(rows, "algo"), "sac", &run).message(),
            "--algo: 'sac' is not bpql, augmented, normal, model-based or ad-ql");
  const std::pair<const char*, const char*> cases[] = {{"delay", "-1"}, {"curve-points", "0"}};
  for (const auto& [name, text] : cases) {
    LearnRunSettings r;
    ASSERT_TRUE(ParseOptionText(*FindOption(rows, name), text, &r).ok()) << name;
    EXPECT_EQ(CheckOptionRanges(rows, r).code(), StatusCode::kInvalidArgument) << name;
    EXPECT_NE(CheckOptionRanges(rows, r).message().find(std::string("--") + name + ": " + text), std::string::npos)
        << CheckOptionRanges(rows, r).message();
  }
}

// The table refuses values outside a row's range as it reads them, naming the option, before
// the library sees them.
TEST(LearnOptionsTest, TheTableRefusesValuesOutsideARowsRange) {
  const std::pair<std::vector<std::string>, const char*> cases[] = {
      {{"--action-delay", "-1"}, "--action-delay: -1 is not >= 0"},
      {{"--steps", "0"}, "--steps: 0 is not positive"},
      {{"--horizon", "-1"}, "--horizon: -1 is not >= 0"},
      {{"--exploration", "1.5"}, "--exploration: 1.5 is not in [0, 1]"},
      {{"--step-exponent", "0.5"}, "--step-exponent: 0.5 is not in (0.5, 1]"},
      {{"--target-entropy", "nan"}, "--target-entropy: nan is not a finite number (or auto)"},
      {{"--target-entropy", "-inf"}, "--target-entropy: -inf is not a finite number"},
  };
  for (const auto& [words, message] : cases) {
    LearnArgs args;
    EXPECT_EQ(ParseLearn(words, &args).message(), message);
  }
  LearnArgs args;
  ASSERT_TRUE(ParseLearn({"--target-entropy", "auto"}, &args).ok());
  EXPECT_TRUE(std::isnan(args.target_entropy));
  EXPECT_FALSE(args.target_entropy_given) << "auto is the default, 0.5 log m";
}

TEST(LearnOptionsTest, DefaultsReachTheLearnerAndTheSimulator) {
  LearnArgs args;
  ASSERT_TRUE(ParseLearn({}, &args, 0.1).ok());
  EXPECT_EQ(args.exploration, 0.1) << "the command's default exploration";
  LearnerOptions learner;
  SimulatorOptions simulator;
  ASSERT_TRUE(BuildLearnOptions(args, 2, 3, &learner, &simulator).ok());
  const LearnArgs defaults;
  EXPECT_EQ(simulator.observation_delay, 2);
  EXPECT_EQ(simulator.action_delay, 0);
  EXPECT_EQ(simulator.horizon, 0);
  EXPECT_EQ(simulator.filler_action, -1);
  EXPECT_EQ(learner.temperature.alpha, defaults.alpha);
  EXPECT_FALSE(learner.temperature.automatic);
  EXPECT_TRUE(std::isnan(learner.temperature.target_entropy)) << "NaN: the learner's default 0.5 log m";
  EXPECT_EQ(learner.temperature.rate, defaults.alpha_rate);
  EXPECT_EQ(learner.critic_step.scale, 1.0);
  EXPECT_EQ(learner.critic_step.offset, 10.0);
  EXPECT_EQ(learner.critic_step.exponent, 0.85);
  EXPECT_EQ(learner.policy_rate, defaults.policy_rate);
  EXPECT_EQ(learner.exploration, 0.1);
  EXPECT_FALSE(learner.counted_model);
}

TEST(LearnOptionsTest, GivenValuesReachTheLearnerAndTheSimulator) {
  LearnArgs args;
  ASSERT_TRUE(ParseLearn({"--action-delay", "2", "--steps", "77", "--alpha", "0.25", "--auto-alpha", "--target-entropy",
                          "0.3", "--alpha-rate", "0.01", "--step-scale", "0.5", "--step-offset", "4", "--step-exponent",
                          "0.7", "--policy-rate", "0.2", "--horizon", "9", "--filler", "1", "--exploration", "0.05",
                          "--counted-model"},
                         &args)
                  .ok());
  LearnerOptions learner;
  SimulatorOptions simulator;
  ASSERT_TRUE(BuildLearnOptions(args, 1, 2, &learner, &simulator).ok());
  EXPECT_EQ(args.steps, 77);
  EXPECT_EQ(simulator.total_delay(), 3);
  EXPECT_EQ(simulator.horizon, 9);
  EXPECT_EQ(simulator.filler_action, 1);
  EXPECT_EQ(learner.temperature.alpha, 0.25);
  EXPECT_TRUE(learner.temperature.automatic);
  EXPECT_EQ(learner.temperature.target_entropy, 0.3);
  EXPECT_EQ(learner.temperature.rate, 0.01);
  EXPECT_EQ(learner.critic_step.scale, 0.5);
  EXPECT_EQ(learner.critic_step.offset, 4.0);
  EXPECT_EQ(learner.critic_step.exponent, 0.7);
  EXPECT_EQ(learner.policy_rate, 0.2);
  EXPECT_EQ(learner.exploration, 0.05);
  EXPECT_TRUE(learner.counted_model);
}

// Each check names its option, and nothing is written on a refusal.
TEST(LearnOptionsTest, OutOfRangeSimulatorSettingsAreRefusedNamingTheOption) {
  struct Case {
    std::vector<std::string> words;
    int observation_delay;
    const char* named;
  };
  const Case cases[] = {
      {{"--action-delay", "-1"}, 0, "--action-delay: -1 is negative"},
      {{}, -2, "--delay: -2 is negative"},
      {{"--steps", "-5"}, 0, "--steps: -5 is negative"},
      {{"--horizon", "-1"}, 0, "--horizon: -1 is negative"},
      {{"--target-entropy", "-inf"}, 0, "--target-entropy: -inf is not a finite number"},
  };
  for (const Case& c : cases) {
    LearnArgs args;
    ASSERT_TRUE(ParseLearnRowsOnly(c.words, &args).ok()) << c.named;
    LearnerOptions learner;
    SimulatorOptions simulator;
    simulator.horizon = 123;
    const Status st = BuildLearnOptions(args, c.observation_delay, 2, &learner, &simulator);
    EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << c.named;
    EXPECT_EQ(st.message(), c.named);
    EXPECT_EQ(simulator.horizon, 123) << "written on a refusal";
  }
}

// --filler is "uniform" or an action index 0..m-1 in plain decimal; anything else is refused.
TEST(LearnOptionsTest, FillerIsUniformOrAnActionIndex) {
  for (int m = 1; m <= 5; ++m) {
    for (int a = 0; a < m; ++a) {
      LearnArgs args;
      args.filler = std::to_string(a);
      LearnerOptions learner;
      SimulatorOptions simulator;
      ASSERT_TRUE(BuildLearnOptions(args, 0, m, &learner, &simulator).ok()) << a;
      EXPECT_EQ(simulator.filler_action, a);
    }
    for (const std::string& bad : {std::to_string(m), std::string("-1"), std::string(""), std::string("1x"),
                                  std::string(" 0"), std::string("+0"), std::string("Uniform"), std::string("0.0")}) {
      LearnArgs args;
      args.filler = bad;
      LearnerOptions learner;
      SimulatorOptions simulator;
      const Status st = BuildLearnOptions(args, 0, m, &learner, &simulator);
      EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << "'" << bad << "'";
      EXPECT_EQ(st.message(), "--filler: '" + bad + "' is not uniform or an action 0.." + std::to_string(m - 1));
    }
  }
}

TEST(LearnOptionsTest, MalformedNumbersAreRefusedByTheParserNamingTheOption) {
  for (const char* option : {"--action-delay", "--steps", "--alpha", "--step-exponent", "--horizon", "--exploration"})
    for (const char* bad : {"x", "1x", "1,5"}) {
      LearnArgs args;
      const Status st = ParseLearn({option, bad}, &args);
      EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << option << " " << bad;
      EXPECT_NE(st.message().find(option), std::string::npos) << st.message();
    }
}

// Non-finite entries (never-visited pairs) become null; finite ones keep every bit.
TEST(LearnOptionsTest, MatrixToJsonWritesNonFiniteEntriesAsNull) {
  Eigen::MatrixXd x(2, 3);
  x << 0.1, -2.5e-300, std::nan(""), INFINITY, -INFINITY, 1.0 / 3.0;
  const nlohmann::json rows = MatrixToJson(x);
  ASSERT_EQ(rows.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    ASSERT_EQ(rows[i].size(), 3u);
    for (int k = 0; k < 3; ++k) {
      if (std::isfinite(x(i, k))) {
        EXPECT_EQ(rows[i][k].get<double>(), x(i, k));
        EXPECT_EQ(nlohmann::json::parse(rows.dump())[i][k].get<double>(), x(i, k)) << "round trip";
      } else {
        EXPECT_TRUE(rows[i][k].is_null());
      }
    }
  }
  EXPECT_EQ(MatrixToJson(Eigen::MatrixXd(0, 2)), nlohmann::json::array());
}

}  // namespace
}  // namespace bpql::cli
