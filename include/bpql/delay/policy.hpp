// Augmented policies π̄(a | s̄): j x m row-stochastic tables in augmented index order.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "bpql/delay/augmented.hpp"
#include "bpql/support/status.hpp"

namespace bpql {

/// π̄ with every row uniform.
RowMatrix UniformPolicy(const AugmentedSpace& space);

/// π̄(·|s̄) = softmax(z(s̄) / temperature) with z iid standard normal from `seed`.
/// temperature as CheckSoftmaxTemperature takes it; large temperatures approach uniform.
RowMatrix SoftmaxPolicy(const AugmentedSpace& space, std::uint64_t seed, double temperature);
/// The temperatures SoftmaxPolicy takes: finite and >= 1e-300. The generator's normals are
/// below 9 in magnitude, so z / T stays finite there; below it the rows would be NaN.
/// InvalidArgument naming the temperature otherwise (every door checks it with this).
Status CheckSoftmaxTemperature(double temperature);
/// Rows [first, last) of SoftmaxPolicy(space, seed, temperature), equal to them bit for bit
/// (the generator is run through the rows before `first` without keeping them), for a
/// process that holds only its own augmented states (the petsc verify engine).
/// Requires 0 <= first <= last <= space.size().
RowMatrix SoftmaxPolicyRows(const AugmentedSpace& space, std::uint64_t seed, double temperature, std::int64_t first,
                            std::int64_t last);

/// The rows of SoftmaxPolicy(space, seed, temperature) that `place` keeps, and no others:
/// augmented state c's row goes to row place(c) of *rows where place(c) >= 0 (*rows sized by
/// the caller; no row kept twice). Bit for bit SoftmaxPolicy's rows; the generator runs
/// through all space.size() rows (m normal draws each), so a process can build its own rows
/// in any order, here the petsc engine's layout, holding nothing else j-sized.
void SoftmaxPolicyPlaced(const AugmentedSpace& space, std::uint64_t seed, double temperature,
                         const std::function<std::int64_t(std::int64_t)>& place, RowMatrix* rows);

/// Lifts a policy on original states (n x m) to the augmented space through the belief:
/// π̄(a|s̄) = sum_s b(s̄)[s] π(a|s).
RowMatrix LiftPolicy(const RowMatrix& belief, const RowMatrix& state_policy);

/// Checks shape j x m, finite non-negative entries and rows summing to 1 within 1e-9.
/// `source` names the policy in the message.
Status ValidatePolicy(const RowMatrix& policy, const AugmentedSpace& space, const std::string& source);

/// Entropy H(s̄) = -sum_a π̄ log π̄ per row (terms with π̄ = 0 contribute 0).
Eigen::VectorXd PolicyEntropy(const RowMatrix& policy);

/// The augmented chain P̄_π (j x j, sparse):
///   P̄_π(s̄, s̄') = sum_a π̄(a|s̄) P̄(s̄'|s̄, a).
SparseRowMatrix AugmentedChain(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy);

}  // namespace bpql
