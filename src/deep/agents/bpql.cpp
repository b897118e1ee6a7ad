// BPQL, the paper's Algorithm 1: the actor acts on the augmented state s̄_j, and the beta
// critic Q_beta(y, c) sees only the original state. Trained on the expanded tuples
// (s̄_m, y_m, c_m, r_m, s̄_{m+1}, y_{m+1}) of the temporary buffer, with the target of
// equation (24), y = r_m + gamma (min_i Q_beta,i^tar(y_{m+1}, c') - alpha log pi(c' | s̄_{m+1})),
// c' ~ pi(. | s̄_{m+1}), and the actor loss of equation (25) on (s̄_m, y_m).
#include "agents/agent_algorithm.hpp"

namespace bpql::deep {

namespace {

class Bpql final : public AgentAlgorithm {
 public:
  View actor_view() const override { return View::kAugmented; }
  View critic_view() const override { return View::kState; }
};

}  // namespace

std::unique_ptr<AgentAlgorithm> MakeBpqlAlgorithm() { return std::make_unique<Bpql>(); }

}  // namespace bpql::deep
