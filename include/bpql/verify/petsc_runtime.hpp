// The PETSc/MPI runtime of the distributed verify engine (`bpql verify --engine petsc`). Part of
// the library bpql_petsc, which the CLI and its tests link when the build has BPQL_PETSC; it is
// not installed (bpql_exact and the installed package stay free of MPI).
#pragma once

#include "bpql/support/status.hpp"

namespace bpql {

/// Starts PETSc (and MPI through it) once per process and registers the petsc engine
/// (VerifyEngine::kPetsc) with the verify registry. PETSc reads its options, as PETSc users
/// expect, from the environment variable PETSC_OPTIONS (and ~/.petscrc, ./.petscrc): the bpql
/// command line itself takes only bpql's options. A second call does nothing. IoError when
/// PETSc cannot start.
[[nodiscard]] Status StartPetscRuntime();
/// Unregisters the engine and finalizes PETSc (which prints -log_view's summary when asked)
/// if StartPetscRuntime started it; collective over every rank. Does nothing otherwise.
void StopPetscRuntime();
/// This process's rank in PETSC_COMM_WORLD and the number of ranks (0 and 1 when not started).
int PetscRank();
int PetscRanks();

}  // namespace bpql
