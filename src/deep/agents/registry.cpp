#include "bpql/deep/agents/registry.hpp"

#include "agents/agent_algorithm.hpp"
#include "agents/continuous_sac.hpp"
#include "agents/discrete_sac.hpp"
#include "agents/sac_core.hpp"

namespace bpql::deep {

// Each algorithm's file (bpql.cpp, ...) defines its part of the seam.
std::unique_ptr<AgentAlgorithm> MakeBpqlAlgorithm();
std::unique_ptr<AgentAlgorithm> MakeAugmentedSacAlgorithm();
std::unique_ptr<AgentAlgorithm> MakeNormalSacAlgorithm();
std::unique_ptr<AgentAlgorithm> MakeDelayedSacAlgorithm();
std::unique_ptr<AgentAlgorithm> MakeSacAlgorithm();
std::unique_ptr<AgentAlgorithm> MakeAdSacAlgorithm();
std::unique_ptr<AgentAlgorithm> MakeVdpoAlgorithm();

namespace {

struct Registration {
  Algorithm algorithm;
  const char* name;  // on the command line and in config.json
  std::unique_ptr<AgentAlgorithm> (*make)();
};

// The registry: one line per algorithm, in the order the error message lists them.
constexpr Registration kRegistry[] = {
    {Algorithm::kBpql, "bpql", MakeBpqlAlgorithm},
    {Algorithm::kAugmentedSac, "augmented-sac", MakeAugmentedSacAlgorithm},
    {Algorithm::kNormalSac, "normal-sac", MakeNormalSacAlgorithm},
    {Algorithm::kDelayedSac, "delayed-sac", MakeDelayedSacAlgorithm},
    {Algorithm::kSac, "sac", MakeSacAlgorithm},
    {Algorithm::kAdSac, "ad-sac", MakeAdSacAlgorithm},
    {Algorithm::kVdpo, "vdpo", MakeVdpoAlgorithm},
};

const Registration* Find(Algorithm algorithm) {
  for (const Registration& r : kRegistry)
    if (r.algorithm == algorithm) return &r;
  return nullptr;
}

}  // namespace

Status ParseAlgorithm(const std::string& name, Algorithm* algorithm) {
  std::string known;
  for (const Registration& r : kRegistry) {
    if (name == r.name) {
      *algorithm = r.algorithm;
      return Status::Ok();
    }
    known += known.empty() ? r.name : std::string(", ") + r.name;
  }
  return Status::InvalidArgument("unknown algorithm '" + name + "' (" + known + ")");
}

std::string AlgorithmName(Algorithm algorithm) {
  const Registration* r = Find(algorithm);
  return r != nullptr ? r->name : "?";
}

std::vector<Algorithm> RegisteredAlgorithms() {
  std::vector<Algorithm> all;
  for (const Registration& r : kRegistry) all.push_back(r.algorithm);
  return all;
}

Status CheckAlgorithmConfig(const AgentConfig& config) {
  std::unique_ptr<AgentAlgorithm> algorithm = MakeAgentAlgorithm(config.algorithm);
  if (algorithm == nullptr)
    return Status::InvalidArgument("unknown algorithm " + std::to_string(static_cast<int>(config.algorithm)));
  return algorithm->Check(config);
}

std::unique_ptr<AgentAlgorithm> MakeAgentAlgorithm(Algorithm algorithm) {
  const Registration* r = Find(algorithm);
  return r != nullptr ? r->make() : nullptr;
}

Status MakeAgent(const AgentConfig& config, Rng& rng, std::unique_ptr<Agent>* agent) {
  std::unique_ptr<AgentAlgorithm> algorithm = MakeAgentAlgorithm(config.algorithm);
  if (algorithm == nullptr)
    return Status::InvalidArgument("unknown algorithm " + std::to_string(static_cast<int>(config.algorithm)));
  if (config.obs_dim <= 0 || config.act_dim <= 0)
    return Status::InvalidArgument("agent needs positive observation and action dimensions");
  if (config.delay < 0) return Status::InvalidArgument("delay must be >= 0");
  BPQL_RETURN_IF_ERROR(algorithm->Check(config));
  if (config.batch_size <= 0) return Status::InvalidArgument("batch size must be positive");
  if (config.replay_capacity <= 0) return Status::InvalidArgument("replay capacity must be positive");
  if (config.hidden.empty()) return Status::InvalidArgument("hidden layers must not be empty");
  for (int h : config.hidden)
    if (h <= 0) return Status::InvalidArgument("hidden layer sizes must be positive");
  if (!(config.initial_alpha > 0)) return Status::InvalidArgument("initial alpha must be positive");
  if (config.threads < 1) return Status::InvalidArgument("threads must be at least 1");
  if (config.discrete && config.act_dim < 2)
    return Status::InvalidArgument("a discrete agent needs at least 2 actions");
  std::unique_ptr<SacLosses> losses = config.discrete ? MakeDiscreteSacLosses() : MakeContinuousSacLosses();
  *agent = MakeSacAgent(config, std::move(losses), std::move(algorithm), rng);
  return Status::Ok();
}

}  // namespace bpql::deep
