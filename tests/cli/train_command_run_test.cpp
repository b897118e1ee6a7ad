#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "bpql/support/parallel.hpp"
#include "cli_run.hpp"
#include "run_folder_files.hpp"

namespace {

using bpql::testing::Cli;
using bpql::testing::CliRun;

TEST(TrainCommandTest, WritesRunFolderAndReportsFinalEvaluation) {
  const auto dir = std::filesystem::temp_directory_path() / ("bpql_cli_train_" + std::to_string(getpid()));
  const CliRun r = Cli("train --env pendulum --algo bpql --obs-delay 2 --action-delay 1 --steps 300 --warmup 100 "
                    "--update-after 100 --eval-every 150 --eval-episodes 1 --hidden 8 --batch 16 --quiet --out " +
                    dir.string());
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("final eval"), std::string::npos) << r.output;
  EXPECT_TRUE(std::filesystem::exists(dir / "eval.csv"));
  EXPECT_TRUE(std::filesystem::exists(dir / "config.json"));
  std::filesystem::remove_all(dir);
}

// Without a terminal (here, a pipe) the progress line is plain lines, never carriage returns,
// with the elapsed time and the time left; the last step always has one.
TEST(TrainCommandTest, ProgressIsPlainLinesWithElapsedTimeAndEtaWhenStderrIsNoTerminal) {
  const auto dir = std::filesystem::temp_directory_path() / ("bpql_cli_progress_" + std::to_string(getpid()));
  const CliRun r = Cli("train --env pendulum --obs-delay 1 --steps 300 --warmup 100 --update-after 100 "
                       "--eval-every 150 --eval-episodes 1 --hidden 8 --batch 16 --out " + dir.string());
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(r.output.find('\r'), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("[bpql pendulum d=1] step 300/300 (100%)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("elapsed 0:0"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("eta 0:00  last eval"), std::string::npos) << r.output;
  std::filesystem::remove_all(dir);
}

TEST(TrainCommandTest, MujocoTasksTrainWithDelayAndModelFilesAreChecked) {
  const auto dir = std::filesystem::temp_directory_path() / ("bpql_cli_mujoco_" + std::to_string(getpid()));
  CliRun r = Cli("train --env HalfCheetah --algo augmented-sac --obs-delay 2 --action-delay 1 --steps 200 --warmup 100 "
                 "--update-after 100 --eval-every 0 --eval-episodes 1 --hidden 8 --batch 16 --actuator-noise 0.1 --quiet "
                 "--out " + dir.string());
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("HalfCheetah d=3: final eval"), std::string::npos) << r.output;
  std::filesystem::remove_all(dir);
  r = Cli("train --env Hopper --model " + (std::filesystem::path(BPQL_SOURCE_DIR) / "CMakeLists.txt").string() +
          " --out " + dir.string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("CMakeLists.txt: MuJoCo cannot load the model"), std::string::npos) << r.output;
  r = Cli("train --env pendulum --model x.xml --out " + dir.string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir));
}

namespace fs = std::filesystem;

// A run of 600 steps with evaluations at 200, 400, 600 and resume points at 0 and after each
// evaluation (about a tenth of a second).
const std::string kTiny =
    "--env pendulum --algo bpql --obs-delay 1 --steps 600 --warmup 100 --update-after 100 --eval-every 200 "
    "--eval-episodes 1 --log-every 100 --hidden 16,16 --batch 32 --replay 10000 --quiet";

// Run folders of these tests go to tmpfs where there is one: every file of a run folder is
// fsynced (about 4 ms a file on an ordinary disk), and nothing tested here depends on that.
std::filesystem::path ScratchRoot() {
  std::error_code ec;
  if (std::filesystem::is_directory("/dev/shm", ec) && access("/dev/shm", W_OK) == 0) return "/dev/shm";
  return std::filesystem::temp_directory_path();
}

using bpql::testing::Differences;
using bpql::testing::ReadFile;
using bpql::testing::ComparableTree;
using bpql::testing::Tree;

std::vector<std::string> Words(const std::string& text) {
  std::vector<std::string> words;
  std::istringstream in(text);
  for (std::string w; in >> w;) words.push_back(w);
  return words;
}

