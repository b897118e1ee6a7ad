// A fixture for the CLI tests that run the real executable in a fresh folder of their own
// and read its standard error apart from its standard output.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "cli_run.hpp"

namespace bpql::testing {

class CommandFolderTest : public ::testing::Test {
 protected:
  struct Run {
    int status;       // the exit status
    std::string err;  // standard error (standard output is in stdout.txt)
  };
  /// `prefix` names the folder: TMPDIR/<prefix>_<pid>_<test name>.
  explicit CommandFolderTest(std::string prefix) : prefix_(std::move(prefix)) {}
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           (prefix_ + "_" + std::to_string(::getpid()) + "_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  /// Runs `bpql ARGS` (a shell word string), stdout to stdout.txt, stderr captured.
  Run Bpql(const std::string& args) const {
    const std::string err = Path("stderr.txt");
    const std::string command = CliPath() + " " + args + " > " + Path("stdout.txt") + " 2> " + err;
    const int raw = std::system(command.c_str());
    std::ifstream in(err);
    std::stringstream text;
    text << in.rdbuf();
    ExpectNoSanitizerReport(args, text.str());
    return {WEXITSTATUS(raw), text.str()};
  }
  static nlohmann::json ReadJson(const std::string& path) {
    std::ifstream in(path);
    return nlohmann::json::parse(in);
  }

  std::string prefix_;
  std::filesystem::path dir_;
};

}  // namespace bpql::testing
