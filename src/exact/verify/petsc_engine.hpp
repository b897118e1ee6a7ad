// Private (bpql_petsc): the petsc engine's registry entry, registered by StartPetscRuntime.
#pragma once

#include "verify/verify_engine.hpp"

namespace bpql {

/// The entry of the distributed engine (petsc_engine.cpp); its phases are collective over
/// PETSC_COMM_WORLD, so every rank must run the same request.
const VerifyEngineEntry& PetscEngineImplementation();

}  // namespace bpql
