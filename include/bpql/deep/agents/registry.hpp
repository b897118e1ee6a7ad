// Building an agent: the registry maps each Algorithm to the file that states what it sees
// (src/deep/agents/registry.cpp; how to add one: docs/agents-seam.md).
#pragma once

#include <memory>
#include <vector>

#include "bpql/deep/agents/agent.hpp"

namespace bpql::deep {

/// Builds the agent for `config`, initialising networks from `rng` (actor, critics, then what
/// the algorithm adds, in that order). Its networks and replay memory use config.threads
/// threads (1 or 2; above 2 means 2). Fails with InvalidArgument and a message when the
/// configuration is inconsistent (an algorithm the registry does not know, sac with a delay,
/// empty dimensions, threads below 1, ...); `*agent` is then unchanged.
Status MakeAgent(const AgentConfig& config, Rng& rng, std::unique_ptr<Agent>* agent);

/// What the algorithm of config.algorithm requires of `config`, stated once by the algorithm
/// (its Check, agent_algorithm.hpp) and checked by MakeAgent and by ValidateTrainConfig: sac
/// needs zero delay, ad-sac an auxiliary delay in 0..config.delay, every other algorithm none.
/// InvalidArgument naming the options of `bpql train` (--algo, --aux-delay) otherwise.
[[nodiscard]] Status CheckAlgorithmConfig(const AgentConfig& config);

/// Every algorithm the registry builds, in its order (ParseAlgorithm's message lists them so);
/// what a test or a table does for "every algorithm" iterates this.
std::vector<Algorithm> RegisteredAlgorithms();

}  // namespace bpql::deep
