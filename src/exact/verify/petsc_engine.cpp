// The petsc engine of `bpql verify` (docs/distributed.md): the matrix-free engine's algorithm
// with the augmented states split across MPI ranks.
//
//  * Layout: the augmented states in the layout order (PetscLayoutIndex: digits a_d, ..., a_1,
//    s, the newest action most significant, s fastest) split into contiguous ranges of whole
//    groups of n m (PetscLayoutRange; the contract's order at the edges keeps PETSc's default
//    split, PetscOwnedRange); the
//    MDP, the n x n matrices and the n-vectors are replicated. Each rank builds only its own
//    rows: belief rows, P_{a_1} M per group g = p div n m (its digits a_2..a_d) with the
//    group products M = P_{a_2}..P_{a_d} kept along one path of the tree (ForEachGroupProduct),
//    its rows of R̄, H, R̄soft, V̄, Q̄.
//  * P̄_π and P̄_πᵀ are one MATSHELL (MatMult, MatMultTranspose). Row (s, a_1, g) of P̄_π reads
//    the entries s' + n g + a' j/m (each s' with P_{a_1}(s, s') > 0, every a'): for a range of
//    the layout, m ranges of about 1/m its length, partly local. The n-blocks not held whole
//    come in one VecScatter into a local ghost array; the transpose adds into the local rows
//    and the ghost array and scatters the ghost array back in reverse (ADD_VALUES).
//  * The edges are in the contract's order: the policy rows the CLI builds (a contract range)
//    and the results (ρ, the weights, V̄, Q̄) are permuted by one VecScatter each (PermuteRows,
//    this rank's rows only), so the document, --petsc-out and the report see the contract's
//    rows lo..hi - 1 on each rank.
//  * B v and Bᵀx: local rows times v; Bᵀx is a local sum then one MPI_Allreduce of n (or n x k)
//    numbers. The Gram blocks G_a = BᵀD_aB reduce with one MPI_Allreduce of m n² numbers.
//  * The stationary law, V̄ and the projected beta Q are KSP solves on shell operators
//    (BiCGSTAB, BiCGSTAB, GMRES unless -ksp_type says otherwise; KSPSetFromOptions).
//  * The W-norm modulus is the matrix-free engine's power method (same start vector), or with
//    PetscModulus::kSlepc the largest singular value of C = D^½ Π_W γP̄_π D^+½ by a SLEPc SVD
//    on a shell of C and Cᵀ (SlepcModulus, petsc_slepc.cpp), from the same start vector.
//  * --petsc-operators assembled (AssembleOperators): P̄_π (j x j) and B (j x n) built once as
//    MPIAIJ matrices in the layout, exactly preallocated, and used by MatMult /
//    MatMultTranspose wherever the shell passes above are (Chain, ChainTranspose, the Belief
//    products); P̄_a for all a (Q̄, the projected beta Q) and the belief rows of the Gram blocks
//    and the sampled critic stay the shell's passes.
//  * The chain's classes: with every action probability positive (all-reduced), those of the
//    n-state union graph lifted to windows (every rank alike, O(n) memory); otherwise, given
//    the whole policy, AnalyzeAugmentedChainClasses on every rank (replicated); with the
//    policy's rows alone and a zero in them: refused.
//  * Results: split (the CLI: VerifyRequest::split_results) each rank keeps its rows of ρ, the
//    weights, V̄ and Q̄ and serves them to rank 0 while it writes the document
//    (petsc_runtime.hpp); gathered (library callers) ρ and the weights on every rank, V̄
//    and Q̄ on rank 0.
//  * Files: the class (petsc_engine_class.hpp); its layout, scatter, permutation and gathers
//    (petsc_layout.cpp); the shell products and KSP (petsc_shell_operators.cpp); the assembled
//    operators (petsc_assembled.cpp); the phases (petsc_phases.cpp) and the contraction
//    (petsc_modulus.cpp); here, the memory estimate and the registry entry.
#include <petscksp.h>

#include <fmt/format.h>

#include <algorithm>
#include <cstdint>
#include <memory>

#include "bpql/verify/petsc_runtime.hpp"
#include "verify/petsc_engine.hpp"
#include "verify/petsc_engine_class.hpp"
#include "verify/petsc_slepc.hpp"

