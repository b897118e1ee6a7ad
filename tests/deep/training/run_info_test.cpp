#include "bpql/deep/training/run_info.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "bpql/deep/io/event_file.hpp"
#include "bpql/deep/io/run_folder.hpp"
#include "bpql/deep/training/run_files.hpp"
#include "bpql/deep/training/trainer.hpp"
#include "run_folder_files.hpp"
#include "tiny_train_run.hpp"

namespace bpql::deep {
namespace {

namespace fs = std::filesystem;
using bpql::testing::ComparableTree;
using bpql::testing::Differences;
using bpql::testing::ReadFile;
using bpql::testing::Tree;
using bpql::testing::WithoutTimeColumns;

fs::path ScratchRoot() {
  std::error_code ec;
  if (fs::is_directory("/dev/shm", ec) && access("/dev/shm", W_OK) == 0) return "/dev/shm";
  return fs::temp_directory_path();
}

class RunInfoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    base_ = ScratchRoot() / ("bpql_run_info_" + std::to_string(getpid()) + "_" +
                             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(base_);
  }
  void TearDown() override { fs::remove_all(base_); }
  fs::path base_;
};

void WriteFile(const fs::path& path, const std::string& text) { std::ofstream(path, std::ios::binary | std::ios::trunc) << text; }

std::vector<std::vector<std::string>> CsvRows(const fs::path& path) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(ReadFile(path));
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> fields;
    std::istringstream f(line);
    for (std::string x; std::getline(f, x, ',');) fields.push_back(x);
    rows.push_back(fields);
  }
  return rows;
}

TEST(RunInfoFormatTest, TimestampsAreUtcIso8601) {
  using std::chrono::system_clock;
  EXPECT_EQ(UtcTimestamp(system_clock::from_time_t(0)), "1970-01-01T00:00:00Z");
  EXPECT_EQ(UtcTimestamp(system_clock::from_time_t(1797000000)), "2026-12-11T14:40:00Z");
  EXPECT_EQ(UtcTimestamp(system_clock::from_time_t(951782400 + 86399)), "2000-02-29T23:59:59Z");
}

// A fresh run records its launch; each resume appends its own (command line, build, start
// time, threads, the step it started from), and the rest of the folder is the uninterrupted
// run's.
TEST_F(RunInfoTest, AFreshRunRecordsItsLaunchAndEachResumeAppendsItsOwn) {
  TrainConfig straight = bpql::testing::TinyTrainRun(base_ / "straight");
  TrainResult r;
  ASSERT_TRUE(Train(straight, &r).ok());
  TrainConfig c = bpql::testing::TinyTrainRun(base_ / "run");
  c.steps = 450;
  c.command_line = {"bpql", "train", "--steps", "450", "--out", "run dir with spaces"};
  const std::string before = UtcTimestamp(std::chrono::system_clock::now());
  ASSERT_TRUE(Train(c, &r).ok());
  std::vector<RunLaunch> launches;
  ASSERT_TRUE(ReadRunInfo((base_ / "run" / "run_info.json").string(), &launches).ok());
  ASSERT_EQ(launches.size(), 1u);
  EXPECT_EQ(launches[0].kind, "start");
  EXPECT_EQ(launches[0].command_line, c.command_line);
  EXPECT_EQ(launches[0].version, BuildVersion());
  EXPECT_EQ(launches[0].commit, BuildCommit());
  EXPECT_GE(launches[0].start_time, before);  // ISO 8601 UTC sorts as text
  EXPECT_LE(launches[0].start_time, UtcTimestamp(std::chrono::system_clock::now()));
  EXPECT_EQ(launches[0].threads, 1);
  EXPECT_EQ(launches[0].from_step, 0);
  EXPECT_EQ(launches[0].steps, 450);
  const nlohmann::json state = nlohmann::json::parse(ReadFile(base_ / "run" / "resume" / "state.json"));
  const long point = state.at("state").at("step").get<long>();
  ASSERT_GT(point, 0);
  ResumeOptions options;
  options.steps = 600;
  options.command_line = {"bpql", "train", "--resume", "run"};
  ASSERT_TRUE(ResumeTraining((base_ / "run").string(), options, &r).ok());
  ASSERT_TRUE(ReadRunInfo((base_ / "run" / "run_info.json").string(), &launches).ok());
  ASSERT_EQ(launches.size(), 2u);
  EXPECT_EQ(launches[0].command_line, c.command_line);  // the first launch is kept as it was
  EXPECT_EQ(launches[1].kind, "resume");
  EXPECT_EQ(launches[1].command_line, options.command_line);
  EXPECT_EQ(launches[1].from_step, point);
  EXPECT_EQ(launches[1].steps, 600);
  EXPECT_GE(launches[1].start_time, launches[0].start_time);
  EXPECT_EQ(Differences(ComparableTree(base_ / "straight"), ComparableTree(base_ / "run")), "");
  // A run from the library has no command line: null.
  EXPECT_NE(ReadFile(base_ / "straight" / "run_info.json").find("\"command_line\": null"), std::string::npos);
}

