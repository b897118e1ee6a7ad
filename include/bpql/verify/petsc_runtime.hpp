// The PETSc/MPI runtime of the distributed verify engine (`bpql verify --engine petsc`). Part of
// the library bpql_petsc, which the CLI and its tests link when the build has BPQL_PETSC; it is
// not installed (bpql_exact and the installed package stay free of MPI).
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "bpql/support/status.hpp"

namespace bpql {

/// Starts PETSc (and MPI through it) once per process, and SLEPc beside it in a build with
/// SLEPc (SlepcInitialize, which starts PETSc too when nobody has), and registers the petsc
/// engine (VerifyEngine::kPetsc) with the verify registry. PETSc reads its options, as PETSc
/// users expect, from the environment variable PETSC_OPTIONS (and ~/.petscrc, ./.petscrc): the
/// bpql command line itself takes only bpql's options. A second call does nothing. IoError
/// when PETSc or SLEPc cannot start.
[[nodiscard]] Status StartPetscRuntime();
/// Unregisters the engine and finalizes what StartPetscRuntime started (SLEPc, and PETSc if it
/// started it; PETSc prints -log_view's summary then when asked); collective over every rank.
/// Does nothing otherwise.
void StopPetscRuntime();
/// Whether this build's petsc engine has SLEPc (PetscModulus::kSlepc, `--petsc-modulus
/// slepc`); without it that option is refused with kNoSlepcMessage.
bool PetscEngineHasSlepc();
inline constexpr const char* kNoSlepcMessage =
    "--petsc-modulus slepc: this build has no SLEPc (pkg-config found no SLEPc64 when it was configured; Debian: "
    "libslepc64-real-dev)";
/// Collective, before the first collective call of a request: every rank's outcome of its own
/// checks (`local`) and a digest of what it was asked (`digest`: its command line and its MDP)
/// become one status on every rank. Ok when every rank is ok and every digest is rank 0's;
/// otherwise the same failure on every rank: the message of the lowest rank that failed
/// ("rank R: " before it where R is not 0) with its code, or InvalidArgument saying that the
/// ranks were given different requests. So one rank that cannot read a file, or was given
/// another --delay, makes every rank stop at once instead of waiting for it. Returns `local`
/// when the runtime is not started.
[[nodiscard]] Status AgreeAcrossRanks(const Status& local, std::uint64_t digest);

/// This process's rank in PETSC_COMM_WORLD and the number of ranks (0 and 1 when not started).
int PetscRank();
int PetscRanks();
/// The rows [first, last) of `size` that this rank owns in PETSc's default split
/// (PetscSplitOwnership): the contract-ordered rows of the augmented states at the petsc
/// engine's edges (the policy rows it is given, the split results it returns; inside it the
/// same split of its own layout order); [0, size) when the runtime is not started.
void PetscOwnedRange(std::int64_t size, std::int64_t* first, std::int64_t* last);

struct VerifyResult;
/// On every rank but 0, after RunVerify with split results (VerifyRequest::split_results):
/// sends this rank's rows of the document's j-sized arrays to rank 0 as it asks for them
/// while it writes the document (VerifyResult::split_rows: messages of at most 8 MiB), until
/// rank 0 calls EndSplitResult. Returns Ok when rank 0's outcome was Ok, else a Status with
/// rank 0's code (and the message "reported by rank 0"), so every rank exits alike.
[[nodiscard]] Status ServeSplitResult(const VerifyResult& result);
/// On rank 0, once, after RunVerify with split results succeeded: tells every other rank that
/// the outputs are done (or failed), with the command's outcome.
void EndSplitResult(const Status& outcome);

/// `--petsc-out DIR`, collective, after RunVerify with split results: writes the j-sized
/// arrays as PETSc binary vectors (VecView on a PetscViewerBinaryOpen'd file, without the
/// .info file; PETSc's 64-bit-index layout) into the existing directory `dir`, each under a
/// temporary name, listed in *files as (temporary, final) pairs: stationary.petsc (ρ, j
/// entries), weights.petsc (j), augmented_values.petsc (V̄, j) and augmented_q.petsc (Q̄
/// row-major, j·m entries: entry i·m + a). IoError naming --petsc-out and the file, alike on
/// every rank (the temporaries written so far are then removed).
[[nodiscard]] Status WritePetscVectors(const VerifyResult& result, const std::string& dir,
                                       std::vector<std::pair<std::string, std::string>>* files);
/// On rank 0, once the other outputs are in place: each temporary of WritePetscVectors synced
/// and renamed to its final name (keep), or removed (!keep). IoError naming the file.
[[nodiscard]] Status CommitPetscVectors(const std::vector<std::pair<std::string, std::string>>& files, bool keep);

}  // namespace bpql
