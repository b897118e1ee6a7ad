// The `bpql` executable as a whole (src/cli/main.cpp hands its command line to
// RunCommandLine): the usage, the help, unknown commands, and the exit statuses of every
// command as a process sees them.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>

#include <algorithm>
#include <string>

#include "cli_run.hpp"

namespace {

using bpql::testing::Cli;
using bpql::testing::CliRun;

int Lines(const std::string& text) { return static_cast<int>(std::count(text.begin(), text.end(), '\n')); }

#if BPQL_DEEP
const char* const kCommands[] = {"verify", "learn", "sweep", "train", "eval", "plot", "report"};
#else
const char* const kCommands[] = {"verify", "learn", "sweep"};
#endif

TEST(MainCliTest, NoCommandPrintsTheUsageAndExits2HelpExits0) {
  CliRun r = Cli("");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("usage: bpql COMMAND [OPTIONS]"), std::string::npos) << r.output;
  for (const char* c : kCommands) EXPECT_NE(r.output.find(std::string("  ") + c + " "), std::string::npos) << c;
  for (const char* help : {"--help", "-h", "help"}) {
    r = Cli(std::string(help) + " 2>/dev/null");  // the usage goes to stdout
    EXPECT_EQ(r.status, 0) << help << ": " << r.output;
    EXPECT_NE(r.output.find("usage: bpql COMMAND [OPTIONS]"), std::string::npos) << help << ": " << r.output;
  }
}

TEST(MainCliTest, AnUnknownCommandIsOneEscapedLineAndStatus2) {
  const CliRun r = Cli("\"$(printf 'trian\\033[2J')\"");  // popen's sh has no $'...'
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_EQ(r.output, "bpql: unknown command 'trian\\x1b[2J' (bpql --help lists them)\n");
}

// Every command: --help prints its options and exits 0; a malformed option, a missing value
// and a stray word each end with one line "bpql NAME: ..." and status 2 (plot takes run
// folders as words, so a stray word is a run folder there).
TEST(MainCliTest, EveryCommandExits0ForHelpAnd2ForMalformedOptions) {
  for (const char* command : kCommands) {
    const std::string c = command;
    CliRun r = Cli(c + " --help");
    EXPECT_EQ(r.status, 0) << c << ": " << r.output;
    EXPECT_NE(r.output.find("--help"), std::string::npos) << c << ": " << r.output;
    for (const char* word : {"--no-such-option", "--seed", "--seed x12"}) {
      const std::string bad = word;
      if (c == "plot" && bad != "--no-such-option") continue;  // plot has no --seed
      r = Cli(c + " " + bad);
      SCOPED_TRACE(c + " " + bad);
      EXPECT_EQ(r.status, 2) << r.output;
      EXPECT_EQ(r.output.rfind("bpql " + c + ": ", 0), 0u) << r.output;
      EXPECT_EQ(Lines(r.output), 1) << r.output;
      EXPECT_NE(r.output.find(bad.substr(0, bad.find(' '))), std::string::npos) << r.output;
    }
  }
}

// The statuses other than 0 and 2 through the same path: a failure while running is 1 (an
// output that cannot be written after the work), a non-finite result is 3.
TEST(MainCliTest, FailuresWhileRunningExit1AndNonFiniteResultsExit3) {
  CliRun r = Cli("verify --toy two-state --delay 1 --quiet --json /dev/full");
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_EQ(r.output.rfind("bpql verify: ", 0), 0u) << r.output;
  EXPECT_EQ(Lines(r.output), 1) << r.output;
  // A request whose values would overflow is refused up front: bad input (2), nothing computed.
  r = Cli("verify --toy two-state --delay 1 --alpha 1e308 --quiet");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_EQ(r.output.rfind("bpql verify: ", 0), 0u) << r.output;
  EXPECT_EQ(Lines(r.output), 1) << r.output;
#if BPQL_DEEP
  // A non-finite result is 3: a training run whose critic loss turns NaN (a fault point).
  const std::string dir = (std::filesystem::temp_directory_path() / ("bpql_main_nan_" + std::to_string(getpid()))).string();
  std::filesystem::remove_all(dir);
  ::setenv("BPQL_FAULT_POINT", "nan-loss:300", 1);
  r = Cli("train --env pendulum --steps 400 --warmup 100 --update-after 100 --update-every 50 --eval-every 200 "
          "--eval-episodes 1 --hidden 8 --batch 8 --replay 500 --quiet --out " + dir);
  ::unsetenv("BPQL_FAULT_POINT");
  std::filesystem::remove_all(dir);
  EXPECT_EQ(r.status, 3) << r.output;
  EXPECT_EQ(r.output.rfind("bpql train: ", 0), 0u) << r.output;
  EXPECT_EQ(Lines(r.output), 1) << r.output;
#endif
}

}  // namespace
