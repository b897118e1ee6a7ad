#include "verify/verify_engine.hpp"

#include <cstdio>
#include <cstdlib>

namespace bpql {

namespace {

// The registry: one line per engine.
using EntryFunction = const VerifyEngineEntry& (*)();
constexpr EntryFunction kEngines[] = {
    &ExplicitEngineEntry,
    &MatrixFreeEngineEntry,
    &PetscEngineEntry,
};

// The PETSc engine lives in bpql_petsc (MPI stays out of bpql_exact); until it registers, its
// slot refuses the request up front.
Status PetscNotAvailable(int) {
  return Status::InvalidArgument(
      "--engine petsc: not available here (a build with BPQL_PETSC, PETSc64 and MPI, through the bpql CLI)");
}
MemoryEstimate NoEstimate(int, const AugmentedSpace&) { return {}; }
std::unique_ptr<VerifyEnginePhases> NoEngine(const VerifyRequest&) { return nullptr; }
const VerifyEngineEntry kPetscUnavailable{VerifyEngine::kPetsc, "petsc", &PetscNotAvailable, &NoEstimate, &NoEngine};
const VerifyEngineEntry* g_petsc_entry = nullptr;

}  // namespace

const VerifyEngineEntry& FindVerifyEngine(VerifyEngine engine) {
  for (EntryFunction entry : kEngines)
    if (entry().id == engine) return entry();
  std::fprintf(stderr, "bpql: no verify engine is registered for value %d\n", static_cast<int>(engine));
  std::abort();
}

const VerifyEngineEntry& PetscEngineEntry() { return g_petsc_entry != nullptr ? *g_petsc_entry : kPetscUnavailable; }

void RegisterPetscEngine(const VerifyEngineEntry* entry) { g_petsc_entry = entry; }

double DenseWorkBytes(const AugmentedSpace& space, double partial_blocks) {
  const double n = space.num_states(), m = space.num_actions();
  return 8.0 * n * n * (5.0 + 5.0 * m + 3.0 + 4.0 + partial_blocks);
}

}  // namespace bpql
