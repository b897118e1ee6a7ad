// Internal: the checkpoint files every agent writes (Agent::Save) and reads back
// (Agent::Load): one parameter file per network and optimizer.bin with the Adam states, in
// order, followed by log α.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "bpql/deep/mlp.hpp"

namespace bpql::deep {

/// Writes each network to dir/NAME and the Adam states and log α to dir/optimizer.bin.
Status SaveAgentState(const std::string& dir, const std::vector<std::pair<std::string, const Mlp*>>& networks,
                      const std::vector<const Adam*>& optimizers, const Vector& log_alpha);

/// Reads what SaveAgentState wrote for the same lists; a network whose layer sizes differ
/// from the agent's is refused (InvalidArgument naming the file), and nothing is replaced.
Status LoadAgentState(const std::string& dir, const std::vector<std::pair<std::string, Mlp*>>& networks,
                      const std::vector<Adam*>& optimizers, Vector* log_alpha);

}  // namespace bpql::deep
