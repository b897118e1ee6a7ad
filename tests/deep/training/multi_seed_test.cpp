// Experiments over seeds: the seed list and the runs (the statistics: seed_statistics_test.cpp):
// each seed's folder byte-identical to a single run, resumed experiments byte-identical to
// uninterrupted ones, refusals.
#include "bpql/deep/training/multi_seed.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "bpql/deep/training/run_files.hpp"
#include "run_folder_files.hpp"
#include "tiny_train_run.hpp"

namespace bpql::deep {
namespace {

namespace fs = std::filesystem;
using bpql::testing::Differences;
using bpql::testing::ReadFile;
using bpql::testing::ComparableTree;
using bpql::testing::Tree;

TEST(MultiSeedTest, SeedListsAreParsedOrRefusedNamingTheEntry) {
  std::vector<std::uint64_t> seeds;
  ASSERT_TRUE(ParseSeedList("3,0,17", "--seeds", &seeds).ok());
  EXPECT_EQ(seeds, (std::vector<std::uint64_t>{3, 0, 17}));
  ASSERT_TRUE(ParseSeedList("9223372036854775807", "--seeds", &seeds).ok());
  struct Bad {
    const char* text;
    const char* says;
  };
  for (const Bad& b : {Bad{"", "empty"}, Bad{"1,,2", "'1,,2' has an empty entry"}, Bad{"1,", "empty entry"},
                       Bad{"-1", "'-1' is not an integer"}, Bad{"1.5", "'1.5' is not an integer"},
                       Bad{"x", "'x' is not an integer"}, Bad{" 1", "' 1' is not"},
                       Bad{"9223372036854775808", "is not an integer in [0, 2^63)"},
                       Bad{"99999999999999999999999", "is not an integer"}, Bad{"1,2,1", "seed 1 is given twice"}}) {
    const Status s = ParseSeedList(b.text, "--seeds", &seeds);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << b.text;
    EXPECT_NE(s.message().find(b.says), std::string::npos) << s.message();
    EXPECT_EQ(s.message().rfind("--seeds: ", 0), 0u) << s.message();
    EXPECT_EQ(s.message().find('\n'), std::string::npos);
  }
}

class MultiSeedRunTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // tmpfs where there is one: every file of a run folder is fsynced, which nothing here needs.
    std::error_code ec;
    const fs::path root = fs::is_directory("/dev/shm", ec) && access("/dev/shm", W_OK) == 0 ? fs::path("/dev/shm")
                                                                                            : fs::temp_directory_path();
    base_ = root /
            ("bpql_multi_seed_" + std::to_string(getpid()) + "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(base_);
  }
  void TearDown() override { fs::remove_all(base_); }

