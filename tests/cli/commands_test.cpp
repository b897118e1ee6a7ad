// The command table and the one exit path (src/cli/commands.cpp), in-process.
#include "cli/commands.hpp"

#include "bpql/support/version.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <iostream>
#include <regex>

#include <algorithm>
#include <set>
#include <string>
#include <vector>

namespace bpql::cli {
namespace {

const StatusCode kEveryCode[] = {StatusCode::kOk,           StatusCode::kInvalidArgument, StatusCode::kResourceExhausted,
                                 StatusCode::kNotConverged, StatusCode::kNumericalError,  StatusCode::kIoError,
                                 StatusCode::kNonFinite,    StatusCode::kCancelled};

int Expected(StatusCode code) {
  switch (code) {
    case StatusCode::kOk: return 0;
    case StatusCode::kInvalidArgument: return 2;
    case StatusCode::kResourceExhausted: return 2;
    case StatusCode::kNonFinite: return 3;
    default: return 1;
  }
}

// The statuses README.md and docs/reliability.md promise: 0, 2 for bad input and refused
// sizes, 3 for non-finite results, 1 for every other failure.
TEST(CommandsTest, ExitStatusMapsEveryCodeAsDocumented) {
  for (StatusCode code : kEveryCode) {
    const Status status = code == StatusCode::kOk ? Status::Ok() : Status(code, "x");
    EXPECT_EQ(ExitStatus(status), Expected(code)) << static_cast<int>(code);
  }
  EXPECT_EQ(kExitOk, 0);
  EXPECT_EQ(kExitFailure, 1);
  EXPECT_EQ(kExitBadInput, 2);
  EXPECT_EQ(kExitNonFinite, 3);
}

// A failure is one line "bpql NAME: message" on stderr with control characters escaped;
// success prints nothing.
TEST(CommandsTest, ReportFailurePrintsOnePrintableLineOnlyForFailures) {
  for (StatusCode code : kEveryCode) {
    ::testing::internal::CaptureStderr();
    const Status status = code == StatusCode::kOk ? Status::Ok() : Status(code, "file \x1b[31mred\nnext\\n");
    const int exit = ReportFailure("learn", status);
    const std::string err = ::testing::internal::GetCapturedStderr();
    EXPECT_EQ(exit, Expected(code));
    if (code == StatusCode::kOk) {
      EXPECT_EQ(err, "");
    } else {
      EXPECT_EQ(err, "bpql learn: file \\x1b[31mred\\x0anext\\n\n");
    }
  }
}

TEST(CommandsTest, TheTableListsEveryCommandOnceInHelpOrder) {
  std::vector<std::string> names;
  for (const Command& c : Commands()) {
    names.push_back(c.name);
    EXPECT_NE(c.run, nullptr) << c.name;
    EXPECT_GT(std::string(c.summary).size(), 10u) << c.name;
  }
#if BPQL_DEEP
  const std::vector<std::string> expected = {"verify", "learn", "sweep", "train", "eval", "plot", "report"};
#else
  const std::vector<std::string> expected = {"verify", "learn", "sweep"};
#endif
  EXPECT_EQ(names, expected);
  EXPECT_EQ(std::set<std::string>(names.begin(), names.end()).size(), names.size());
}

TEST(CommandsTest, TheCommandLineWithoutACommandIsUsageOrHelp) {
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(RunCommandLine({}), kExitBadInput);
  std::string out = ::testing::internal::GetCapturedStdout(), err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(out, "");
  EXPECT_NE(err.find("usage: bpql COMMAND [OPTIONS]"), std::string::npos) << err;
  for (const Command& c : Commands()) EXPECT_NE(err.find(std::string("  ") + c.name + " "), std::string::npos) << c.name;
  for (const char* help : {"--help", "-h", "help"}) {
    ::testing::internal::CaptureStdout();
    ::testing::internal::CaptureStderr();
    EXPECT_EQ(RunCommandLine({help}), kExitOk) << help;
    out = ::testing::internal::GetCapturedStdout();
    err = ::testing::internal::GetCapturedStderr();
    EXPECT_EQ(err, "") << help;
    EXPECT_NE(out.find("usage: bpql COMMAND [OPTIONS]"), std::string::npos) << help;
  }
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(RunCommandLine({"verfy\x07", "--help"}), kExitBadInput);
  err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(err, "bpql: unknown command 'verfy\\x07' (bpql --help lists them)\n");
}

// `bpql --version` (and -V) is one line on stdout: the build's version and commit.
TEST(CommandsTest, VersionIsOneLineWithTheBuildsVersionAndCommit) {
  for (const char* word : {"--version", "-V"}) {
    ::testing::internal::CaptureStdout();
    ::testing::internal::CaptureStderr();
    EXPECT_EQ(RunCommandLine({word}), kExitOk) << word;
    const std::string out = ::testing::internal::GetCapturedStdout(), err = ::testing::internal::GetCapturedStderr();
    EXPECT_EQ(err, "") << word;
    EXPECT_EQ(out, std::string("bpql ") + BuildVersion() + " (git " + BuildCommit() + ")\n") << word;
    EXPECT_TRUE(std::regex_match(out, std::regex(R"(bpql [0-9]+\.[0-9]+\.[0-9]+ \(git ([0-9a-f]{40}|unknown)\)\n)"))) << out;
  }
}

// Every command's failures come back through the one exit path: a malformed option is one
// line naming the command, status 2.
TEST(CommandsTest, EveryCommandRefusesAMalformedOptionWithOneLineAndStatus2) {
  for (const Command& c : Commands()) {
    ::testing::internal::CaptureStdout();
    ::testing::internal::CaptureStderr();
    const int exit = RunCommandLine({c.name, "--no-such-option"});
    const std::string out = ::testing::internal::GetCapturedStdout(), err = ::testing::internal::GetCapturedStderr();
    EXPECT_EQ(exit, kExitBadInput) << c.name;
    EXPECT_EQ(out, "") << c.name;
    EXPECT_EQ(err.rfind(std::string("bpql ") + c.name + ": ", 0), 0u) << err;
    EXPECT_NE(err.find("--no-such-option"), std::string::npos) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  }
}

}  // namespace
// Every command's --help (printed in-process) has a usage line, says its exit statuses and
// writes its defaults as a user would: 0.05, never 0.050000000000000003.
TEST(CommandsTest, EveryHelpShowsUsageExitStatusesAndReadableDefaults) {
  const std::regex long_decimal("[0-9]\\.[0-9]{9,}");
  for (const Command& c : Commands()) {
    SCOPED_TRACE(c.name);
    ::testing::internal::CaptureStdout();
    const int status = c.run({"--help"});
    std::fflush(stdout);
    std::cout.flush();
    const std::string text = ::testing::internal::GetCapturedStdout();
    EXPECT_EQ(status, 0);
    EXPECT_NE(text.find(std::string("usage: bpql ") + c.name), std::string::npos) << text;
    EXPECT_NE(text.find("Exit status: 0 success, 2 bad input"), std::string::npos) << text;
    std::smatch m;
    EXPECT_FALSE(std::regex_search(text, m, long_decimal)) << m.str(0);
  }
}

}  // namespace bpql::cli
