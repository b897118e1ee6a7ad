// What every `bpql train` CLI suite checks of a refused run, in one place: exit status 2, one
// line of output that starts "bpql train: " and holds the expected text, and no run folder.
#pragma once

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "cli_run.hpp"

namespace bpql::testing {

/// A scratch path of this process for a suite: temp/<suite>_<pid>_<name>.
inline std::filesystem::path SuiteTempPath(const std::string& suite, const std::string& name) {
  return std::filesystem::temp_directory_path() / (suite + "_" + std::to_string(getpid()) + "_" + name);
}

/// Runs `train <args> --out <out>` (a fresh run) and expects it refused: status 2, one line
/// holding `expected`, and `out` not created. `out` is removed first.
inline void ExpectTrainRefused(const std::string& args, const std::string& expected, const std::filesystem::path& out) {
  std::filesystem::remove_all(out);
  const CliRun r = Cli("train " + args + " --out " + out.string());
  SCOPED_TRACE("bpql train " + args);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(expected), std::string::npos) << r.output;
  EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
  EXPECT_EQ(r.output.rfind("bpql train: ", 0), 0u) << r.output;
  EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace bpql::testing
