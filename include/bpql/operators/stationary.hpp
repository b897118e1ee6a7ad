// The stationary distribution ρ of the augmented chain P̄_π and its class structure.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <string>
#include <vector>

#include "bpql/delay/augmented.hpp"
#include "bpql/mdp/mdp.hpp"
#include "bpql/support/status.hpp"

namespace bpql {

/// Communicating classes of a finite chain. A class is closed when no edge leaves it;
/// states outside closed classes are transient.
struct ChainClasses {
  std::vector<int> closed_class_of;        // per state: index of its closed class, or -1 if transient
  std::vector<std::int64_t> closed_class_sizes;
  std::int64_t num_transient = 0;
  std::vector<std::int64_t> transient_examples;  // up to 8 transient states, for reports
  int num_closed_classes() const { return static_cast<int>(closed_class_sizes.size()); }
};

/// Strongly connected components (Tarjan, iterative, O(nnz)) and which of them are closed.
ChainClasses AnalyzeChainClasses(const SparseRowMatrix& chain);
/// The same for P̄_π without forming it: successors are generated from the MDP's P_a and
/// the window shift (d >= 1; for d = 0 the successor law sums over actions, form P̄_π).
ChainClasses AnalyzeAugmentedChainClasses(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy);

enum class SolveMethod { kAuto, kDirect, kIterative };
const char* SolveMethodName(SolveMethod method);

struct StationaryOptions {
  SolveMethod method = SolveMethod::kAuto;
  /// kAuto factorises (UMFPACK) up to this many states and iterates beyond.
  std::int64_t direct_limit = 1000;
  /// Iterative method: stop when ||ρ_{k+1} - ρ_k||_1 <= tolerance.
  double tolerance = 1e-13;
  int max_iterations = 1000000;
};

struct StationaryResult {
  Eigen::VectorXd distribution;  // ρ, sums to 1
  ChainClasses classes;
  bool irreducible = false;      // one closed class and ρ > 0 everywhere
  SolveMethod method_used = SolveMethod::kDirect;
  int iterations = 0;
  double residual_l1 = 0.0;      // ||ρᵀ P̄ - ρᵀ||_1
};

/// Computes ρ with ρᵀ P̄ = ρᵀ, sum ρ = 1.
/// With one closed class ρ is unique (zero on transient states). With several, ρ is the
/// limit law started from the uniform distribution: each closed class's own stationary law,
/// weighted by the probability of being absorbed into it. The direct method solves each
/// class exactly with UMFPACK; the iterative one runs the lazy chain (I + P̄)/2 from uniform.
Status StationaryDistribution(const SparseRowMatrix& chain, const StationaryOptions& options,
                              StationaryResult* result);

}  // namespace bpql
