#include "agents/agent_algorithm.hpp"

namespace bpql::deep {

int ViewDim(View view, const AgentConfig& config) {
  switch (view) {
    case View::kAugmented: return config.obs_dim + config.delay * config.act_dim;
    case View::kAuxAugmented: return config.obs_dim + config.aux_delay * config.act_dim;
    case View::kState: break;
  }
  return config.obs_dim;
}

Status AgentAlgorithm::Check(const AgentConfig& config) const {
  if (config.aux_delay != 0)
    return Status::InvalidArgument("--aux-delay: " + std::to_string(config.aux_delay) +
                                   " is given, but only --algo ad-sac has an auxiliary delay (--algo is " +
                                   AlgorithmName(config.algorithm) + ")");
  return Status::Ok();
}

void AgentAlgorithm::Init(const AgentConfig&, Rng&) {}

AgentAlgorithm::Slots AgentAlgorithm::ReplayDims(const AgentConfig& config) const {
  const bool augmented = actor_view() == View::kAugmented || critic_view() == View::kAugmented;
  const bool state = actor_view() == View::kState || critic_view() == View::kState;
  const bool aux = actor_view() == View::kAuxAugmented || critic_view() == View::kAuxAugmented;
  return {augmented ? ViewDim(View::kAugmented, config) : 0,
          aux ? ViewDim(View::kAuxAugmented, config) : state ? ViewDim(View::kState, config) : 0};
}

void AgentAlgorithm::Observe(const AgentStep& step, ReplayMemory* replay) const {
  const ExpandedTransition* t = step.tuple;
  if (t == nullptr) return;
  const bool augmented = actor_view() == View::kAugmented || critic_view() == View::kAugmented;
  const bool state = actor_view() == View::kState || critic_view() == View::kState;
  replay->Add(augmented ? t->augmented_state : nullptr, state ? t->state : nullptr, t->action, t->reward,
              t->terminated, augmented ? t->next_augmented_state : nullptr, state ? t->next_state : nullptr);
}

void AgentAlgorithm::ActorInput(const TemporaryBuffer& buffer, Matrix* input) {
  const bool augmented = actor_view() == View::kAugmented;
  const float* source = augmented ? buffer.augmented_state() : buffer.latest_state();
  input->col(0) = Eigen::Map<const Vector>(source, input->rows());
}

bool AgentAlgorithm::Act(const TemporaryBuffer&, bool, Rng&, float*) { return false; }

float AgentAlgorithm::Learn(const ReplayMemory::Batch&, const SacNetworks&) { return 0.0f; }

Mlp* AgentAlgorithm::model() { return nullptr; }

Adam* AgentAlgorithm::model_adam() { return nullptr; }

double AgentAlgorithm::LearnMacsPerSample() const { return 0.0; }

AgentAlgorithm::AddedMemory AgentAlgorithm::Added(const AgentConfig&) const { return {}; }

}  // namespace bpql::deep