namespace bpql {

namespace {

using petsc_engine_detail::PetscEngine;

Status TakesPositiveDelay(int delay) {
  return delay >= 1 ? Status::Ok() : Status::InvalidArgument("--engine petsc: needs --delay >= 1");
}

// Per rank, as the CLI runs the engine (split results, the policy's rows built on each rank):
// its share of the states (the largest layout range: ceil(j/(n m)/K) groups of n m) at the
// local bytes per state, its
// ghost entries (counted exactly for every rank's range, the largest taken: alike on every
// rank) and the dense work; with --petsc-operators assembled, the two matrices on top; with
// --petsc-modulus slepc, SLEPc's bases at the contraction's peak. The policy is counted once,
// in the layout, as the engine holds it (the CLI's generated policy: SetGeneratedPolicy); a
// library caller that hands the whole policy or its rows, or gathers the results, holds those
// arrays itself on top.
MemoryEstimate EstimatePetsc(int max_branching, const AugmentedSpace& space, const VerifyOptions& options) {
  const double j = static_cast<double>(space.size());
  const double m = space.num_actions(), n = space.num_states(), d = space.delay();
  const int ranks = std::max(1, PetscRanks());
  std::int64_t largest = 0, ghost_entries = 0;
  for (int rank = 0; rank < ranks; ++rank) {
    std::int64_t first = 0, last = 0;
    PetscLayoutRange(space, rank, ranks, &first, &last);
    largest = std::max(largest, last - first);
    ghost_entries = std::max(ghost_entries, PetscGhostEntries(space, first, last));
  }
  const double local = static_cast<double>(largest);
  // Local rows, at the largest of three peaks: the V̄ solve (π̄ in the layout, m; ρ, w, H,
  // R̄soft, V̄ and BiCGSTAB's seven work vectors; R̄ is built again afterwards, not held), the
  // residuals (π̄, Q̄ and two j x m work arrays; ρ, w, H, V̄ and two products) and the results'
  // permutation into the contract's order at the end (Q̄ and its permuted copy; ρ, w, V̄, the
  // two block indices per row and PETSc's buffers).
  double per_local = 8.0 * std::max({m + 12.0, 4.0 * m + 6.0, 2.0 * m + 7.0});
  // --petsc-modulus slepc: at the contraction π̄, ρ, w, H, V̄ and Q̄ are alive (2m + 4)
  // beside SLEPc's two bases of ncv + 1 columns (cross: the EPS's on CᵀC and the SVD's right
  // vectors) and ten more vectors (SLEPc's work and cross's, the start, D^½ and D^+½, the two
  // products' work, B's result and its copy).
  if (options.petsc_modulus == PetscModulus::kSlepc)
    per_local = std::max(per_local, 8.0 * (2.0 * m + 4.0 + 2.0 * (SlepcBasisColumns() + 1.0) + 10.0));
  // The ghost array (8 bytes an entry) and PETSc's scatter indices and pack buffers for it
  // (~16 bytes an entry).
  const double ghost = static_cast<double>(ghost_entries) * 24.0;
  // The belief trees' levels along one path (d n x n) and the n x n work.
  const double dense_nn = DenseWorkBytes(space, 2.0 * m) + 8.0 * n * m * (m + 2.0) + 8.0 * (d + 1.0) * n * n;
  // --petsc-operators assembled: P̄_π and B as PETSc's AIJ with 64-bit indices, alive from the
  // set-up to the last residual (so at the first two peaks; freed before the permutation):
  // 16 bytes a nonzero (the value and its column index), at most b m a row of P̄_π (b the
  // largest branching; exactly for a Garnet) and n a row of B; 64 bytes a row of each (row
  // pointers, row lengths, allocated lengths and inode sizes, in the diagonal and the
  // off-diagonal part) and 16 for B's j-vector and a column's copy; and per off-rank column
  // (at most the ghost entries, and n of B) PETSc's ghost vector, column map and scatter
  // (~32 bytes).
  double assembled = 0.0, assembled_per_row = 0.0;
  const double b = std::max(1, max_branching);
  if (options.petsc_operators == PetscOperators::kAssembled) {
    assembled_per_row = 16.0 * (b * m + n) + 2.0 * 64.0 + 16.0;
    assembled = local * assembled_per_row + 32.0 * (static_cast<double>(ghost_entries) + n);
  }
  const double total = local * per_local + ghost + dense_nn + assembled;
  MemoryEstimate e;
  e.bytes = SaturatedBytes(total);
  e.breakdown = fmt::format(
      "petsc, per rank of {}: {:.0f} of j = {} augmented states at {:.0f} bytes each, ghost entries {} ({:.4f} j) "
      "{}, dense n x n work {}",
      ranks, local, space.size(), per_local, ghost_entries, static_cast<double>(ghost_entries) / j,
      FormatBytes(SaturatedBytes(ghost)), FormatBytes(SaturatedBytes(dense_nn)));
  if (assembled > 0.0)
    e.breakdown += fmt::format(
        ", assembled operators {} (MPIAIJ: P-bar {:.0f} and B {:.0f} nonzeros at 16 bytes, {:.0f} bytes a row)",
        FormatBytes(SaturatedBytes(assembled)), local * b * m, local * n, assembled_per_row);
  return e;
}

std::unique_ptr<VerifyEnginePhases> CreatePetsc(const VerifyRequest& request) {
  return std::make_unique<PetscEngine>(request);
}

}  // namespace

const VerifyEngineEntry& PetscEngineImplementation() {
  static const VerifyEngineEntry entry{VerifyEngine::kPetsc, "petsc", &TakesPositiveDelay, &EstimatePetsc,
                                       &CreatePetsc};
  return entry;
}

}  // namespace bpql
