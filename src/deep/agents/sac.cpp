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
      return Status::InvalidArgument(
          "--algo sac is the undelayed reference: it needs zero delay (--obs-delay 0, or --obs-delay-dist probs:1, "
          "and --action-delay 0; normal-sac is SAC on a delayed task)");
    return AgentAlgorithm::Check(config);
  }
};

}  // namespace

std::unique_ptr<AgentAlgorithm> MakeSacAlgorithm() { return std::make_unique<Sac>(); }

}  // namespace bpql::deep
