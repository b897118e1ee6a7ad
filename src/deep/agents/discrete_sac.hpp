// Internal: SAC's losses for K discrete actions (Christodoulou 2019; the paper's Appendix F.3):
// the actor outputs the logits of a softmax policy, each critic outputs the K action values of
// its state, actions are one-hot K-vectors (in augmented states too), and the expectations over
// actions in the soft target, the actor loss and the entropy are computed exactly.
#pragma once

#include <memory>

#include "bpql/deep/nn/mlp.hpp"

namespace bpql::deep {

class SacLosses;  // sac_core.hpp

/// The discrete SacLosses.
std::unique_ptr<SacLosses> MakeDiscreteSacLosses();

/// Column-wise softmax `p` and log-softmax `log_p` of `logits` (K x B), stable for large logits.
void Softmax(const Matrix& logits, Matrix* p, Matrix* log_p);

/// The index of the largest of v[0..n) (the first of equal ones): a discrete actor's greedy action.
int ArgMax(const float* v, int n);

}  // namespace bpql::deep
