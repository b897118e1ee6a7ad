// The build's provenance: the project version and the git commit it was configured from. One
// place for the CLI (`bpql --version`), the Python package (`bpql.__version__`) and the run
// folders (run_info.json).
#pragma once

namespace bpql {

/// The version of this build: CMake's project version (CMakeLists.txt), which is also the Python
/// package's version (pyproject.toml reads it from the same line).
const char* BuildVersion();
/// The git commit the build was configured from (40 hex digits), or "unknown" when it was
/// configured outside a git checkout (an unpacked source archive). Uncommitted changes are not
/// marked.
const char* BuildCommit();

}  // namespace bpql