// Starts `bpql ARGS` (words, no shell) with BPQL_FAULT_POINT=`fault` (unless empty) and a
// file-size limit of `fsize` bytes (unless 0; SIGXFSZ ignored so writes fail with EFBIG, as on a
// full disk); its stdout and stderr go to `log`.
pid_t Spawn(const std::string& args, const std::string& fault, long fsize, const fs::path& log) {
  const std::vector<std::string> words = Words(args);
  const pid_t pid = fork();
  if (pid != 0) return pid;
  const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  dup2(fd, 1);
  dup2(fd, 2);
  if (fault.empty())
    unsetenv("BPQL_FAULT_POINT");
  else
    setenv("BPQL_FAULT_POINT", fault.c_str(), 1);
  if (fsize > 0) {
    signal(SIGXFSZ, SIG_IGN);
    struct rlimit limit {static_cast<rlim_t>(fsize), static_cast<rlim_t>(fsize)};
    setrlimit(RLIMIT_FSIZE, &limit);
  }
  std::vector<char*> argv;
  std::string path = bpql::testing::CliPath();
  argv.push_back(path.data());
  std::vector<std::string> copy = words;
  for (std::string& w : copy) argv.push_back(w.data());
  argv.push_back(nullptr);
  execv(path.c_str(), argv.data());
  _exit(127);
}

// The exit status, or 128 + the signal that ended it.
int Wait(pid_t pid) {
  int raw = 0;
  waitpid(pid, &raw, 0);
  return WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
}

int RunCli(const std::string& args, const std::string& fault, const fs::path& log, long fsize = 0) {
  return Wait(Spawn(args, fault, fsize, log));
}

// A scratch folder with an uninterrupted reference run in base/straight.
class TrainRunFolderCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    base_ = ScratchRoot() / ("bpql_cli_run_" + std::to_string(getpid()) + "_" +
                                         ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(base_);
    fs::create_directories(base_);
    ASSERT_EQ(RunCli("train " + kTiny + " --out " + (base_ / "straight").string(), "", base_ / "log"), 0) << ReadFile(base_ / "log");
    straight_ = ComparableTree(base_ / "straight");
    straight_bytes_ = Tree(base_ / "straight");
  }
  void TearDown() override { fs::remove_all(base_); }
  fs::path base_;
  std::map<std::string, std::string> straight_;        // compared with other runs (ComparableTree)
  std::map<std::string, std::string> straight_bytes_;  // compared with itself, after a refusal
};

// A kill (_exit(137), as kill -9) at each step of a resume-point save, a checkpoint save, a
// CSV row, a TensorBoard record (cut in half) and the start of a run, then --resume: the
// finished folder is byte-identical to the uninterrupted run's (eval.csv, losses.csv,
// config.json, checkpoint/, resume/), its events the same steps, tags and values.
TEST_F(TrainRunFolderCliTest, AKillAtEverySavePointThenResumeGivesTheUninterruptedRun) {
  const fs::path dir = base_ / "run", log = base_ / "log";
  for (const char* point : {"config-written", "file:1", "file:3", "file:8", "file:15", "file:24", "checkpoint-staged:1",
                            "checkpoint-swapped:1", "checkpoint-staged:3", "checkpoint-swapped:2", "resume-staged:1",
                            "resume-swapped:1", "resume-staged:2", "resume-swapped:2", "csv-row:1", "csv-row:5",
                            "csv-row:8", "event-record:1", "event-record:4", "event-record:9"}) {
    fs::remove_all(dir);
    ASSERT_EQ(RunCli("train " + kTiny + " --out " + dir.string(), point, log), 137) << point << ": " << ReadFile(log);
    ASSERT_EQ(RunCli("train --quiet --resume " + dir.string(), "", log), 0) << point << ": " << ReadFile(log);
    EXPECT_EQ(Differences(straight_, ComparableTree(dir)), "") << point;
  }
  // Killed while a resume rewrites the CSVs, and while it saves: resumed again, still the same.
  fs::remove_all(dir);
  ASSERT_EQ(RunCli("train " + kTiny + " --out " + dir.string(), "resume-swapped:2", log), 137);
  ASSERT_EQ(RunCli("train --quiet --resume " + dir.string(), "resume-csv-rewritten", log), 137);
  ASSERT_EQ(RunCli("train --quiet --resume " + dir.string(), "checkpoint-swapped:1", log), 137);
  ASSERT_EQ(RunCli("train --quiet --resume " + dir.string(), "csv-row:2", log), 137);
  ASSERT_EQ(RunCli("train --quiet --resume " + dir.string(), "", log), 0) << ReadFile(log);
  EXPECT_EQ(Differences(straight_, ComparableTree(dir)), "");
  // Killed right after taking the lock: nothing to resume (said so), and the folder is free
  // for a new run without --overwrite.
  fs::remove_all(dir);
  ASSERT_EQ(RunCli("train " + kTiny + " --out " + dir.string(), "lock-held", log), 137);
  EXPECT_EQ(RunCli("train --quiet --resume " + dir.string(), "", log), 2);
  EXPECT_NE(ReadFile(log).find("config.json"), std::string::npos) << ReadFile(log);
  ASSERT_EQ(RunCli("train " + kTiny + " --out " + dir.string(), "", log), 0) << ReadFile(log);
  EXPECT_EQ(Differences(straight_, ComparableTree(dir)), "");
}

