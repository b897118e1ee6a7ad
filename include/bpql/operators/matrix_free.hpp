// Matrix-free operators of the augmented MDP: B, Bᵀ, P̄_π, P̄_πᵀ and BᵀDB applied without
// forming B (j x n) or P̄_π (j x j).
//
// They use the structure of X x A^d: the belief of (s, a_1..a_d) is e_s P_{a_1} ... P_{a_d},
// so B v is a tree of suffix products P_{a_k} ... P_{a_d} v and Bᵀx a tree of prefix
// sums; the augmented transition only shifts the action window, so a row of P̄_π touches
// m contiguous entries per successor state. Each application costs O(j b) (P̄_π: O(j b m))
// and O(j) memory, with the loops over augmented states shared by the threads of the
// library's parallel runtime (bpql/support/parallel.hpp).
#pragma once

#include <Eigen/Dense>
#include <functional>
#include <vector>

#include "bpql/delay/augmented.hpp"

namespace bpql {

class AugmentedOperators {
 public:
  /// Keeps references to `mdp` and `policy` (j x m); both must outlive the object.
  /// Requires delay >= 1 (for d = 0 the explicit matrices are as small as the MDP).
  AugmentedOperators(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy);

  const AugmentedSpace& space() const { return space_; }

  /// out = B v (v: n, out: j).
  void ApplyBelief(const Eigen::VectorXd& v, Eigen::VectorXd* out) const;
  /// out = Bᵀ x (x: j, out: n).
  void ApplyBeliefTranspose(const Eigen::VectorXd& x, Eigen::VectorXd* out) const;
  /// out = P̄_π v (both j).
  void ApplyChain(const Eigen::VectorXd& v, Eigen::VectorXd* out) const;
  /// out = P̄_πᵀ x (both j).
  void ApplyChainTranspose(const Eigen::VectorXd& x, Eigen::VectorXd* out) const;
  /// BᵀDB (n x n) for weights w (j), streaming belief rows in blocks through a GEMM.
  Eigen::MatrixXd BeliefGram(const Eigen::VectorXd& weights) const;

  /// out = B V for k columns at once (V: n x k, out: j x k).
  void ApplyBelief(const Eigen::MatrixXd& v, RowMatrix* out) const;
  /// out = Bᵀ X for k columns at once (X: j x k, out: n x k).
  void ApplyBeliefTranspose(const RowMatrix& x, Eigen::MatrixXd* out) const;
  /// out = P̄_a v: the augmented transition of the single action a.
  void ApplyActionTransition(int action, const Eigen::VectorXd& v, Eigen::VectorXd* out) const;
  /// out(:, a) = P̄_a v for every action at once (out: j x m), one pass over v.
  void ApplyAllActionTransitions(const Eigen::VectorXd& v, RowMatrix* out) const;

 private:
  const FiniteMdp& mdp_;
  AugmentedSpace space_;
  const RowMatrix& policy_;
  std::vector<SparseRowMatrix> transposed_;  // P_aᵀ, so columns of P_a read as rows
  // Work buffers of the belief trees (j k doubles for k columns), grown once and reused.
  void EnsureTreeBuffers(std::size_t size) const;
  mutable std::vector<double> tree_a_, tree_b_;
  // Per-slot scratch of the chain operators (see RunChunks' slots), grown once and reused.
  void PrepareSlots(int threads) const;
  std::vector<double>& SlotBuffer(int slot, std::size_t size) const;
  mutable std::vector<std::vector<double>> slot_buffers_;
};

/// Calls visit(part, first, rows, count) for consecutive blocks of belief rows
/// b(s̄) = e_s P_{a_1} ... P_{a_d}, rows first..first+count-1 of B in index order, each block
/// within one observed state s. Blocks are generated depth-first (each prefix product once,
/// O(j n b) in all). The observed states are split into `*parts` contiguous parts (one per
/// thread, ParallelThreads(), at most n), each visited by one thread at a time, in index
/// order; `visit` must only touch its part's accumulators. Summed in part order, they give the
/// same bits on every run with the same thread count, whichever thread took which part.
using BeliefBlockVisitor = std::function<void(int part, std::int64_t first, const RowMatrix& rows, int count)>;
void ForEachBeliefBlock(const FiniteMdp& mdp, const AugmentedSpace& space, const BeliefBlockVisitor& visit,
                        int* parts = nullptr);
/// The threads the operators use: ParallelThreads() (bpql/support/parallel.hpp).
int MaxThreads();

}  // namespace bpql
