// The replay memory of an agent: a preallocated ring of transitions, sampled in minibatches.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "bpql/support/random.hpp"
#include "bpql/support/status.hpp"

namespace bpql::deep {

/// Preallocated replay memory of transitions (ring; the oldest entries are overwritten).
/// Each entry holds an actor state, a critic state (either may have dimension 0 when an agent
/// does not need it), the action, reward, terminal flag and the next actor/critic states.
class ReplayMemory {
 public:
  ReplayMemory(int actor_state_dim, int critic_state_dim, int act_dim, long capacity);
  long size() const { return size_; }
  long capacity() const { return capacity_; }
  /// Threads of Sample's copies, 1 (default) or 2 (see bpql/deep/nn/parallel.hpp); the drawn
  /// entries are the same on any count.
  void set_threads(int threads) { threads_ = threads >= 2 ? 2 : 1; }
  int threads() const { return threads_; }

  /// Copies one transition in (pointers to the dimensions given at construction; those of
  /// dimension 0 may be null).
  void Add(const float* actor_state, const float* critic_state, const float* action, float reward,
           bool terminated, const float* next_actor_state, const float* next_critic_state);

  /// A minibatch: one column per sample.
  struct Batch {
    Eigen::MatrixXf actor_state, critic_state, action, next_actor_state, next_critic_state;
    Eigen::RowVectorXf reward, not_terminated;
    std::vector<long> drawn;  // the entries the last Sample drew, in column order
  };
  /// Sizes `batch` for `n` samples (allocates; once).
  void MakeBatch(int n, Batch* batch) const;
  /// Fills `batch` (made by MakeBatch) with uniformly drawn entries, with replacement.
  /// Precondition: size() > 0.
  void Sample(Rng& rng, Batch* batch) const;

  /// Writes the stored entries (binary, "BPQLRPL1", with a checksum trailer, atomically) so
  /// that Load restores the memory exactly. The message of a failure names `path`.
  Status Save(const std::string& path) const;
  /// Reads what Save wrote for a memory of the same dimensions and capacity. A damaged,
  /// truncated or mismatched file, or one with a non-finite entry, is refused (InvalidArgument
  /// naming `path`) and leaves the memory empty.
  Status Load(const std::string& path);

 private:
  int actor_dim_, critic_dim_, act_dim_;
  long capacity_, size_ = 0, next_ = 0;
  int threads_ = 1;
  Eigen::MatrixXf actor_, critic_, action_, next_actor_, next_critic_;
  Eigen::RowVectorXf reward_, not_terminated_;
};

}  // namespace bpql::deep
