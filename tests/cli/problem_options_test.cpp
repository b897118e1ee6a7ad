// The tabular problem options (src/cli/problem_options.cpp): which MDP, which policy, byte
// sizes. Specs are parsed exactly: every malformed one is refused naming its option.
#include "cli/problem_options.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "bpql/delay/policy.hpp"
#include "bpql/support/random.hpp"
#include "cli/parse_options.hpp"

namespace bpql::cli {
namespace {

ProblemArgs Garnet(const std::string& spec) {
  ProblemArgs args;
  args.garnet = spec;
  return args;
}

void ExpectRefused(const ProblemArgs& args, StatusCode code, const std::string& named) {
  FiniteMdp mdp;
  const Status st = LoadProblemMdp(args, &mdp);
  EXPECT_EQ(st.code(), code) << st.message();
  EXPECT_NE(st.message().find(named), std::string::npos) << st.message();
}

// Every N,M,B with 1 <= B <= N gives that Garnet: n states, m actions, b successors.
TEST(ProblemOptionsTest, GarnetSpecsWithinTheirBoundsGiveThatGarnet) {
  Rng rng(3);
  for (int trial = 0; trial < 60; ++trial) {
    const int n = 1 + static_cast<int>(rng.UniformInt(40)), m = 1 + static_cast<int>(rng.UniformInt(5));
    const int b = 1 + static_cast<int>(rng.UniformInt(static_cast<std::uint64_t>(n)));
    ProblemArgs args = Garnet(std::to_string(n) + "," + std::to_string(m) + "," + std::to_string(b));
    args.seed = trial;
    int checked = 0;
    args.check_request = [&](int cn, int cm, int cb) {
      EXPECT_EQ(cn, n);
      EXPECT_EQ(cm, m);
      EXPECT_EQ(cb, b);
      ++checked;
      return Status::Ok();
    };
    FiniteMdp mdp;
    const Status st = LoadProblemMdp(args, &mdp);
    ASSERT_TRUE(st.ok()) << args.garnet << ": " << st.message();
    EXPECT_EQ(checked, 1);
    EXPECT_EQ(mdp.num_states, n);
    EXPECT_EQ(mdp.num_actions, m);
    EXPECT_EQ(mdp.MaxBranching(), b) << args.garnet;
    EXPECT_EQ(mdp.discount, 0.9);
    FiniteMdp again;
    ASSERT_TRUE(LoadProblemMdp(args, &again).ok());
    EXPECT_TRUE(again.rewards == mdp.rewards) << "the seed decides the Garnet";
  }
}

TEST(ProblemOptionsTest, MalformedOrOutOfBoundsGarnetSpecsAreRefusedNamingTheOption) {
  for (const char* bad : {"3", "3,2", "3,2,1,1", "3,2,1,", ",3,2,1", "3,,1", "a,2,1", "3,2,b", " 3,2,1", "3,2,1 ",
                          "+3,2,1", "3,-2,1", "1e1,2,1", "3.0,2,1", "0,2,1", "3,0,1", "3,2,0", "99999999999,2,1",
                          "3;2;1", "3,2,1\n"}) {
    SCOPED_TRACE(std::string("--garnet '") + bad + "'");
    ExpectRefused(Garnet(bad), StatusCode::kInvalidArgument, "--garnet: '");
  }
  ExpectRefused(Garnet("3,2,4"), StatusCode::kInvalidArgument, "--garnet: branching 4 is more than the 3 states");
  ExpectRefused(Garnet("5,2,6"), StatusCode::kInvalidArgument, "--garnet: branching 6");
}

// A Garnet that would not fit is refused (ResourceExhausted, exit 2) before it is generated,
// and before the command's own check; a refusal by that check comes before generation too.
TEST(ProblemOptionsTest, OversizedGarnetsAreRefusedBeforeGeneration) {
  ProblemArgs args = Garnet("2000000,100,100");
  args.memory_limit_bytes = 1ULL << 20;
  bool called = false;
  args.check_request = [&](int, int, int) {
    called = true;
    return Status::Ok();
  };
  FiniteMdp mdp;
  const Status st = LoadProblemMdp(args, &mdp);
  EXPECT_EQ(st.code(), StatusCode::kResourceExhausted) << st.message();
  EXPECT_FALSE(called);
  EXPECT_EQ(mdp.num_states, 0);
  ProblemArgs refused = Garnet("4,2,2");
  refused.check_request = [](int, int, int) { return Status::ResourceExhausted("too big for the engine"); };
  FiniteMdp untouched;
  const Status again = LoadProblemMdp(refused, &untouched);
  EXPECT_EQ(again.code(), StatusCode::kResourceExhausted);
  EXPECT_EQ(again.message(), "too big for the engine");
  EXPECT_EQ(untouched.num_states, 0);
}

TEST(ProblemOptionsTest, SourcesAndDiscountsAreChecked) {
  ProblemArgs two = Garnet("3,2,1");
  two.toy = "ring";
  two.toy_given = true;  // the command's default toy counts only when given
  ExpectRefused(two, StatusCode::kInvalidArgument, "at most one of --mdp, --garnet and --toy");
  ProblemArgs file;
  file.mdp_file = "/nonexistent/m.json";
  file.discount_given = true;
  ExpectRefused(file, StatusCode::kInvalidArgument, "--discount: not allowed with --mdp");
  for (double gamma : {0.0, 1.0, -0.5, 1.5, std::nan(""), std::numeric_limits<double>::infinity()}) {
    ProblemArgs toy;
    toy.toy = "two-state";
    toy.discount = gamma;
    ExpectRefused(toy, StatusCode::kInvalidArgument, "--discount: ");
  }
  ProblemArgs toy;
  toy.toy = "ring";
  toy.discount = 0.5;
  FiniteMdp mdp;
  ASSERT_TRUE(LoadProblemMdp(toy, &mdp).ok());
  EXPECT_EQ(mdp.num_states, 6);
  EXPECT_EQ(mdp.discount, 0.5);
}

// --concentration gives the Dirichlet Garnet of the same (N, M, B, seed), only with --garnet and
// only positive and finite.
TEST(ProblemOptionsTest, ConcentrationGivesTheDirichletGarnetAndIsChecked) {
  ProblemArgs args = Garnet("6,2,3");
  args.seed = 4;
  args.concentration = 0.5;
  args.concentration_given = true;
  FiniteMdp mdp, direct;
  ASSERT_TRUE(LoadProblemMdp(args, &mdp).ok());
  ASSERT_TRUE(MakeGarnet(6, 2, 3, 4, 0.9, 0.5, &direct).ok());
  EXPECT_EQ(mdp.name, direct.name);
  for (int a = 0; a < 2; ++a) EXPECT_EQ((Eigen::MatrixXd(mdp.P(a)) - Eigen::MatrixXd(direct.P(a))).norm(), 0.0);
  for (double c : {0.0, -2.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    args.concentration = c;
    ExpectRefused(args, StatusCode::kInvalidArgument, "--concentration: ");
  }
  ProblemArgs toy;
  toy.toy = "ring";
  toy.concentration = 1.0;
  toy.concentration_given = true;
  ExpectRefused(toy, StatusCode::kInvalidArgument, "--concentration: only used with --garnet");
}

TEST(ProblemOptionsTest, PolicySpecsBuildTheirPolicyAndMalformedOnesAreRefused) {
  FiniteMdp mdp;
  ASSERT_TRUE(MakeToyMdp("two-state", 0.9, &mdp).ok());
  AugmentedSpace space, plain;
  ASSERT_TRUE(AugmentedSpace::Create(2, 2, 2, &space).ok());
  ASSERT_TRUE(AugmentedSpace::Create(2, 2, 0, &plain).ok());
  auto load = [&](const std::string& spec, RowMatrix* policy) {
    ProblemArgs args;
    args.policy = spec;
    return LoadProblemPolicy(args, mdp, space, policy);
  };
  RowMatrix p;
  ASSERT_TRUE(load("uniform", &p).ok());
  EXPECT_TRUE(p == UniformPolicy(space));
  ASSERT_TRUE(load("softmax:7:0.5", &p).ok());
  EXPECT_TRUE(p == SoftmaxPolicy(space, 7, 0.5));
  ASSERT_TRUE(load("lifted-softmax:7:0.5", &p).ok());
  EXPECT_TRUE(p == LiftPolicy(BeliefMatrix(mdp, space), SoftmaxPolicy(plain, 7, 0.5)));
  for (const std::string& prefix : {std::string("softmax:"), std::string("lifted-softmax:")})
    for (const char* bad : {"", "1", "1:", ":1", "1:0", "1:-2", "1:nan", "x:1", "1:1:", "1:1:1", "-1:1", "1.5:1", "1: 1"}) {
      const std::string spec = prefix + bad;
      const Status st = load(spec, &p);
      EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << spec;
      EXPECT_NE(st.message().find("--policy: '" + spec + "' must be " + prefix + "SEED:TEMP"), std::string::npos)
          << spec << ": " << st.message();
    }
  for (const std::string& spec : {std::string("/nonexistent/p.json"), std::string("lifted:/nonexistent/p.json")}) {
    const Status st = load(spec, &p);
    EXPECT_FALSE(st.ok()) << spec;
    EXPECT_NE(st.message().find("/nonexistent/p.json"), std::string::npos) << st.message();
  }
}

TEST(ProblemOptionsTest, ByteSizesParseExactlyAndMalformedOnesAreRefusedNamingTheOption) {
  const std::pair<const char*, std::uint64_t> good[] = {{"1", 1},
                                                        {"1000000", 1000000},
                                                        {"512M", 512ULL << 20},
                                                        {"512m", 512ULL << 20},
                                                        {"8G", 8ULL << 30},
                                                        {"1.5K", 1536},
                                                        {"2k", 2048},
                                                        {"16000000000G", 16000000000ULL << 30}};
  for (const auto& [text, bytes] : good) {
    std::uint64_t parsed = 0;
    const Status st = ParseByteSize(text, "--memory-limit", &parsed);
    ASSERT_TRUE(st.ok()) << text << ": " << st.message();
    EXPECT_EQ(parsed, bytes) << text;
  }
  for (const char* bad : {"", "M", "0", "0G", "-1G", "nan", "inf", "infG", "1e30G", "2e19", "12X", "8 G", "G8", "8GB", "1,5K"}) {
    std::uint64_t parsed = 7;
    const Status st = ParseByteSize(bad, "--memory-limit", &parsed);
    EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << bad;
    EXPECT_EQ(st.message().rfind("--memory-limit: ", 0), 0u) << st.message();
    EXPECT_EQ(parsed, 7u) << bad;
    EXPECT_EQ(ExitStatus(st), kExitBadInput);
  }
}

}  // namespace
}  // namespace bpql::cli
