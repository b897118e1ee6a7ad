// StartPetscRuntime / StopPetscRuntime: PETSc's initialization around the petsc engine.
#include "bpql/verify/petsc_runtime.hpp"

#include <petscsys.h>

#include "verify/petsc_engine.hpp"
#include "verify/verify_engine.hpp"

namespace bpql {

namespace {
bool g_started_here = false;
}  // namespace

Status StartPetscRuntime() {
  PetscBool initialized = PETSC_FALSE;
  PetscInitialized(&initialized);
  if (!initialized) {
    // No argc/argv: PETSc's options come from PETSC_OPTIONS (and its option files).
    if (PetscInitializeNoArguments() != 0) return Status::IoError("--engine petsc: PETSc failed to start (PetscInitialize)");
    g_started_here = true;
  }
  RegisterPetscEngine(&PetscEngineImplementation());
  return Status::Ok();
}

void StopPetscRuntime() {
  RegisterPetscEngine(nullptr);
  if (!g_started_here) return;
  g_started_here = false;
  PetscFinalize();
}

int PetscRank() {
  PetscBool initialized = PETSC_FALSE;
  PetscInitialized(&initialized);
  if (!initialized) return 0;
  PetscMPIInt rank = 0;
  MPI_Comm_rank(PETSC_COMM_WORLD, &rank);
  return rank;
}

int PetscRanks() {
  PetscBool initialized = PETSC_FALSE;
  PetscInitialized(&initialized);
  if (!initialized) return 1;
  PetscMPIInt size = 1;
  MPI_Comm_size(PETSC_COMM_WORLD, &size);
  return size;
}

}  // namespace bpql