// run_info.json records each launch with the command line as given (the start, then each
// resume), the build and a UTC start time; the other files are the uninterrupted run's.
TEST_F(TrainRunFolderCliTest, RunInfoRecordsEveryLaunchWithItsCommandLine) {
  const fs::path dir = base_ / "run", log = base_ / "log";
  const std::string start = "train " + kTiny + " --out " + dir.string(), resume = "train --quiet --resume " + dir.string();
  ASSERT_EQ(RunCli(start, "resume-swapped:2", log), 137) << ReadFile(log);
  ASSERT_EQ(RunCli(resume, "", log), 0) << ReadFile(log);
  EXPECT_EQ(Differences(straight_, ComparableTree(dir)), "");
  const nlohmann::json info = nlohmann::json::parse(ReadFile(dir / "run_info.json"));
  ASSERT_EQ(info.at("launches").size(), 2u) << info.dump();
  const nlohmann::json &first = info.at("launches")[0], &second = info.at("launches")[1];
  std::vector<std::string> words = {"bpql"};
  for (const std::string& w : Words(start)) words.push_back(w);
  EXPECT_EQ(first.at("kind"), "start");
  EXPECT_EQ(first.at("command_line").get<std::vector<std::string>>(), words);
  words = {"bpql"};
  for (const std::string& w : Words(resume)) words.push_back(w);
  EXPECT_EQ(second.at("kind"), "resume");
  EXPECT_EQ(second.at("command_line").get<std::vector<std::string>>(), words);
  EXPECT_GT(second.at("from_step").get<long>(), 0);
  for (const auto& l : {first, second}) {
    EXPECT_EQ(l.at("version"), "0.1.0");
    EXPECT_EQ(l.at("threads"), 1);
    EXPECT_EQ(l.at("steps"), 600);
    EXPECT_TRUE(std::regex_match(l.at("git_commit").get<std::string>(), std::regex("[0-9a-f]{40}|unknown")));
  }
  EXPECT_LE(first.at("start_time").get<std::string>(), second.at("start_time").get<std::string>());
}

