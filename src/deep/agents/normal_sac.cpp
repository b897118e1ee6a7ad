// Normal SAC: the delay ignored. The actor and the critic see the latest (delayed)
// observation y_{j-d} as if it were the current state, and each step stores the transition
// (y_{j-d}, c_j, r_{j-d}, y_{j+1-d}): the observation that arrived paired with the action just
// taken, which is not the action that produced it.
#include "agents/agent_algorithm.hpp"

namespace bpql::deep {

namespace {

class NormalSac final : public AgentAlgorithm {
 public:
  View actor_view() const override { return View::kState; }
  View critic_view() const override { return View::kState; }
  // Every step, tuple or not: what arrived, with the action just chosen.
  void Observe(const AgentStep& s, ReplayMemory* replay) const override {
    replay->Add(nullptr, s.observed_state, s.action, s.reward, s.terminated, nullptr, s.next_observed_state);
  }
};

}  // namespace

std::unique_ptr<AgentAlgorithm> MakeNormalSacAlgorithm() { return std::make_unique<NormalSac>(); }

}  // namespace bpql::deep
