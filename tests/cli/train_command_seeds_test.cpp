// bpql train --seeds: an experiment from the command line is the single runs, resumes after a
// kill to the uninterrupted experiment, refuses bad lists and settings with exit 2 and one
// line, and bpql plot draws its mean over seeds with the band named.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "cli_run.hpp"
#include "run_folder_files.hpp"

namespace {

namespace fs = std::filesystem;
using bpql::testing::Cli;
using bpql::testing::CliRun;
using bpql::testing::Differences;
using bpql::testing::ReadFile;
using bpql::testing::ComparableTree;
using bpql::testing::Tree;

// train_command_run_test's tiny run: 600 steps, evaluations at 200, 400, 600.
const std::string kTiny =
    "--env pendulum --algo bpql --obs-delay 1 --steps 600 --warmup 100 --update-after 100 --eval-every 200 "
    "--eval-episodes 1 --log-every 100 --hidden 16,16 --batch 32 --replay 10000";

// `bpql ARGS` (words, no shell) with BPQL_FAULT_POINT=`fault` (unless empty), stdout and stderr
// to `log`; the exit status, or 128 + the signal.
int RunWithFault(const std::string& args, const std::string& fault, const fs::path& log) {
  std::vector<std::string> words = {bpql::testing::CliPath()};
  std::istringstream in(args);
  for (std::string w; in >> w;) words.push_back(w);
  const pid_t pid = fork();
  if (pid == 0) {
    const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 1);
    dup2(fd, 2);
    if (fault.empty()) unsetenv("BPQL_FAULT_POINT");
    else setenv("BPQL_FAULT_POINT", fault.c_str(), 1);
    std::vector<char*> argv;
    for (std::string& w : words) argv.push_back(w.data());
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  int raw = 0;
  waitpid(pid, &raw, 0);
  return WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
}

class TrainSeedsCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::error_code ec;
    const fs::path root = fs::is_directory("/dev/shm", ec) && access("/dev/shm", W_OK) == 0 ? fs::path("/dev/shm")
                                                                                            : fs::temp_directory_path();
    base_ = root / ("bpql_cli_seeds_" + std::to_string(getpid()) + "_" +
                    ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(base_);
    fs::create_directories(base_);
  }
  void TearDown() override { fs::remove_all(base_); }
  std::string P(const std::string& name) const { return (base_ / name).string(); }
  fs::path base_;
};

// Each seed's folder is the single run's, byte for byte; stderr holds one whole line per seed
// and the experiment's progress line (never a run's own: two jobs at once would interleave
// them); stdout the summary.
TEST_F(TrainSeedsCliTest, EachSeedIsTheSingleRunWithOneLinePerSeed) {
  const int status = RunWithFault("train " + kTiny + " --seeds 0,1 --jobs 2 --out " + P("exp"), "", base_ / "log");
  const std::string log = ReadFile(base_ / "log");
  ASSERT_EQ(status, 0) << log;
  ASSERT_EQ(RunWithFault("train " + kTiny + " --quiet --seed 1 --out " + P("single"), "", base_ / "log1"), 0);
  for (const char* file : {"eval.csv", "config.json"})
    EXPECT_EQ(ReadFile(base_ / "exp" / "seed-1" / file), ReadFile(base_ / "single" / file)) << file;
  EXPECT_EQ(ComparableTree(base_ / "exp" / "seed-1").at("losses.csv"), ComparableTree(base_ / "single").at("losses.csv"));
  EXPECT_EQ(Differences(ComparableTree(base_ / "exp" / "seed-1"), ComparableTree(base_ / "single")), "");
  std::istringstream lines(log);
  int seed_lines = 0, summary_lines = 0, progress_lines = 0;
  const std::regex seed_line(R"(seed [01] done \([12]/2\): final eval -?[0-9.]+ \+- [0-9.]+ at step 600; .*)");
  // The experiment's progress line (a log, not a terminal: plain lines every 10 s, and the last).
  const std::regex progress_line(
      R"(\[bpql pendulum d=1\] 2 seeds: step ([0-9]+)/1200 \( *[0-9]+%\)  [0-9]+ steps/s  elapsed [0-9]+:[0-9]{2}  )"
      R"(eta [0-9]+:[0-9]{2}  seeds done [0-2]/2)");
  std::string last_progress;
  for (std::string line; std::getline(lines, line);) {
    if (std::regex_match(line, seed_line)) ++seed_lines;
    else if (line.find(": 2 seeds (2 at once): final eval ") != std::string::npos) ++summary_lines;
    else if (std::regex_match(line, progress_line)) ++progress_lines, last_progress = line;
    else ADD_FAILURE() << "unexpected line: " << line;
  }
  EXPECT_EQ(seed_lines, 2) << log;
  EXPECT_EQ(summary_lines, 1) << log;
  EXPECT_GE(progress_lines, 1) << log;
  EXPECT_NE(last_progress.find("step 1200/1200 (100%)"), std::string::npos) << last_progress;
  EXPECT_NE(last_progress.find("seeds done 2/2"), std::string::npos) << last_progress;
  EXPECT_EQ(log.find('\r'), std::string::npos);
  for (const char* name : {"summary.csv", "summary_statistics.csv", "summary.json"})
    EXPECT_TRUE(fs::exists(base_ / "exp" / name)) << name;
  // An existing experiment is refused without --overwrite, and left as it was.
  const auto before = Tree(base_ / "exp");
  const CliRun again = Cli("train " + kTiny + " --quiet --seeds 0,1 --out " + P("exp"));
  EXPECT_EQ(again.status, 2) << again.output;
  EXPECT_NE(again.output.find("--overwrite"), std::string::npos) << again.output;
  EXPECT_EQ(Differences(before, Tree(base_ / "exp")), "");
}

