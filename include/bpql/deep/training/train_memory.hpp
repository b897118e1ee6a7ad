// What a training request will allocate, worked out from its settings and the task's
// dimensions before anything is allocated, so that `bpql train` refuses a request that cannot
// fit (or whose sizes would overflow an int index) with a message instead of dying in
// std::bad_alloc, a wrapped size or a machine that swaps for hours.
//
// The counts follow the allocation sites one by one (agent.cpp, discrete_agent.cpp, mlp.cpp,
// policy.cpp, gemm.cpp, delay.cpp, trainer.cpp); tests/deep/training/train_memory_test.cpp compares
// them with the bytes an agent really holds. All arithmetic is 64-bit and saturating: a count
// that passes 2^64 is flagged, never wrapped.
#pragma once

#include <cstdint>

#include "bpql/delay/augmented.hpp"
#include "bpql/deep/training/trainer.hpp"
#include "bpql/support/status.hpp"

namespace bpql::deep {

/// The task's dimensions, which the memory depends on besides the settings.
struct TrainShape {
  int obs_dim = 0;         // observation values
  int act_width = 0;       // the agent's action vector: components, or K (one-hot) when discrete
  int env_action_dim = 0;  // the environment's action values (1, the index, when discrete)
  bool discrete = false;
};

/// The estimate in parts (bytes).
struct TrainMemory {
  std::uint64_t networks = 0;     // parameters of every network (targets and delayed-sac's model
                                  // included), their gradients and Adam moments
  std::uint64_t activations = 0;  // minibatch activations and deltas of every pass, update scratch
  std::uint64_t scratch = 0;      // per-thread scratch, taken on first use and kept: sampling
                                  // (policy.cpp) and matrix-product workspaces (gemm.cpp, Eigen's)
  std::uint64_t replay = 0;       // the replay memory (capacity x one transition) and one minibatch
  std::uint64_t delay = 0;        // delay wrappers, temporary buffers and episode starters of the
                                  // training and the evaluation environment
  bool overflow = false;          // some count passed 2^64 (the parts then hold 2^64 - 1)
  /// Sum of the parts (saturating).
  std::uint64_t total() const;
  /// The total with a breakdown of the parts, for MemoryEstimate::Check.
  MemoryEstimate ToEstimate() const;
};

/// Checks that no size of `config` on a task of `shape` overflows an int index of the code
/// that will use it (network shapes through Mlp::CheckSizes, the augmented state and delay
/// buffers, batch x layer width) and fills `memory`. InvalidArgument naming the option
/// (--hidden, --model-hidden, --batch, --obs-delay/--action-delay) when a size does not fit.
/// Expects the scalar settings to be valid already (ValidateTrainConfig checks them first).
[[nodiscard]] Status EstimateTrainMemory(const TrainConfig& config, const TrainShape& shape, TrainMemory* memory);

}  // namespace bpql::deep
