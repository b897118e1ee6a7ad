// Runs the built `bpql` executable (BPQL_CLI_PATH, set by CMake) with a shell argument string
// and captures its exit status and its stdout and stderr together.
#pragma once

#include <sys/wait.h>

#include <cstdio>
#include <string>

namespace bpql::testing {

struct CliRun {
  int status;          // the exit status, or -1 if the process did not exit normally
  std::string output;  // stdout and stderr, interleaved
};

inline CliRun Cli(const std::string& args) {
  const std::string command = std::string(BPQL_CLI_PATH) + " " + args + " 2>&1";
  CliRun r{0, ""};
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return {-1, "popen failed"};
  char buffer[4096];
  while (std::fgets(buffer, sizeof buffer, pipe) != nullptr) r.output += buffer;
  const int raw = pclose(pipe);
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  return r;
}

}  // namespace bpql::testing