// Resume points by time (--resume-every) besides those after evaluations: with evaluations at
// the end only and a resume point at every episode end (an interval of a microsecond), a kill
// while the second episode's row is written resumes from the first episode's end, not from
// step 0, and the run ends as the uninterrupted one (resume points change nothing of a run;
// only resume/, the last of them, is elsewhere).
TEST_F(TrainRunFolderCliTest, ResumePointsByTimeLoseAtMostTheIntervalOfWork) {
  const fs::path dir = base_ / "run", log = base_ / "log";
  std::string end_only = kTiny;
  end_only.replace(end_only.find("--eval-every 200"), 16, "--eval-every 0");
  const std::string args = "train " + end_only + " --out ";
  ASSERT_EQ(RunCli(args + (base_ / "end-only").string(), "", log), 0) << ReadFile(log);
  // csv-row arrivals: losses 100, episode 200, losses 200, losses 300, episode 400, losses 400,
  // losses 500, episode 600 ... (pendulum's episodes are 200 steps); the 5th is episode 400's.
  ASSERT_EQ(RunCli(args + dir.string() + " --resume-every 0.000001", "csv-row:5", log), 137) << ReadFile(log);
  ASSERT_EQ(RunCli("train --quiet --resume " + dir.string(), "", log), 0) << ReadFile(log);
  const nlohmann::json info = nlohmann::json::parse(ReadFile(dir / "run_info.json"));
  ASSERT_EQ(info.at("launches").size(), 2u) << info.dump();
  EXPECT_EQ(info.at("launches")[1].at("from_step"), 200) << info.dump();
  // The same files but resume/, which holds the last resume point, wherever time put it (here
  // the killed launch's at step 200; the resume, with the default interval, saved no other).
  auto without_resume = [](std::map<std::string, std::string> tree) {
    for (auto it = tree.begin(); it != tree.end();) it = it->first.rfind("resume/", 0) == 0 ? tree.erase(it) : std::next(it);
    return tree;
  };
  EXPECT_EQ(Differences(without_resume(ComparableTree(base_ / "end-only")), without_resume(ComparableTree(dir))), "");
  EXPECT_EQ(nlohmann::json::parse(ReadFile(dir / "resume" / "state.json")).at("state").at("step"), 200);
  // With resume points after evaluations only (--resume-every 0) the same kill loses it all.
  fs::remove_all(dir);
  ASSERT_EQ(RunCli(args + dir.string() + " --resume-every 0", "csv-row:5", log), 137) << ReadFile(log);
  ASSERT_EQ(RunCli("train --quiet --resume " + dir.string(), "", log), 0) << ReadFile(log);
  EXPECT_EQ(nlohmann::json::parse(ReadFile(dir / "run_info.json")).at("launches").back().at("from_step"), 0);
  EXPECT_EQ(Differences(ComparableTree(base_ / "end-only"), ComparableTree(dir)), "");
}

// Kept checkpoints (--checkpoint-every, the best) are saved as checkpoint/ is: a kill while one
// is staged or swapped in, then --resume, gives the uninterrupted run's folder.
TEST_F(TrainRunFolderCliTest, AKillWhileAKeptCheckpointIsSavedResumesToTheUninterruptedRun) {
  const fs::path dir = base_ / "run", log = base_ / "log";
  const std::string args = "train " + kTiny + " --checkpoint-every 400 --out ";
  ASSERT_EQ(RunCli(args + (base_ / "kept").string(), "", log), 0) << ReadFile(log);
  const auto kept = ComparableTree(base_ / "kept");
  EXPECT_TRUE(kept.count("checkpoints/step-400/actor.bin") && kept.count("checkpoints/best/actor.bin"));
  // (Staged: before each kept save goes in; swapped: between the two halves of replacing one,
  // which only a better evaluation's best does here.)
  for (const char* point : {"kept-checkpoint-staged:1", "kept-checkpoint-swapped:1", "kept-checkpoint-staged:2"}) {
    fs::remove_all(dir);
    ASSERT_EQ(RunCli(args + dir.string(), point, log), 137) << point << ": " << ReadFile(log);
    ASSERT_EQ(RunCli("train --quiet --resume " + dir.string(), "", log), 0) << point << ": " << ReadFile(log);
    EXPECT_EQ(Differences(kept, ComparableTree(dir)), "") << point;
  }
}

// A real kill -9 at random moments (three in a row, each after the run has started), then
// --resume: the same folder as the uninterrupted run.
TEST_F(TrainRunFolderCliTest, KillNineAtRandomMomentsThenResumeGivesTheUninterruptedRun) {
  const fs::path dir = base_ / "run", log = base_ / "log";
  std::mt19937 random(static_cast<unsigned>(getpid()));
  std::string args = "train " + kTiny + " --out " + dir.string(), delays;
  for (int round = 0; round < 3; ++round) {
    const pid_t pid = Spawn(args, "", 0, log);
    // The moment is random; waiting for config.json only makes sure the run has started
    // (the property holds for any moment, including after the run has finished).
    while (!fs::exists(dir / "config.json") && waitpid(pid, nullptr, WNOHANG) == 0) usleep(1000);
    const unsigned delay = std::uniform_int_distribution<unsigned>(0, 60000)(random);
    delays += std::to_string(delay) + " us ";
    usleep(delay);
    kill(pid, SIGKILL);
    Wait(pid);
    args = "train --quiet --resume " + dir.string();
  }
  ASSERT_EQ(RunCli(args, "", log), 0) << ReadFile(log) << " (killed after " << delays << ")";
  EXPECT_EQ(Differences(straight_, ComparableTree(dir)), "") << "killed after " << delays;
}