// Killed while seed 1 writes a row of its eval.csv (one job: seed 0 is complete, seed 2 not
// started), then --resume: the experiment is the uninterrupted one, seed 0 untouched.
TEST_F(TrainSeedsCliTest, AKilledExperimentResumesToTheUninterruptedOne) {
  const std::string args = "train " + kTiny + " --quiet --seeds 0,1,2 --jobs 1 --out ";
  ASSERT_EQ(RunWithFault(args + P("straight"), "", base_ / "log"), 0) << ReadFile(base_ / "log");
  // csv-row arrivals per seed: losses at 100, episode 200, losses 200, eval 200, losses 300,
  // episode 400, losses 400, eval 400, losses 500, episode 600, losses 600, eval 600 (12); the
  // 20th is seed 1's eval row at 400, cut in half.
  ASSERT_EQ(RunWithFault(args + P("run"), "csv-row:20", base_ / "log"), 137) << ReadFile(base_ / "log");
  EXPECT_EQ(Differences(ComparableTree(base_ / "straight" / "seed-0"), ComparableTree(base_ / "run" / "seed-0")), "");
  EXPECT_TRUE(fs::exists(base_ / "run" / "seed-1" / "resume" / "state.json"));
  EXPECT_NE(ReadFile(base_ / "run" / "seed-1" / "eval.csv"), ReadFile(base_ / "straight" / "seed-1" / "eval.csv"));
  EXPECT_FALSE(fs::exists(base_ / "run" / "seed-2" / "config.json"));
  EXPECT_FALSE(fs::exists(base_ / "run" / "summary.csv"));
  const auto seed0 = fs::last_write_time(base_ / "run" / "seed-0" / "eval.csv");
  ASSERT_EQ(RunWithFault("train --resume " + P("run") + " --jobs 2", "", base_ / "log"), 0) << ReadFile(base_ / "log");
  const std::string log = ReadFile(base_ / "log");
  EXPECT_NE(log.find("seed 0 complete already (1/3)"), std::string::npos) << log;
  EXPECT_NE(log.find("seed 1 resumed and done"), std::string::npos) << log;
  EXPECT_NE(log.find("seed 2 done"), std::string::npos) << log;
  EXPECT_EQ(fs::last_write_time(base_ / "run" / "seed-0" / "eval.csv"), seed0);
  EXPECT_EQ(Differences(ComparableTree(base_ / "straight"), ComparableTree(base_ / "run")), "");
  // Settings given with --resume that differ from the experiment's are refused.
  for (const std::string& bad : {std::string("--lr 0.01"), std::string("--seeds 0,1"), std::string("--seed 5")}) {
    const CliRun r = Cli("train --resume " + P("run") + " " + bad);
    EXPECT_EQ(r.status, 2) << bad << ": " << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
  }
  const CliRun lr = Cli("train --resume " + P("run") + " --lr 0.01");
  EXPECT_NE(lr.output.find("seeds.json"), std::string::npos) << lr.output;
  EXPECT_EQ(Differences(ComparableTree(base_ / "straight"), ComparableTree(base_ / "run")), "");
}

