// The auxiliary-delay belief: the law of the n-delayed augmented state ȳ = (s_{t-n},
// a_{t-n}..a_{t-1}) given the d-delayed one s̄ = (s_{t-d}, a_{t-d}..a_{t-1}), 0 <= n <= d
// (docs/aux-delay.md, section 1).
//
// ȳ lives on the augmented space of delay n (same index order as the contract). Its actions
// are the last n pending actions of s̄, and its state is s_{t-d} rolled forward by the d - n
// oldest pending actions, so
//   B_n(s̄, ȳ) = 1{ȳ's window = (a_{d-n+1}..a_d)} (e_x P_{a_1} ... P_{a_{d-n}})[y].
// B_0 is the belief matrix B (as a sparse matrix), B_d the identity; B = B_n B^(n).
#pragma once

#include "bpql/delay/augmented.hpp"
#include "bpql/mdp/mdp.hpp"
#include "bpql/support/memory.hpp"
#include "bpql/support/status.hpp"

namespace bpql {

/// Memory of AuxBeliefMatrix for the d-space `space` at auxiliary delay `aux_delay`: the sparse
/// B_n (at most min(n, b^(d-n)) entries a row, 12 bytes each plus the row pointers) and the dense
/// rollout table of delay d - n it is built from. Saturates instead of wrapping.
MemoryEstimate EstimateAuxBeliefMemory(const AugmentedSpace& space, int aux_delay, int max_branching);

/// Forms the augmented space of delay `aux_delay` (`aux_space`) and B_n (j x j_n, sparse
/// row-major, rows summing to 1 within rounding). InvalidArgument (named "--aux-delay") unless
/// 0 <= aux_delay <= space.delay(). Exact zeros of the rollout are not stored. The caller checks
/// memory first (EstimateAuxBeliefMemory).
Status AuxBeliefMatrix(const FiniteMdp& mdp, const AugmentedSpace& space, int aux_delay, AugmentedSpace* aux_space,
                       SparseRowMatrix* aux_belief);

/// The augmented action transition of one action a as a sparse j x j matrix on `space`:
/// (s, a_1..a_d) -> (s', a_2..a_d, a) with probability P_{a_1}(s, s') (P_a(s, s') when d = 0).
/// Used on the n-delayed space, where P̄_a B_n = B_n P̄^(n)_a.
SparseRowMatrix AugmentedActionMatrix(const FiniteMdp& mdp, const AugmentedSpace& space, int action);

}  // namespace bpql