// A run_info.json that does not read is refused on --resume, naming the file, and the folder
// is left as it was.
TEST_F(RunInfoTest, ADamagedRunInfoIsRefusedBeforeAnythingChanges) {
  TrainConfig c = bpql::testing::TinyTrainRun(base_ / "run");
  c.steps = 450;
  TrainResult r;
  ASSERT_TRUE(Train(c, &r).ok());
  for (const std::string& bad : {std::string("{\"format\": \"bpql-run-info 1\", \"launches\": []}"), std::string("{"),
                                 std::string("{\"format\": \"bpql-run-info 1\", \"launches\": [{\"kind\": \"start\"}]}")}) {
    WriteFile(base_ / "run" / "run_info.json", bad);
    const auto before = Tree(base_ / "run");
    const Status s = ResumeTraining((base_ / "run").string(), 600, false, &r);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(s.message().find((base_ / "run" / "run_info.json").string()), std::string::npos) << s.message();
    EXPECT_EQ(Differences(before, Tree(base_ / "run")), "") << bad;
  }
  // A resume refused for a damaged resume point leaves the finished run's summary too.
  fs::remove(base_ / "run" / "run_info.json");
  ASSERT_TRUE(fs::exists(base_ / "run" / "run_summary.json"));
  std::string state = ReadFile(base_ / "run" / "resume" / "state.json");
  state[state.size() / 2] ^= 0x10;
  WriteFile(base_ / "run" / "resume" / "state.json", state);
  const auto before = Tree(base_ / "run");
  EXPECT_EQ(ResumeTraining((base_ / "run").string(), 600, false, &r).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(Differences(before, Tree(base_ / "run")), "");
}

// episodes.csv: a row per training episode, whose steps add up (each length is the distance to
// the previous episode's end), whose returns are those losses.csv averages per interval, and
// whose wall times do not decrease and end within the run's; run_summary.json sums the run.
TEST_F(RunInfoTest, EpisodesAndTheRunSummaryAgreeWithTheRunsOtherRecords) {
  TrainConfig c = bpql::testing::TinyTrainRun(base_ / "run");
  c.steps = 1000;
  c.log_every = 250;
  TrainResult r;
  ASSERT_TRUE(Train(c, &r).ok());
  const auto episodes = CsvRows(base_ / "run" / "episodes.csv");
  ASSERT_GE(episodes.size(), 5u);
  EXPECT_EQ(episodes[0], (std::vector<std::string>{"step", "return", "length", "wall_time_s"}));
  long previous = 0;
  double previous_wall = 0;
  for (std::size_t i = 1; i < episodes.size(); ++i) {
    ASSERT_EQ(episodes[i].size(), 4u);
    const long step = std::stol(episodes[i][0]), length = std::stol(episodes[i][2]);
    EXPECT_EQ(length, step - previous) << "row " << i;
    EXPECT_GT(length, 0);
    const double wall = std::stod(episodes[i][3]);
    EXPECT_GE(wall, previous_wall);
    previous = step;
    previous_wall = wall;
  }
  // losses.csv's train_return is the mean return of the episodes ended in its interval; both
  // are printed to 6 significant digits, so they agree to 1e-5 relative.
  const auto losses = CsvRows(base_ / "run" / "losses.csv");
  ASSERT_EQ(losses[0].size(), 10u);
  EXPECT_EQ(losses[0][8], "wall_time_s");
  EXPECT_EQ(losses[0][9], "steps_per_second");
  std::size_t e = 1;
  long compared = 0;
  for (std::size_t i = 1; i < losses.size(); ++i) {
    const long step = std::stol(losses[i][0]);
    double sum = 0;
    long n = 0;
    for (; e < episodes.size() && std::stol(episodes[e][0]) <= step; ++e, ++n) sum += std::stod(episodes[e][1]);
    EXPECT_EQ(std::stol(losses[i][6]), n) << "row " << i;
    if (n > 0) {
      const double mean = sum / static_cast<double>(n), logged = std::stod(losses[i][7]);
      EXPECT_NEAR(logged, mean, 1e-5 * std::abs(mean)) << "row " << i;
      ++compared;
    }
    const double wall = std::stod(losses[i][8]), rate = std::stod(losses[i][9]);
    EXPECT_GE(wall, 0);
    // The rate is step / wall time before the wall time is rounded to the millisecond.
    if (wall > 0.01) {
      EXPECT_NEAR(rate, static_cast<double>(step) / wall, 0.05 + rate * 0.0006 / wall) << "row " << i;
    }
  }
  EXPECT_GE(compared, 3);
  const nlohmann::json summary = nlohmann::json::parse(ReadFile(base_ / "run" / "run_summary.json"));
  EXPECT_EQ(summary.at("format"), "bpql-run-summary 1");
  EXPECT_EQ(summary.at("steps"), 1000);
  EXPECT_EQ(summary.at("updates"), r.updates);
  EXPECT_EQ(summary.at("episodes").get<std::size_t>(), episodes.size() - 1);
  EXPECT_EQ(summary.at("final_eval").at("step"), 1000);
  EXPECT_EQ(summary.at("final_eval").at("mean").get<double>(), r.evals.back().mean);
  EXPECT_EQ(summary.at("final_eval").at("std").get<double>(), r.evals.back().std);
  ASSERT_GE(r.evals.size(), 3u);
  const std::size_t n = r.evals.size();
  EXPECT_EQ(summary.at("last3_count"), 3);
  EXPECT_NEAR(summary.at("last3_mean").get<double>(), (r.evals[n - 3].mean + r.evals[n - 2].mean + r.evals[n - 1].mean) / 3,
              1e-12 * std::abs(r.evals[n - 1].mean));
  const double wall = summary.at("wall_time_s").get<double>();
  EXPECT_NEAR(wall, r.wall_time_s, 5e-4);
  EXPECT_GE(wall + 5e-4, previous_wall);
  EXPECT_NEAR(summary.at("steps_per_second").get<double>(), 1000.0 / r.wall_time_s, 0.05 + 1e-3 * 1000.0 / r.wall_time_s);
  EXPECT_FALSE(summary.contains("wall_time_from_step"));
  // A resume removes the summary of the finished run before going on: one stopped by a
  // diverged update leaves none.
  SetFaultPointForTesting("nan-loss:1");
  const Status s = ResumeTraining((base_ / "run").string(), 1400, false, &r);
  SetFaultPointForTesting("");
  EXPECT_EQ(s.code(), StatusCode::kNonFinite) << s.message();
  EXPECT_FALSE(fs::exists(base_ / "run" / "run_summary.json"));
}

// The wall time goes on across a resume: the resumed rows continue from the resume point's
// wall time (episodes.csv's at its step), never below the rows before it.
TEST_F(RunInfoTest, WallTimeGoesOnFromTheResumePoint) {
  TrainConfig c = bpql::testing::TinyTrainRun(base_ / "run");
  c.steps = 450;
  TrainResult r;
  ASSERT_TRUE(Train(c, &r).ok());
  const auto first = CsvRows(base_ / "run" / "episodes.csv");
  ASSERT_TRUE(ResumeTraining((base_ / "run").string(), 600, false, &r).ok());
  // ComparableTree fails the test where a wall time decreases down a column.
  ComparableTree(base_ / "run");
  const auto all = CsvRows(base_ / "run" / "episodes.csv");
  ASSERT_GT(all.size(), first.size() - 1);
  const nlohmann::json summary = nlohmann::json::parse(ReadFile(base_ / "run" / "run_summary.json"));
  EXPECT_GE(summary.at("wall_time_s").get<double>() + 5e-4, std::stod(all.back()[3]));
  EXPECT_NEAR(r.wall_time_s, summary.at("wall_time_s").get<double>(), 5e-4);
  EXPECT_GT(r.wall_time_s, r.seconds);  // the resume's own time plus the run's before it
}

// A run folder of an earlier build (losses.csv of eight columns, no episodes.csv, no
// run_info.json) resumes in its own format: it ends as the earlier build's uninterrupted run
// would (the straight run here, whose losses.csv loses its wall-time columns), plus
// run_info.json with the resume's entry, run_summary.json and TensorBoard events from the
// resume point on. A folder with wall-time columns but no episodes.csv is refused. (Checked
// once by hand against the earlier binary itself: its folders are these files byte for byte.)
TEST_F(RunInfoTest, ARunFolderOfAnEarlierBuildResumesInItsOwnFormat) {
  TrainResult r;
  ASSERT_TRUE(Train(bpql::testing::TinyTrainRun(base_ / "straight"), &r).ok());
  TrainConfig c = bpql::testing::TinyTrainRun(base_ / "old");
  c.steps = 450;
  ASSERT_TRUE(Train(c, &r).ok());
  const fs::path old = base_ / "old";
  const std::string old_losses = WithoutTimeColumns("losses.csv", ReadFile(old / "losses.csv"), {"wall_time_s", "steps_per_second"});
  ASSERT_EQ(old_losses.substr(0, old_losses.find('\n')), "step,critic_loss,actor_loss,alpha,entropy,model_loss,episodes,train_return");
  fs::remove(old / "episodes.csv");
  fs::remove(old / "run_info.json");
  fs::remove(old / "run_summary.json");
  fs::remove(old / kEventFileName);  // nor TensorBoard's events
  // Wall-time columns without episodes.csv: refused, named.
  Status s = ResumeTraining(old.string(), 600, false, &r);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find((old / "episodes.csv").string() + ": missing"), std::string::npos) << s.message();
  WriteFile(old / "losses.csv", old_losses);
  const long point = nlohmann::json::parse(ReadFile(old / "resume" / "state.json")).at("state").at("step").get<long>();
  s = ResumeTraining(old.string(), 600, false, &r);
  ASSERT_TRUE(s.ok()) << s.message();
  auto expected = Tree(base_ / "straight");
  auto got = Tree(old);
  expected["losses.csv"] = WithoutTimeColumns("losses.csv", expected["losses.csv"], {"wall_time_s", "steps_per_second"});
  for (const char* time_varying : {"episodes.csv", "run_info.json", "run_summary.json"}) expected.erase(time_varying);
  std::vector<RunLaunch> launches;
  ASSERT_TRUE(ReadRunInfo((old / "run_info.json").string(), &launches).ok());
  ASSERT_EQ(launches.size(), 1u);
  EXPECT_EQ(launches[0].kind, "resume");
  EXPECT_EQ(launches[0].from_step, point);
  const nlohmann::json summary = nlohmann::json::parse(got.at("run_summary.json"));
  EXPECT_EQ(summary.at("wall_time_from_step"), point);
  EXPECT_EQ(summary.at("final_eval").at("mean").get<double>(), r.evals.back().mean);
  got.erase("run_info.json");
  got.erase("run_summary.json");
  // The resume starts an event file at its resume point: only the steps after it.
  std::vector<EventScalar> events;
  std::string kept;
  ASSERT_TRUE(ReadEventFile("events", got.at(kEventFileName), std::numeric_limits<long>::max(), &events, &kept).ok());
  ASSERT_FALSE(events.empty());
  for (const EventScalar& e : events) EXPECT_GT(e.step, point) << e.tag;
  got.erase(kEventFileName);
  expected.erase(kEventFileName);
  EXPECT_EQ(Differences(expected, got), "");  // no episodes.csv started half way, among the rest
}

}  // namespace
}  // namespace bpql::deep