// Bad seed lists and job counts: exit 2, one line naming the option, nothing written.
TEST_F(TrainSeedsCliTest, BadSeedListsAndJobsExitTwo) {
  struct Bad {
    std::string args, says;
  };
  for (const Bad& b : {Bad{"--seeds ''", "--seeds: the value is empty"}, Bad{"--seeds 0,0", "seed 0 is given twice"},
                       Bad{"--seeds 1,-2", "'-2' is not an integer"}, Bad{"--seeds 1.5", "'1.5' is not an integer"},
                       Bad{"--seeds 0,x", "'x' is not an integer"}, Bad{"--seeds 0,,1", "has an empty entry"},
                       Bad{"--seeds 0,1 --jobs 0", "--jobs: 0 is not >= 1"}, Bad{"--seeds 0,1 --jobs -3", "--jobs: -3"},
                       Bad{"--jobs 2", "--jobs needs --seeds"}, Bad{"--seeds 0,1 --seed 3", "exclude each other"},
                       Bad{"--seeds 0,1 --jobs 2 --threads 2", "--threads 2 with --jobs 2"}}) {
    const CliRun r = Cli("train " + kTiny + " " + b.args + " --out " + P("exp"));
    EXPECT_EQ(r.status, 2) << b.args << ": " << r.output;
    EXPECT_NE(r.output.find(b.says), std::string::npos) << b.args << ": " << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
    EXPECT_FALSE(fs::exists(base_ / "exp")) << b.args;
  }
}

// A folder that cannot be made (here under a file) is bad input, exit 2, for an experiment as
// for one run (issue 29: --seeds said 1); a dangling link as --out is named as such.
TEST_F(TrainSeedsCliTest, AnOutFolderThatCannotBeMadeExitsTwoForSeedsAndForOneRun) {
  std::ofstream(base_ / "file") << "x";
  const std::string under_file = (base_ / "file" / "exp").string();
  fs::create_symlink(base_ / "nowhere", base_ / "dangling");
  for (const std::string seeds : {" --seeds 0,1", ""}) {
    CliRun r = Cli("train " + kTiny + seeds + " --out " + under_file);
    EXPECT_EQ(r.status, 2) << seeds << ": " << r.output;
    EXPECT_NE(r.output.find("cannot create"), std::string::npos) << r.output;
    r = Cli("train " + kTiny + seeds + " --out " + (base_ / "dangling").string());
    EXPECT_EQ(r.status, 2) << seeds << ": " << r.output;
    EXPECT_NE(r.output.find("is a symbolic link to " + (base_ / "nowhere").string() + ", which does not exist"),
              std::string::npos)
        << r.output;
    EXPECT_FALSE(fs::exists(base_ / "nowhere"));
  }
}

// Every kind of folder has the same band, the 95% interval by default (across seeds, over a
// run's evaluation episodes), or +- the std with --band std, and the legend says which.
TEST_F(TrainSeedsCliTest, PlotNamesTheBandOfEachCurve) {
  ASSERT_EQ(RunWithFault("train " + kTiny + " --quiet --seeds 0,1,2 --out " + P("exp"), "", base_ / "log"), 0)
      << ReadFile(base_ / "log");
  ASSERT_EQ(RunWithFault("train " + kTiny + " --quiet --out " + P("single"), "", base_ / "log"), 0);
  ASSERT_EQ(RunWithFault("train " + kTiny + " --quiet --seeds 4 --out " + P("one"), "", base_ / "log"), 0);
  const CliRun r = Cli("plot --out " + P("curves.svg") + " " + P("exp") + " " + P("single") + " " + P("one"));
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string svg = ReadFile(base_ / "curves.svg");
  EXPECT_NE(svg.find("exp (mean of 3 seeds, 95% CI across seeds)"), std::string::npos);
  EXPECT_NE(svg.find("single (1 eval episode, no band)"), std::string::npos);
  EXPECT_NE(svg.find("one (1 seed, no band)"), std::string::npos);
  const CliRun s = Cli("plot --band std --out " + P("curves.svg") + " " + P("exp") + " " + P("single"));
  ASSERT_EQ(s.status, 0) << s.output;
  const std::string svg_std = ReadFile(base_ / "curves.svg");
  EXPECT_NE(svg_std.find("exp (mean of 3 seeds, \u00b1 std across seeds)"), std::string::npos);
  EXPECT_NE(svg_std.find("single (\u00b1 std over its eval episodes)"), std::string::npos);
}

}  // namespace
