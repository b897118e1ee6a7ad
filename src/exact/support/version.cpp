#include "bpql/support/version.hpp"

// Set by CMakeLists.txt for this file alone (the version and git commit at configure time), so
// that a new commit recompiles one file.
#ifndef BPQL_VERSION
#error "BPQL_VERSION is set by CMakeLists.txt"
#endif
#ifndef BPQL_GIT_COMMIT
#define BPQL_GIT_COMMIT "unknown"
#endif

namespace bpql {

const char* BuildVersion() { return BPQL_VERSION; }
const char* BuildCommit() { return BPQL_GIT_COMMIT; }

}  // namespace bpql
