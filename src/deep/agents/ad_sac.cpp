// AD-SAC (Wu et al., ICML 2024, "Boosting Long-Delayed Reinforcement Learning with Auxiliary
// Short-Delayed Task"), as this toolkit derives it (docs/ad-sac.md; the exact side is
// docs/aux-delay.md). With the total delay d and the auxiliary delay n = aux_delay, 0 <= n <= d:
//
//   s̄_m = (y_{m-d}, c_{m-d}, ..., c_{m-1})   the d-delayed augmented state: the actor's input
//   ȳ_m = (y_{m-n}, c_{m-n}, ..., c_{m-1})   the n-delayed augmented state: the critic's input,
//                                            formed in hindsight from the tuple's buffer
//
// One policy pi(. | s̄) acts and is evaluated; the twin critics Q_i(ȳ, c) learn its soft values
// on the auxiliary state, with the target (the sampled n-critic of docs/aux-delay.md, section 4)
//
//   y = r_m + gamma (1 - done) (min_i Q_i^tar(ȳ_{m+1}, c') - alpha log pi(c' | s̄_{m+1})),
//       c' ~ pi(. | s̄_{m+1}),
//
// the critic loss 0.5 sum_i (Q_i(ȳ_m, c_m) - y)^2, and the actor loss (the long-delay value
// bootstrapped from the short one: ȳ_m is a draw of the belief of ȳ given s̄_m, so its mean is
// the improvement against (B_n Q)(s̄_m, c) = E[Q(ȳ_m, c) | s̄_m])
//
//   L_pi = E_{c ~ pi(. | s̄_m)} [alpha log pi(c | s̄_m) - min_i Q_i(ȳ_m, c)],
//
// with the temperature tuned as in SAC. n = 0 makes ȳ_m = y_m: BPQL's equations (24)-(25),
// operation for operation; n = d makes ȳ_m = s̄_m: Augmented SAC's (26)-(27). The discrete
// variant takes the expectations over the K actions exactly (discrete_sac.cpp). AD-RL's own
// code also trains an auxiliary actor on ȳ; this one does not (docs/ad-sac.md, deviations).
#include <vector>

#include "agents/agent_algorithm.hpp"

namespace bpql::deep {

namespace {

class AdSac final : public AgentAlgorithm {
 public:
  View actor_view() const override { return View::kAugmented; }
  View critic_view() const override { return View::kAuxAugmented; }

  Status Check(const AgentConfig& c) const override {
    if (c.aux_delay < 0) return Status::InvalidArgument("--aux-delay: " + std::to_string(c.aux_delay) + " is not >= 0");
    if (c.aux_delay > c.delay)
      return Status::InvalidArgument("--aux-delay: " + std::to_string(c.aux_delay) + " is more than the total delay " +
                                     std::to_string(c.delay) +
                                     " (--obs-delay + --action-delay); 0 <= n <= the total delay");
    return Status::Ok();
  }

  // Observe's two n-delayed augmented states (Init).
  AddedMemory Added(const AgentConfig& c) const override {
    AddedMemory added;
    added.floats = 2 * static_cast<std::uint64_t>(ViewDim(View::kAuxAugmented, c));
    return added;
  }

  void Init(const AgentConfig& c, Rng&) override {
    n_ = c.aux_delay;
    d_ = c.delay;
    aux_.assign(static_cast<std::size_t>(ViewDim(View::kAuxAugmented, c)), 0.0f);
    next_aux_.assign(aux_.size(), 0.0f);
  }

  // The tuple's augmented states in the actor slot and its n-delayed augmented states, built
  // from the buffer that formed it, in the critic slot. A hand-made tuple (no buffer) carries
  // them only at n = 0 (y_m, y_{m+1}) and n = d (s̄_m, s̄_{m+1}); at 0 < n < d it is not stored.
  void Observe(const AgentStep& step, ReplayMemory* replay) const override {
    const ExpandedTransition* t = step.tuple;
    if (t == nullptr) return;
    const float *aux = aux_.data(), *next_aux = next_aux_.data();
    if (t->buffer != nullptr) {
      t->buffer->BuildTupleDelayedStates(n_, aux_.data(), next_aux_.data());
    } else if (n_ == 0) {
      aux = t->state;
      next_aux = t->next_state;
    } else if (n_ == d_) {
      aux = t->augmented_state;
      next_aux = t->next_augmented_state;
    } else {
      return;
    }
    replay->Add(t->augmented_state, aux, t->action, t->reward, t->terminated, t->next_augmented_state, next_aux);
  }

 private:
  int n_ = 0, d_ = 0;
  // Observe's scratch (sized once in Init; Observe is const for the seam, the scratch is not state).
  mutable std::vector<float> aux_, next_aux_;
};

}  // namespace

std::unique_ptr<AgentAlgorithm> MakeAdSacAlgorithm() { return std::make_unique<AdSac>(); }

}  // namespace bpql::deep
