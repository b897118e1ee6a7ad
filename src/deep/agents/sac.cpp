// SAC: the undelayed reference. The actor and the critic see the true state y, trained on the
// true transitions (y_m, c_m, r_m, y_{m+1}); it needs a zero delay (with one, normal-sac is the
// same agent acting on stale observations).
#include "agents/agent_algorithm.hpp"

namespace bpql::deep {

namespace {

class Sac final : public AgentAlgorithm {
 public:
  View actor_view() const override { return View::kState; }
  View critic_view() const override { return View::kState; }
  Status Check(const AgentConfig& config) const override {
    if (config.delay != 0)
      return Status::InvalidArgument("sac is the undelayed reference: it needs zero delay (use normal-sac)");
    return Status::Ok();
  }
};

}  // namespace

std::unique_ptr<AgentAlgorithm> MakeSacAlgorithm() { return std::make_unique<Sac>(); }

}  // namespace bpql::deep
