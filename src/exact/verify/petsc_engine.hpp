// Private (bpql_petsc): the petsc engine's registry entry, registered by StartPetscRuntime.
#pragma once

#include <cstdint>
#include <functional>

#include "bpql/delay/augmented.hpp"
#include "verify/verify_engine.hpp"

namespace bpql {

/// The entry of the distributed engine (petsc_engine.cpp); its phases are collective over
/// PETSC_COMM_WORLD, so every rank must run the same request.
const VerifyEngineEntry& PetscEngineImplementation();

/// VerifyResult::split_rows of the petsc engine (petsc_runtime.cpp), on rank 0 while every
/// other rank is in ServeSplitResult: rank 0's own rows of the array, then each other rank's,
/// received in messages of at most kSplitChunkNumbers numbers.
void PetscSplitRows(const VerifyResult& result, int which,
                    const std::function<void(const double* data, std::int64_t rows)>& piece);
inline constexpr std::int64_t kSplitChunkNumbers = std::int64_t{1} << 20;  // 8 MiB a message

/// The petsc engine's layout (docs/distributed.md, "Layout"): the augmented state (s, a_1..a_d)
/// of contract index c = s m^d + sum_k a_k m^(d-k) (a_1 oldest) has the layout index
/// p = s + n sum_k a_k m^(k-1): digits (a_d, ..., a_1, s), a_d most significant, s fastest. Its
/// successors (s', a_2..a_d, a') are then p' = s' + n (p div n m) + a' j/m, so a contiguous
/// range of layout indices reads m contiguous ranges of about 1/m its length each. The two
/// maps are inverse bijections of [0, j).
std::int64_t PetscLayoutIndex(const AugmentedSpace& space, std::int64_t contract);
std::int64_t PetscContractIndex(const AugmentedSpace& space, std::int64_t layout);
/// The layout's rows [first, last) of rank `rank` of `ranks`: PETSc's default split of the j/(n m)
/// groups (n m consecutive layout indices: fixed a_2..a_d), so every range is made of whole
/// n-blocks (the ghost scatter then works per block); the contract's order at the edges keeps
/// PETSc's default split of the j rows (PetscOwnedRange).
void PetscLayoutRange(const AugmentedSpace& space, int rank, int ranks, std::int64_t* first, std::int64_t* last);
/// The ghost entries of the rows [first, last) of the layout: the n-blocks of layout indices
/// r n .. r n + n - 1 with r = g + a' m^(d-1) (g = p div n m over the rows, every a') that
/// the rows' successors fall in and that [first, last) does not hold whole, times n.
std::int64_t PetscGhostEntries(const AugmentedSpace& space, std::int64_t first, std::int64_t last);

}  // namespace bpql
