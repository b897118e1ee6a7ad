// The registry (registry.cpp): names, the factory, and what MakeAgent refuses.
#include "bpql/deep/agents/registry.hpp"

#include <memory>

#include <gtest/gtest.h>

#include "deep/agents/agent_algorithm.hpp"  // private header (src/deep)
#include "deep/agents/small_config.hpp"

namespace bpql::deep {
namespace {

using testing::DelayedAlgorithms;
using testing::SmallConfig;

TEST(AgentTest, ConfigurationErrorsAreReported) {
  Rng rng(0);
  std::unique_ptr<Agent> agent;
  EXPECT_FALSE(MakeAgent(SmallConfig(Algorithm::kSac, 3, 1, 2), rng, &agent).ok());
  EXPECT_FALSE(MakeAgent(SmallConfig(Algorithm::kBpql, 0, 1, 2), rng, &agent).ok());
  Algorithm algo;
  EXPECT_TRUE(ParseAlgorithm("augmented-sac", &algo).ok());
  EXPECT_EQ(algo, Algorithm::kAugmentedSac);
  EXPECT_EQ(AlgorithmName(algo), "augmented-sac");
  EXPECT_FALSE(ParseAlgorithm("td3", &algo).ok());
}

// The delay rules are each algorithm's own (its Check), and CheckAlgorithmConfig and MakeAgent
// both ask it: over every registered algorithm, an auxiliary delay is ad-sac's alone (within
// 0..d) and a delay is refused by sac alone.
TEST(AgentTest, TheDelayRulesAreTheAlgorithmsAndBothCheckersApplyThem) {
  for (Algorithm algorithm : RegisteredAlgorithms()) {
    SCOPED_TRACE(AlgorithmName(algorithm));
    const bool sac = algorithm == Algorithm::kSac, ad = algorithm == Algorithm::kAdSac;
    AgentConfig c = SmallConfig(algorithm, 3, 1, sac ? 0 : 2);
    EXPECT_TRUE(CheckAlgorithmConfig(c).ok());
    c.aux_delay = 1;
    const Status aux = CheckAlgorithmConfig(c);
    EXPECT_EQ(aux.ok(), ad && !sac) << aux.message();
    if (!ad) {
      EXPECT_EQ(aux.message().rfind("--aux-delay: 1 is given, but only --algo ad-sac", 0), 0u) << aux.message();
    }
    c.aux_delay = 3;
    EXPECT_FALSE(CheckAlgorithmConfig(c).ok()) << "more than the delay, or not ad-sac";
    c.aux_delay = 0;
    c.delay = 2;
    const Status delayed = CheckAlgorithmConfig(c);
    EXPECT_EQ(delayed.ok(), !sac) << delayed.message();
    Rng rng(0);
    std::unique_ptr<Agent> agent;
    EXPECT_EQ(MakeAgent(c, rng, &agent).message(), delayed.message()) << "MakeAgent asks the same rule";
  }
}

// Every algorithm's name parses back to it, and the registry has a part for each.
TEST(RegistryTest, EveryAlgorithmHasANameAndAPart) {
  const std::vector<Algorithm> all = RegisteredAlgorithms();
  EXPECT_EQ(all.size(), 7u);  // bpql, augmented-sac, normal-sac, delayed-sac, sac, ad-sac, vdpo
  for (Algorithm algo : all) {
    Algorithm parsed = Algorithm::kSac;
    ASSERT_TRUE(ParseAlgorithm(AlgorithmName(algo), &parsed).ok()) << AlgorithmName(algo);
    EXPECT_EQ(parsed, algo);
    EXPECT_NE(MakeAgentAlgorithm(algo), nullptr) << AlgorithmName(algo);
  }
  Algorithm algo = Algorithm::kBpql;
  const Status s = ParseAlgorithm("td3", &algo);
  EXPECT_EQ(s.message(), "unknown algorithm 'td3' (bpql, augmented-sac, normal-sac, delayed-sac, sac, ad-sac, vdpo)");
  EXPECT_EQ(algo, Algorithm::kBpql);  // unchanged
}

// A value of Algorithm the registry does not know is refused, not built.
TEST(RegistryTest, RefusesAnUnknownAlgorithm) {
  const auto unknown = static_cast<Algorithm>(99);
  EXPECT_EQ(AlgorithmName(unknown), "?");
  EXPECT_EQ(MakeAgentAlgorithm(unknown), nullptr);
  Rng rng(0);
  std::unique_ptr<Agent> agent;
  const Status s = MakeAgent(SmallConfig(unknown, 3, 1, 2), rng, &agent);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("unknown algorithm"), std::string::npos) << s.message();
  EXPECT_EQ(agent, nullptr);
}

// The agent is of the algorithm asked for, with the configuration given; a thread count below
// 1 and a discrete agent with one action are refused.
TEST(RegistryTest, BuildsTheAlgorithmAskedForAndChecksThreads) {
  Rng rng(0);
  for (Algorithm algo : DelayedAlgorithms()) {
    for (bool discrete : {false, true}) {
      AgentConfig c = SmallConfig(algo, 3, 2, 2);
      c.discrete = discrete;
      c.threads = 2;
      std::unique_ptr<Agent> agent;
      ASSERT_TRUE(MakeAgent(c, rng, &agent).ok()) << AlgorithmName(algo);
      EXPECT_EQ(agent->algorithm(), algo);
      EXPECT_EQ(agent->config().threads, 2);
      EXPECT_EQ(agent->replay_size(), 0);
    }
  }
  std::unique_ptr<Agent> agent;
  AgentConfig c = SmallConfig(Algorithm::kBpql, 3, 1, 2);
  c.threads = 0;
  EXPECT_EQ(MakeAgent(c, rng, &agent).message(), "threads must be at least 1");
  c = SmallConfig(Algorithm::kBpql, 3, 1, 2);
  c.discrete = true;
  EXPECT_EQ(MakeAgent(c, rng, &agent).message(), "a discrete agent needs at least 2 actions");
  EXPECT_EQ(agent, nullptr);
}

}  // namespace
}  // namespace bpql::deep
