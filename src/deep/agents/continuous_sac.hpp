// Internal: SAC's losses for continuous actions: a tanh-squashed Gaussian actor (policy.hpp)
// whose output is the mean and log standard deviation of each action component, critics of
// (state, action) with one output, and the soft target, the actor loss and the entropy
// estimated from one reparameterised sample per state.
#pragma once

#include <memory>

namespace bpql::deep {

class SacLosses;  // sac_core.hpp

/// The continuous SacLosses.
std::unique_ptr<SacLosses> MakeContinuousSacLosses();

}  // namespace bpql::deep
