// The small agent configuration the agent tests share: 32-unit networks, batch 64, a
// 5000-entry replay memory, learning rate 1e-3 (fast enough to learn a one-step task).
#pragma once

#include <vector>

#include "bpql/deep/agents/agent.hpp"
#include "bpql/deep/agents/registry.hpp"

namespace bpql::deep::testing {

inline AgentConfig SmallConfig(Algorithm algorithm, int obs_dim, int act_dim, int delay) {
  AgentConfig c;
  c.algorithm = algorithm;
  c.obs_dim = obs_dim;
  c.act_dim = act_dim;
  c.delay = delay;
  c.hidden = {32, 32};
  c.model_hidden = {32, 32};
  c.batch_size = 64;
  c.replay_capacity = 5000;
  c.lr = 1e-3f;
  return c;
}

// Every algorithm of the registry that takes a delay: all but sac, the undelayed reference.
inline std::vector<Algorithm> DelayedAlgorithms() {
  std::vector<Algorithm> delayed;
  for (Algorithm a : RegisteredAlgorithms())
    if (a != Algorithm::kSac) delayed.push_back(a);
  return delayed;
}

}  // namespace bpql::deep::testing
