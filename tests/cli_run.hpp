// Runs the built `bpql` executable (BPQL_CLI_PATH, set by CMake) with a shell argument string
// and captures its exit status and its stdout and stderr together.
//
// BPQL_CLI in the environment names another executable to run instead: CTest's
// cli_tests_sanitized reruns the CLI suites against bpql_sanitized (the ASan/UBSan build) that
// way. With BPQL_CLI_SANITIZED set, a run whose output holds a sanitizer report fails the
// calling test even where the test would not look at the output or the exit status.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <string>

namespace bpql::testing {

struct CliRun {
  int status;          // the exit status, or -1 if the process did not exit normally
  std::string output;  // stdout and stderr, interleaved
};

/// The executable the CLI tests run: $BPQL_CLI when set and not empty, else the bpql built
/// next to the tests.
inline std::string CliPath() {
  const char* override_path = std::getenv("BPQL_CLI");
  return override_path != nullptr && *override_path != '\0' ? std::string(override_path)
                                                             : std::string(BPQL_CLI_PATH);
}

/// Whether `text` holds an AddressSanitizer, LeakSanitizer or UBSan report.
inline bool HasSanitizerReport(const std::string& text) {
  return text.find("runtime error:") != std::string::npos || text.find("AddressSanitizer") != std::string::npos ||
         text.find("LeakSanitizer") != std::string::npos;
}

/// Fails the current test when sanitized runs are checked (BPQL_CLI_SANITIZED) and `text`,
/// the output of the run of `args`, holds a report. For tests that run the CLI themselves.
inline void ExpectNoSanitizerReport(const std::string& args, const std::string& text) {
  const char* checked = std::getenv("BPQL_CLI_SANITIZED");
  if (checked == nullptr || *checked == '\0') return;
  EXPECT_FALSE(HasSanitizerReport(text)) << "sanitizer report from `" << CliPath() << " " << args << "`:\n" << text;
}

inline CliRun Cli(const std::string& args) {
  const std::string command = CliPath() + " " + args + " 2>&1";
  CliRun r{0, ""};
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return {-1, "popen failed"};
  char buffer[4096];
  while (std::fgets(buffer, sizeof buffer, pipe) != nullptr) r.output += buffer;
  const int raw = pclose(pipe);
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  ExpectNoSanitizerReport(args, r.output);
  return r;
}

}  // namespace bpql::testing