// Issue 29: SIGTERM or SIGINT ends a run as the signal does (status 128 + N), after one line on
// stderr saying that `bpql train --resume DIR` continues it; and it does.
TEST_F(TrainRunFolderCliTest, AnInterruptSaysHowToResumeAndTheResumeFinishesTheRun) {
  for (const int sig : {SIGTERM, SIGINT}) {
    const fs::path dir = base_ / ("run-" + std::to_string(sig)), log = base_ / "log";
    const pid_t pid = Spawn("train " + kTiny + " --out " + dir.string(), "config-written:stop", 0, log);
    int raw = 0;
    ASSERT_EQ(waitpid(pid, &raw, WUNTRACED), pid);  // stopped in the run, its folder locked
    ASSERT_TRUE(WIFSTOPPED(raw));
    kill(pid, sig);
    kill(pid, SIGCONT);
    EXPECT_EQ(Wait(pid), 128 + sig) << ReadFile(log);
    const std::string said = ReadFile(log);
    EXPECT_NE(said.find("bpql train: interrupted; `bpql train --resume " + dir.string() + "` continues the run exactly"),
              std::string::npos)
        << said;
    ASSERT_EQ(RunCli("train --quiet --resume " + dir.string(), "", log), 0) << ReadFile(log);
    EXPECT_EQ(Differences(straight_, ComparableTree(dir)), "");
  }
}

