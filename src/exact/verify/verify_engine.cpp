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
};

}  // namespace

const VerifyEngineEntry& FindVerifyEngine(VerifyEngine engine) {
  for (EntryFunction entry : kEngines)
    if (entry().id == engine) return entry();
  std::fprintf(stderr, "bpql: no verify engine is registered for value %d\n", static_cast<int>(engine));
  std::abort();
}

double DenseWorkBytes(const AugmentedSpace& space, double partial_blocks) {
  const double n = space.num_states(), m = space.num_actions();
  return 8.0 * n * n * (5.0 + 5.0 * m + 3.0 + 4.0 + partial_blocks);
}

}  // namespace bpql
