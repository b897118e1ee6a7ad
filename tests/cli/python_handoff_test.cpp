// The hand-off of runs on Gymnasium tasks to Python (python_handoff.hpp): which runs are handed
// over, and the one-line refusals when no interpreter can take them. The hand-off itself, with
// a real interpreter and Gymnasium, is tested from Python (test_gymnasium_training.py).
#include "cli/python_handoff.hpp"

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

namespace {

namespace fs = std::filesystem;

fs::path RunWithConfig(const std::string& name, const std::string& config) {
  const fs::path dir = fs::temp_directory_path() / ("bpql_python_handoff_" + std::to_string(getpid()) + "_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  if (!config.empty()) std::ofstream(dir / "config.json") << config;
  return dir;
}

TEST(PythonHandoffTest, OnlyARunRecordedOnAGymnasiumTaskIsHandedOver) {
  EXPECT_EQ(bpql::cli::GymnasiumTaskOfRun(RunWithConfig("gym", R"({"env": "python:gymnasium:Pendulum-v1"})").string()),
            "Pendulum-v1");
  EXPECT_EQ(bpql::cli::GymnasiumTaskOfRun(RunWithConfig("own", R"({"env": "python:MyTask"})").string()), "");
  EXPECT_EQ(bpql::cli::GymnasiumTaskOfRun(RunWithConfig("builtin", R"({"env": "pendulum"})").string()), "");
  // What the command reports itself: a missing, damaged or odd config.json is not handed over.
  EXPECT_EQ(bpql::cli::GymnasiumTaskOfRun(RunWithConfig("none", "").string()), "");
  EXPECT_EQ(bpql::cli::GymnasiumTaskOfRun(RunWithConfig("damaged", R"({"env": "python:gymnasium:)").string()), "");
  EXPECT_EQ(bpql::cli::GymnasiumTaskOfRun(RunWithConfig("number", R"({"env": 7})").string()), "");
  EXPECT_EQ(bpql::cli::GymnasiumTaskOfRun(RunWithConfig("array", "[1, 2]").string()), "");
}

TEST(PythonHandoffTest, AnInterpreterThatCannotStartIsOneLineNamingItAndTheRun) {
  const fs::path dir = RunWithConfig("start", R"({"env": "python:gymnasium:Pendulum-v1"})");
  const fs::path missing = dir / "no-python";
  ASSERT_EQ(::setenv("BPQL_PYTHON", missing.c_str(), 1), 0);
  const bpql::Status s = bpql::cli::HandRunToPython(dir.string(), "Pendulum-v1", {"eval", dir.string()});
  ::unsetenv("BPQL_PYTHON");
  EXPECT_EQ(s.code(), bpql::StatusCode::kIoError);
  EXPECT_NE(s.message().find(dir.string() + ": the run is on the Gymnasium task 'Pendulum-v1'"), std::string::npos)
      << s.message();
  EXPECT_NE(s.message().find(missing.string() + " could not be started: No such file or directory"), std::string::npos)
      << s.message();
  EXPECT_EQ(s.message().find('\n'), std::string::npos);
}

TEST(PythonHandoffTest, WithoutAnInterpreterBesideTheExecutableTheRefusalSaysWhatToDo) {
  // The test executable's folder (the build tree) has no python3 in it (its python/ is a folder,
  // which must not count).
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  ASSERT_FALSE(ec);
  if (fs::is_regular_file(self.parent_path() / "python3") || fs::is_regular_file(self.parent_path() / "python"))
    GTEST_SKIP() << "a python3 lies beside " << self;
  const fs::path dir = RunWithConfig("absent", R"({"env": "python:gymnasium:Pendulum-v1"})");
  ::unsetenv("BPQL_PYTHON");
  const bpql::Status s = bpql::cli::HandRunToPython(dir.string(), "Pendulum-v1", {"eval", dir.string()});
  EXPECT_EQ(s.code(), bpql::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("no python3 lies beside this bpql: set BPQL_PYTHON"), std::string::npos) << s.message();
}

}  // namespace