// --out on an existing run is refused (exit 2) unless --overwrite, which leaves no stale file.
TEST_F(TrainRunFolderCliTest, AnExistingRunNeedsOverwrite) {
  const fs::path dir = base_ / "straight";
  CliRun r = Cli("train " + kTiny + " --out " + dir.string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("already holds a run"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--overwrite"), std::string::npos) << r.output;
  EXPECT_EQ(Differences(straight_bytes_, Tree(dir)), "");
  std::ofstream(dir / "checkpoint" / "stale.bin") << "x";
  fs::create_directories(dir / "resume.tmp");
  r = Cli("train " + kTiny + " --overwrite --out " + dir.string());
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(Differences(straight_, ComparableTree(dir)), "");
  EXPECT_FALSE(fs::exists(dir / "resume.tmp"));
}

// While one train holds a run folder, a second train (even with --overwrite) and a --resume
// on it exit with 2 and say so; the first finishes with its files intact.
TEST_F(TrainRunFolderCliTest, ASecondTrainOnTheSameFolderIsRefused) {
  const fs::path dir = base_ / "run", log = base_ / "log";
  const pid_t first = Spawn("train " + kTiny + " --out " + dir.string(), "lock-held:stop", 0, log);
  int raw = 0;
  ASSERT_EQ(waitpid(first, &raw, WUNTRACED), first);
  ASSERT_TRUE(WIFSTOPPED(raw));  // holds the lock, has not written yet
  CliRun r = Cli("train " + kTiny + " --overwrite --out " + dir.string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("is locked"), std::string::npos) << r.output;
  r = Cli("train --quiet --resume " + dir.string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("is locked"), std::string::npos) << r.output;
  kill(first, SIGCONT);
  EXPECT_EQ(Wait(first), 0) << ReadFile(log);
  EXPECT_EQ(Differences(straight_, ComparableTree(dir)), "");
}

// A full disk (a file-size limit) fails with exit 1 and the file named; the previous resume
// point still loads and the resumed run is the uninterrupted one.
TEST_F(TrainRunFolderCliTest, AFullDiskNamesTheFileAndKeepsTheLastResumePoint) {
  const fs::path dir = base_ / "run", log = base_ / "log";
  // 16 KiB: the step-0 resume point and the checkpoints fit, the replay memory of the
  // second resume point (about 27 KB) does not.
  EXPECT_EQ(RunCli("train " + kTiny + " --out " + dir.string(), "", log, 16384), 1) << ReadFile(log);
  const std::string said = ReadFile(log);
  EXPECT_NE(said.find((dir / "resume.tmp" / "replay.bin").string() + ": write failed (File too large)"), std::string::npos)
      << said;
  ASSERT_EQ(RunCli("train --quiet --resume " + dir.string(), "", log), 0) << ReadFile(log);
  EXPECT_EQ(Differences(straight_, ComparableTree(dir)), "");
}

// Damaged resume files are refused with exit 2 and the file named; a non-finite loss stops
// the run with exit 3, naming the step and the quantity.
TEST_F(TrainRunFolderCliTest, DamagedResumeFilesExitTwoAndNonFiniteTrainingExitsThree) {
  const fs::path dir = base_ / "straight", log = base_ / "log";
  std::string bytes = ReadFile(dir / "resume" / "agent" / "actor.bin");
  bytes[bytes.size() / 2] ^= 0x5a;
  std::ofstream(dir / "resume" / "agent" / "actor.bin", std::ios::binary | std::ios::trunc) << bytes;
  CliRun r = Cli("train --quiet --resume " + dir.string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find((dir / "resume" / "agent" / "actor.bin").string() + ": checksum mismatch"), std::string::npos)
      << r.output;
  EXPECT_EQ(RunCli("train " + kTiny + " --out " + (base_ / "nan").string(), "nan-loss:300", log), 3) << ReadFile(log);
  EXPECT_NE(ReadFile(log).find("step 350: the critic loss of update 300 is nan"), std::string::npos) << ReadFile(log);
}

TEST(TrainCommandTest, BadInputExitsWithTwoAndNamesTheOption) {
  CliRun r = Cli("train --algo ppo --out /tmp/x");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--algo"), std::string::npos) << r.output;
  r = Cli("train --steps 10");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--out"), std::string::npos) << r.output;
  r = Cli("train --hidden 64,x --out /tmp/x");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--hidden"), std::string::npos) << r.output;
  // Names are case-insensitive now (hopper is Hopper): an unknown one is refused, named.
  r = Cli("train --env hoper --out /tmp/x");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("unknown environment 'hoper'"), std::string::npos) << r.output;
  r = Cli("train --obs-delay three --out /tmp/x");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("obs-delay"), std::string::npos) << r.output;
  r = Cli("train --threads 3 --out /tmp/x");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("--threads must be 1, 2 or auto, not '3'"), std::string::npos) << r.output;
  r = Cli("train --help");
  EXPECT_EQ(r.status, 0);
  EXPECT_NE(r.output.find("--action-delay"), std::string::npos);
}

// --threads auto takes two threads where the process may use two CPUs (one otherwise) and the
// final line says what was used (AgentTest.TwoThreadUpdatesMatchOneThread checks the updates).
TEST(TrainCommandTest, ThreadsAutoIsReported) {
  const auto dir = std::filesystem::temp_directory_path() / ("bpql_cli_train_auto_" + std::to_string(getpid()));
  const std::string base = "train --env pendulum --algo bpql --obs-delay 2 --steps 300 --warmup 100 "
                           "--update-after 100 --eval-every 300 --eval-episodes 1 --hidden 64 --batch 16 --quiet --out ";
  const CliRun one = Cli(base + dir.string() + "-1 --threads 1");
  const CliRun autos = Cli(base + dir.string() + "-auto --threads auto");
  std::filesystem::remove_all(dir.string() + "-1");
  std::filesystem::remove_all(dir.string() + "-auto");
  ASSERT_EQ(one.status, 0) << one.output;
  ASSERT_EQ(autos.status, 0) << autos.output;
  EXPECT_NE(one.output.find("updates, 1 thread)"), std::string::npos) << one.output;
  const int cpus = bpql::AvailableCpus();
  EXPECT_NE(autos.output.find(cpus >= 2 ? "updates, 2 threads, auto)" : "updates, 1 thread, auto)"), std::string::npos)
      << autos.output;
}

}  // namespace
