// Internal: the discrete-action SAC agent behind MakeAgent (config.discrete).
#pragma once

#include <memory>

#include "bpql/deep/agents/agent.hpp"

namespace bpql::deep {

/// Builds the discrete agent; `config` is already validated by MakeAgent.
std::unique_ptr<Agent> MakeDiscreteSacAgent(const AgentConfig& config, Rng& rng);

}  // namespace bpql::deep