  // A run of a few hundred steps with three evaluations and a resume point after the first
  // two (the deep tests' tiny run, tests/tiny_train_run.hpp; about 0.1 s).
  static TrainConfig Tiny(const fs::path& dir) {
    TrainConfig c = bpql::testing::TinyTrainRun(dir);
    c.agent.model_hidden = {16, 16};
    return c;
  }
  fs::path base_;
};

// Each seed's folder holds exactly the files of the single run with that seed (two jobs at
// once), and the summary holds the statistics of their eval.csv.
TEST_F(MultiSeedRunTest, EachSeedIsTheSingleRunAndTheSummaryIsItsStatistics) {
  const std::vector<std::uint64_t> seeds = {4, 0, 7};
  MultiSeedOptions options;
  options.jobs = 2;
  std::vector<std::string> lines;
  options.report = [&](const std::string& line) { lines.push_back(line); };
  std::vector<SeedOutcome> outcomes;
  const Status s = TrainSeeds(Tiny(base_ / "exp"), seeds, options, &outcomes);
  ASSERT_TRUE(s.ok()) << s.message();
  ASSERT_EQ(outcomes.size(), 3u);
  EXPECT_EQ(lines.size(), 3u);
  std::vector<double> finals, last3;
  for (std::size_t i = 0; i < seeds.size(); ++i) {
    EXPECT_EQ(outcomes[i].seed, seeds[i]);
    TrainConfig single = Tiny(base_ / ("single-" + std::to_string(seeds[i])));
    single.seed = seeds[i];
    TrainResult r;
    ASSERT_TRUE(Train(single, &r).ok());
    const fs::path mine = SeedFolder((base_ / "exp").string(), seeds[i]);
    EXPECT_EQ(mine.filename().string(), "seed-" + std::to_string(seeds[i]));
    EXPECT_EQ(Differences(ComparableTree(mine), ComparableTree(single.run_dir)), "") << seeds[i];
    EXPECT_FALSE(ReadFile(mine / "eval.csv").empty());
    // The summary is made of eval.csv's numbers (as written, not the run's doubles).
    std::vector<EvalPoint> rows;
    ASSERT_TRUE(ReadEvalCsv(single.run_dir + "/eval.csv", &rows).ok());
    ASSERT_EQ(rows.size(), 3u);
    finals.push_back(rows.back().mean);
    last3.push_back((rows[0].mean + rows[1].mean + rows[2].mean) / 3);
  }
  const SeedStatistic f = SummarizeValues(finals), l = SummarizeValues(last3);
  std::ifstream in(base_ / "exp" / "summary.json");
  const nlohmann::json doc = nlohmann::json::parse(in);
  EXPECT_EQ(doc.at("n"), 3);
  EXPECT_EQ(doc.at("seeds").at(0).at("seed"), 4);
  EXPECT_EQ(doc.at("seeds").at(2).at("final_eval").get<double>(), finals[2]);
  EXPECT_NEAR(doc.at("seeds").at(1).at("last3_mean").get<double>(), last3[1], 1e-9);
  EXPECT_EQ(doc.at("final_eval").at("mean").get<double>(), f.mean);
  EXPECT_EQ(doc.at("final_eval").at("std").get<double>(), f.std);
  EXPECT_NEAR(doc.at("last3_mean").at("ci95").at(1).get<double>(), l.mean + 4.302653 * l.std / std::sqrt(3.0), 1e-3);
  // Tidy: a row per seed with numbers only, and the statistics in their own file.
  const std::string csv = ReadFile(base_ / "exp" / "summary.csv");
  EXPECT_EQ(csv.rfind("seed,final_step,final_eval,last3_mean,last3_count\n4,600,", 0), 0u) << csv;
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 3) << csv;
  EXPECT_EQ(csv.find_first_not_of("0123456789.,-e\n", csv.find('\n')), std::string::npos) << csv;
  const std::string statistics = ReadFile(base_ / "exp" / "summary_statistics.csv");
  EXPECT_EQ(statistics, fmt::format("quantity,n,mean,std,t_quantile,ci95_low,ci95_high\n"
                                    "final_eval,3,{},{},{},{},{}\nlast3_mean,3,{},{},{},{},{}\n",
                                    f.mean, f.std, f.t, f.ci_low, f.ci_high, l.mean, l.std, l.t, l.ci_low, l.ci_high));
  TrainConfig stored;
  std::vector<std::uint64_t> stored_seeds;
  ASSERT_TRUE(ReadExperiment((base_ / "exp").string(), &stored, &stored_seeds).ok());
  EXPECT_EQ(stored_seeds, seeds);
  EXPECT_EQ(TrainConfigToJson(stored), TrainConfigToJson([&] {
              TrainConfig c = Tiny(base_ / "exp");
              c.seed = 4;
              return c;
            }()));
}

// One seed: the summary says there is no interval.
TEST_F(MultiSeedRunTest, OneSeedHasNoInterval) {
  ASSERT_TRUE(TrainSeeds(Tiny(base_), {3}, MultiSeedOptions(), nullptr).ok());
  const std::string csv = ReadFile(base_ / "summary.csv");
  EXPECT_EQ(csv.find('#'), std::string::npos) << csv;  // no comment line for a CSV reader to take as a row
  const std::string statistics = ReadFile(base_ / "summary_statistics.csv");
  EXPECT_NE(statistics.find("\nfinal_eval,1,"), std::string::npos) << statistics;
  EXPECT_NE(statistics.find(",,,,\nlast3_mean,1,"), std::string::npos) << statistics;  // std, t and the interval empty
  std::ifstream in(base_ / "summary.json");
  const nlohmann::json doc = nlohmann::json::parse(in);
  EXPECT_TRUE(doc.at("final_eval").at("ci95").is_null());
  EXPECT_TRUE(doc.at("final_eval").at("std").is_null());
  EXPECT_NE(doc.at("note").get<std::string>().find("one seed"), std::string::npos);
}

