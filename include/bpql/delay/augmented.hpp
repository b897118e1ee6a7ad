// The augmented MDP of a constant observation delay d: states X x A^d, the index order of
// the contract, the belief matrix B and the expected augmented rewards.
//
// An augmented state s̄ = (s, a_1, ..., a_d) holds the last observed state s = s_{t-d} and
// the d pending actions, a_1 the oldest. Its index is s * m^d + window, where the window
// index is sum_k a_k m^(d-k) (a_1 most significant). Under action a it moves to
// (s', a_2, ..., a_d, a) with probability P_{a_1}(s, s'); with d = 0 it is the plain MDP.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <string>
#include <vector>

#include "bpql/mdp/mdp.hpp"
#include "bpql/support/memory.hpp"
#include "bpql/support/status.hpp"

namespace bpql {

/// Dense row-major matrix: each row one augmented state (belief rows, policy rows).
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Index arithmetic of X x A^d. Cheap to copy.
class AugmentedSpace {
 public:
  AugmentedSpace() = default;

  /// Checks that j = n m^d fits a 32-bit sparse index (and 64-bit arithmetic) first.
  static Status Create(int num_states, int num_actions, int delay, AugmentedSpace* space);

  int num_states() const { return n_; }
  int num_actions() const { return m_; }
  int delay() const { return d_; }
  /// m^d: the number of action windows.
  std::int64_t num_windows() const { return windows_; }
  /// j = n m^d.
  std::int64_t size() const { return static_cast<std::int64_t>(n_) * windows_; }

  std::int64_t Index(int state, std::int64_t window) const { return state * windows_ + window; }
  int StateOf(std::int64_t index) const { return static_cast<int>(index / windows_); }
  std::int64_t WindowOf(std::int64_t index) const { return index % windows_; }
  /// The action that takes effect now in window w (a_1); with d = 0 it is `action`.
  int EffectiveAction(std::int64_t window, int action) const {
    return d_ == 0 ? action : static_cast<int>(window / lead_);
  }
  /// The window after appending `action`: (a_2, ..., a_d, action); 0 when d = 0.
  std::int64_t NextWindow(std::int64_t window, int action) const {
    return d_ == 0 ? 0 : (window % lead_) * m_ + action;
  }
  /// Pending actions (a_1..a_d) of a window.
  std::vector<int> ActionsOf(std::int64_t window) const;
  /// Window index of pending actions (a_1..a_d); sizes must be d.
  std::int64_t WindowOf(const std::vector<int>& actions) const;
  /// "(s, a1, ..., ad)" for messages.
  std::string Describe(std::int64_t index) const;

 private:
  int n_ = 0, m_ = 0, d_ = 0;
  std::int64_t windows_ = 1;  // m^d
  std::int64_t lead_ = 1;     // m^(d-1), the weight of a_1 (1 when d = 0)
};

/// The belief matrix B (j x n): row s̄ = (s, a_1..a_d) is e_s P_{a_1} ... P_{a_d}, the law of
/// the unobserved current state. Built by extending prefixes one action at a time, so the
/// cost is O(j n b) for the sparse P_a of branching b.
RowMatrix BeliefMatrix(const FiniteMdp& mdp, const AugmentedSpace& space);

/// Expected augmented rewards R̄ = B R (j x m).
RowMatrix AugmentedRewards(const FiniteMdp& mdp, const RowMatrix& belief);

/// out = P̄_a v for every action a at once is too much memory at scale, so this applies the
/// augmented transition of ONE action a to the columns of v (j x k):
///   out(s̄, :) = sum_{s'} P_{a_1}(s, s') v((s', a_2..a_d, a), :).
void ApplyAugmentedActionTransition(const FiniteMdp& mdp, const AugmentedSpace& space, int action,
                                    const RowMatrix& v, RowMatrix* out);

}  // namespace bpql
