// Internal: the checkpoint files every agent writes (Agent::Save) and reads back
// (Agent::Load): one parameter file per network and optimizer.bin with the Adam states, in
// order, followed by log α.
#pragma once

#include <string>

#include "bpql/deep/nn/mlp.hpp"

namespace bpql::deep {

/// The parts of an actor-critic agent that a checkpoint holds; `model` and `adam_model` are
/// null unless the agent is Delayed-SAC. The file names and their order are fixed in one
/// place (agent_state.cpp), so every agent writes the same layout.
struct AgentParts {
  Mlp *actor, *q1, *q2, *q1_target, *q2_target, *model;
  Adam *adam_actor, *adam_q1, *adam_q2, *adam_alpha, *adam_model;
  Vector* log_alpha;
};

/// Writes each network to dir/NAME.bin and the Adam states and log α to dir/optimizer.bin,
/// each file atomically with a checksum trailer. Only reads the parts. A non-finite
/// parameter, moment or log α is refused (NonFinite naming the file) before that file is
/// written, so a diverged agent never replaces a good checkpoint file.
Status SaveAgentState(const std::string& dir, const AgentParts& parts);

/// Reads what SaveAgentState wrote. A damaged or truncated file, a non-finite value, or a
/// network whose layer sizes differ from the agent's is refused (InvalidArgument naming the
/// file); everything is read aside first, so on failure the agent is unchanged.
Status LoadAgentState(const std::string& dir, const AgentParts& parts);

}  // namespace bpql::deep