// An experiment is never overwritten silently; bad job counts are refused before anything is written.
TEST_F(MultiSeedRunTest, RefusesExistingExperimentsAndBadJobs) {
  const TrainConfig c = Tiny(base_);
  MultiSeedOptions zero;
  zero.jobs = 0;
  EXPECT_EQ(TrainSeeds(c, {0, 1}, zero, nullptr).message(), "--jobs: 0 is not >= 1");
  TrainConfig two = c;
  two.agent.threads = 2;
  MultiSeedOptions jobs2;
  jobs2.jobs = 2;
  const Status t = TrainSeeds(two, {0, 1}, jobs2, nullptr);
  EXPECT_EQ(t.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(t.message().find("--threads 2 with --jobs 2"), std::string::npos) << t.message();
  EXPECT_EQ(TrainSeeds(c, {}, jobs2, nullptr).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(TrainSeeds(c, {1, 1}, jobs2, nullptr).code(), StatusCode::kInvalidArgument);
  EXPECT_FALSE(fs::exists(base_));
  ASSERT_TRUE(TrainSeeds(c, {0, 1}, jobs2, nullptr).ok());
  const auto before = Tree(base_);
  const Status again = TrainSeeds(c, {0, 2}, jobs2, nullptr);
  EXPECT_EQ(again.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(again.message().find("already holds an experiment"), std::string::npos) << again.message();
  EXPECT_NE(again.message().find("seeds.json"), std::string::npos) << again.message();
  EXPECT_EQ(Differences(before, Tree(base_)), "");
  // A single run's folder is not an experiment's either.
  TrainResult r;
  ASSERT_TRUE(Train(Tiny(base_ / "single"), &r).ok());
  EXPECT_EQ(TrainSeeds(Tiny(base_ / "single"), {0}, jobs2, nullptr).code(), StatusCode::kInvalidArgument);
  // --overwrite replaces the experiment: seed 1's run files go, seed 2's come.
  TrainConfig o = c;
  o.overwrite = true;
  ASSERT_TRUE(TrainSeeds(o, {0, 2}, jobs2, nullptr).ok());
  EXPECT_FALSE(fs::exists(base_ / "seed-1" / "eval.csv"));
  EXPECT_TRUE(fs::exists(base_ / "seed-2" / "eval.csv"));
  std::vector<std::uint64_t> seeds;
  TrainConfig stored;
  ASSERT_TRUE(ReadExperiment(base_.string(), &stored, &seeds).ok());
  EXPECT_EQ(seeds, (std::vector<std::uint64_t>{0, 2}));
}

// A damaged seeds.json is refused with one line naming it, whatever type the damage gave its
// keys (found by fuzz/experiment_fuzz.cpp: a "format" that is not a string threw).
TEST_F(MultiSeedRunTest, DamagedExperimentFilesAreRefusedNamingThem) {
  fs::create_directories(base_ / "bad");
  const std::string path = (base_ / "bad" / "seeds.json").string();
  for (const char* bad : {R"({"format": false, "seeds": [0], "settings": {}})",
                          R"({"format": ["bpql-seeds 1"], "seeds": [0], "settings": {}})",
                          R"({"format": "bpql-seeds 1", "seeds": [0, -1], "settings": {}})",
                          R"({"format": "bpql-seeds 1", "seeds": "0,1", "settings": {}})",
                          R"({"format": "bpql-seeds 1", "seeds": [0], "settings": []})",
                          R"({"format": "bpql-seeds 1", "seeds": [0], "settings": {"gamma": "0.99"}})",
                          R"({"format": "bpql-seeds 1", "seeds": [0], "settings": {"steps": -5}})",
                          "[1, 2", "\x01\xff"}) {
    std::ofstream(path, std::ios::trunc) << bad;
    TrainConfig config;
    std::vector<std::uint64_t> seeds;
    const Status s = ReadExperiment((base_ / "bad").string(), &config, &seeds);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << bad;
    EXPECT_EQ(s.message().rfind(path + ": ", 0), 0u) << s.message();
    EXPECT_EQ(s.message().find('\n'), std::string::npos) << s.message();
  }
}

// Resuming an experiment with one seed complete, one half done (a shorter run of its own: a
// resume point mid-way and an eval.csv that ends early) and one never started ends with the
// files of the uninterrupted experiment; the complete seed is not touched.
TEST_F(MultiSeedRunTest, ResumeFinishesTheSeedsThatAreNotComplete) {
  MultiSeedOptions options;
  options.jobs = 2;
  ASSERT_TRUE(TrainSeeds(Tiny(base_ / "straight"), {0, 1, 2}, options, nullptr).ok());
  const std::string dir = (base_ / "resumed").string();
  ASSERT_TRUE(TrainSeeds(Tiny(dir), {0, 1, 2}, options, nullptr).ok());
  // Seed 1 half done: the run stopped in the middle (its first 500 steps, resumed at 398 of 600).
  TrainConfig half = Tiny(SeedFolder(dir, 1));
  half.seed = 1;
  half.steps = 500;
  half.overwrite = true;
  TrainResult r;
  ASSERT_TRUE(Train(half, &r).ok());
  // Seed 2 never started; the summary of the earlier run gone as a kill before it would leave it.
  fs::remove_all(SeedFolder(dir, 2));
  fs::remove(base_ / "resumed" / "summary.csv");
  const auto complete_before = fs::last_write_time(fs::path(SeedFolder(dir, 0)) / "eval.csv");
  std::vector<std::string> lines;
  options.report = [&](const std::string& line) { lines.push_back(line); };
  std::vector<SeedOutcome> outcomes;
  ResumeOptions resume;
  resume.steps = 0;
  const Status s = ResumeSeeds(dir, resume, options, &outcomes);
  ASSERT_TRUE(s.ok()) << s.message();
  ASSERT_EQ(outcomes.size(), 3u);
  EXPECT_TRUE(outcomes[0].was_complete);
  EXPECT_TRUE(outcomes[1].resumed);
  EXPECT_FALSE(outcomes[2].resumed || outcomes[2].was_complete);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_NE(lines[0].find("seed 0 complete already"), std::string::npos) << lines[0];
  EXPECT_EQ(fs::last_write_time(fs::path(SeedFolder(dir, 0)) / "eval.csv"), complete_before);
  EXPECT_EQ(Differences(ComparableTree(base_ / "straight"), ComparableTree(dir)), "");
  // Everything complete: a resume touches no seed and writes the same summary again.
  ASSERT_TRUE(ResumeSeeds(dir, resume, options, &outcomes).ok());
  for (const SeedOutcome& o : outcomes) EXPECT_TRUE(o.was_complete);
  EXPECT_EQ(Differences(ComparableTree(base_ / "straight"), ComparableTree(dir)), "");
}

// An exception on a worker thread does not end the process there: it reaches the caller once
// every run has ended (here one thrown by the report callback of each finished seed).
TEST_F(MultiSeedRunTest, AnExceptionOfARunReachesTheCaller) {
  MultiSeedOptions options;
  options.jobs = 2;
  options.report = [](const std::string& line) { throw std::runtime_error("report: " + line); };
  EXPECT_THROW((void)TrainSeeds(Tiny(base_), {0, 1}, options, nullptr), std::runtime_error);
  EXPECT_TRUE(fs::exists(base_ / "seed-0" / "eval.csv"));
  EXPECT_TRUE(fs::exists(base_ / "seed-1" / "eval.csv"));
}

// A seed folder whose settings are not the experiment's is refused, named, and not touched.
TEST_F(MultiSeedRunTest, ResumeRefusesASeedFolderOfAnotherRun) {
  ASSERT_TRUE(TrainSeeds(Tiny(base_), {0, 1}, MultiSeedOptions(), nullptr).ok());
  TrainConfig other = Tiny(SeedFolder(base_.string(), 1));
  other.seed = 1;
  other.agent.gamma = 0.9f;
  other.overwrite = true;
  TrainResult r;
  ASSERT_TRUE(Train(other, &r).ok());
  const auto before = Tree(base_);
  const Status s = ResumeSeeds(base_.string(), ResumeOptions(), MultiSeedOptions(), nullptr);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("seed-1/config.json: its settings are not the experiment's"), std::string::npos)
      << s.message();
  EXPECT_EQ(Differences(before, Tree(base_)), "");
}

// The curve over seeds: at each step the statistic of the seeds' evaluations.
TEST_F(MultiSeedRunTest, SeedCurveIsTheStatisticAtEachStep) {
  MultiSeedOptions options;
  options.jobs = 2;
  ASSERT_TRUE(TrainSeeds(Tiny(base_), {0, 1}, options, nullptr).ok());
  std::vector<SeedCurvePoint> curve;
  int n = 0;
  ASSERT_TRUE(ReadSeedCurve(base_.string(), &curve, &n).ok());
  EXPECT_EQ(n, 2);
  ASSERT_EQ(curve.size(), 3u);
  std::vector<EvalPoint> a, b;
  ASSERT_TRUE(ReadEvalCsv((base_ / "seed-0" / "eval.csv").string(), &a).ok());
  ASSERT_TRUE(ReadEvalCsv((base_ / "seed-1" / "eval.csv").string(), &b).ok());
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(curve[k].step, a[k].step);
    EXPECT_DOUBLE_EQ(curve[k].stat.mean, (a[k].mean + b[k].mean) / 2);
    EXPECT_NEAR(curve[k].stat.ci_high - curve[k].stat.mean, 12.7062 * std::abs(a[k].mean - b[k].mean) / 2, 1e-2);
  }
}

}  // namespace
}  // namespace bpql::deep
