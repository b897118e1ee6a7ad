// Augmented SAC: SAC on the augmented MDP, the actor and the critic both on the augmented
// state (equations (26)-(27)); trained on the buffer's tuples (s̄_m, c_m, r_m, s̄_{m+1}), with
// the target y = r_m + gamma (min_i Q_i^tar(s̄_{m+1}, c') - alpha log pi(c' | s̄_{m+1})).
#include "agents/agent_algorithm.hpp"

namespace bpql::deep {

namespace {

class AugmentedSac final : public AgentAlgorithm {
 public:
  View actor_view() const override { return View::kAugmented; }
  View critic_view() const override { return View::kAugmented; }
};

}  // namespace

std::unique_ptr<AgentAlgorithm> MakeAugmentedSacAlgorithm() { return std::make_unique<AugmentedSac>(); }

}  // namespace bpql::deep
