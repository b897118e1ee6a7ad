#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <gtest/gtest.h>

#include "cli_run.hpp"

namespace {

using bpql::testing::Cli;
using bpql::testing::CliRun;

TEST(PlotCommandTest, DrawsCurvesOfRunFoldersAsPng) {
  const auto base = std::filesystem::temp_directory_path() / ("bpql_cli_plot_" + std::to_string(getpid()));
  for (const char* algo : {"bpql", "normal-sac"}) {
    const CliRun r = Cli(std::string("train --algo ") + algo + " --obs-delay 2 --steps 200 --warmup 50 "
                         "--update-after 50 --eval-every 100 --eval-episodes 1 --hidden 8 --batch 8 --quiet --out " +
                         (base / algo).string());
    ASSERT_EQ(r.status, 0) << r.output;
  }
  const auto png = base / "curves.png";
  const CliRun r = Cli("plot --out " + png.string() + " " + (base / "bpql").string() + " " + (base / "normal-sac").string());
  ASSERT_EQ(r.status, 0) << r.output;
  FILE* f = std::fopen(png.string().c_str(), "rb");
  ASSERT_NE(f, nullptr);
  unsigned char magic[4] = {0, 0, 0, 0};
  EXPECT_EQ(std::fread(magic, 1, 4, f), 4u);
  std::fclose(f);
  EXPECT_EQ(magic[1], 'P');
  EXPECT_EQ(magic[2], 'N');
  EXPECT_EQ(magic[3], 'G');
  const CliRun bad = Cli("plot " + (base / "missing").string());
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.output.find("missing"), std::string::npos) << bad.output;
  std::filesystem::remove_all(base);
}

// A folder that looks like a run: plot reads only its eval.csv, and config.json's number of
// evaluation episodes (for the default band, the 95% interval).
std::filesystem::path FakeRun(const std::filesystem::path& dir, const std::string& csv) {
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "eval.csv") << csv;
  std::ofstream(dir / "config.json") << R"({"eval_episodes": 5})";
  return dir;
}

class PlotInputCommandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    base_ = std::filesystem::temp_directory_path() /
            ("bpql_plot_" + std::to_string(getpid()) + "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(base_);
    std::filesystem::create_directories(base_);
  }
  void TearDown() override { std::filesystem::remove_all(base_); }
  std::filesystem::path base_;
  const std::string good_ = "step,mean,std,min,max\n100,-5,1,-6,-4\n200,-3,0.5,-4,-2\n";
};

// No folder name, title or output name reaches gnuplot as code: each of these would run
// `touch PWNED` if it were pasted into the script.
TEST_F(PlotInputCommandTest, NamesNeverReachGnuplotAsCode) {
  const std::string pwned = (base_ / "PWNED").string();
  const auto run = FakeRun(base_ / ("x'.system('touch " + pwned + "').'"), good_);
  const auto run2 = FakeRun(base_ / ("y\".system(\"touch " + pwned + "\").\""), good_);
  const std::string out = (base_ / "q'.system('touch PWNED').'.png").string();
  const CliRun r = Cli("plot --out \"" + out + "\" --title 'a\nsystem(\"touch " + pwned + "\")' \"" + run.string() +
                       "\" '" + run2.string() + "'");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_FALSE(std::filesystem::exists(pwned));
  EXPECT_FALSE(std::filesystem::exists("PWNED"));
  EXPECT_TRUE(std::filesystem::exists(out));
}

// The format comes from the extension; anything else is refused before gnuplot runs.
TEST_F(PlotInputCommandTest, FormatFollowsTheExtension) {
  const auto run = FakeRun(base_ / "run", good_);
  for (const char* ext : {"svg", "pdf", "PNG"}) {
    const std::string out = (base_ / (std::string("c.") + ext)).string();
    const CliRun r = Cli("plot --out " + out + " " + run.string());
    ASSERT_EQ(r.status, 0) << ext << ": " << r.output;
    std::ifstream in(out, std::ios::binary);
    std::string head(5, '\0');
    in.read(head.data(), 5);
    const std::string kind = ext;
    if (kind == "svg") {
      EXPECT_NE(head.find('<'), std::string::npos) << head;
    } else if (kind == "pdf") {
      EXPECT_EQ(head, "%PDF-");
    } else {
      EXPECT_EQ(head.substr(1, 3), "PNG");
    }
  }
  const CliRun txt = Cli("plot --out " + (base_ / "c.txt").string() + " " + run.string());
  EXPECT_EQ(txt.status, 2);
  EXPECT_NE(txt.output.find(".png, .svg or .pdf"), std::string::npos) << txt.output;
}

// Runs averaged by bench/average_runs.py (averaged.json beside eval.csv) are labelled with
// the band they have, the std across the runs; a malformed averaged.json is refused naming it.
TEST_F(PlotInputCommandTest, AveragedRunsSayTheirBandIsAcrossRuns) {
  const auto averaged = FakeRun(base_ / "avg", good_);
  std::ofstream(averaged / "averaged.json") << R"({"format": "bpql-averaged-runs/1", "runs": 3})";
  const auto single = FakeRun(base_ / "one", good_);
  const std::string out = (base_ / "c.svg").string();
  const CliRun r = Cli("plot --out " + out + " " + averaged.string() + " " + single.string());
  ASSERT_EQ(r.status, 0) << r.output;
  std::ifstream in(out);
  const std::string svg((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(svg.find("avg (mean of 3 runs, 95% CI across runs)"), std::string::npos);
  EXPECT_NE(svg.find("one (95% CI over 5 eval episodes)"), std::string::npos);
  EXPECT_EQ(svg.find("avg (95% CI over"), std::string::npos);
  std::filesystem::remove(out);
  const CliRun std_band = Cli("plot --band std --out " + out + " " + averaged.string() + " " + single.string());
  ASSERT_EQ(std_band.status, 0) << std_band.output;
  std::ifstream in_std(out);
  const std::string svg_std((std::istreambuf_iterator<char>(in_std)), std::istreambuf_iterator<char>());
  EXPECT_NE(svg_std.find("avg (mean of 3 runs, \u00b1 std across runs)"), std::string::npos);
  EXPECT_NE(svg_std.find("one (\u00b1 std over its eval episodes)"), std::string::npos);
  std::filesystem::remove(out);
  for (const char* bad : {R"({"format": "bpql-averaged-runs/1", "runs": 0})", R"({"runs": 3})", "{",
                          R"({"format": false, "runs": 3})", R"({"format": ["bpql-averaged-runs/1"], "runs": 3})"}) {
    std::ofstream(averaged / "averaged.json", std::ios::trunc) << bad;
    const CliRun b = Cli("plot --out " + out + " " + averaged.string());
    EXPECT_EQ(b.status, 2) << bad;
    EXPECT_NE(b.output.find("averaged.json"), std::string::npos) << b.output;
    EXPECT_FALSE(std::filesystem::exists(out));
  }
}

// A run cut while writing its last line, non-finite or out-of-order rows are refused with
// the line named, and a plot that fails leaves no picture (not even an empty one).
TEST_F(PlotInputCommandTest, BadCurvesAndFailedPlotsLeaveNothing) {
  const std::string out = (base_ / "c.png").string();
  const std::pair<std::string, std::string> cases[] = {
      {"step,mean,std,min,max\n100,-5,1,-6,-4\n200,-3.2", "line 3: incomplete"},
      {"step,mean,std,min,max\n100,nan,1,-6,-4\n", "line 2: field 2"},
      {"step,mean,std,min,max\n100,-5,1,-6,-4,7\n", "line 2: field 5"},
      {"step,mean,std,min,max\n200,-5,1,-6,-4\n100,-5,1,-6,-4\n", "line 3: step 100 does not follow step 200"},
      {"step,mean,std,min,max\n", "no evaluations yet"},
      {"time,value\n", "not an evaluation CSV"}};
  int k = 0;
  for (const auto& [csv, message] : cases) {
    const auto run = FakeRun(base_ / ("bad" + std::to_string(k++)), csv);
    const CliRun r = Cli("plot --out " + out + " " + run.string());
    EXPECT_EQ(r.status, 2) << csv;
    EXPECT_NE(r.output.find(message), std::string::npos) << r.output;
    EXPECT_FALSE(std::filesystem::exists(out));
  }
  const auto run = FakeRun(base_ / "good", good_);
  // The default band needs the number of evaluation episodes: a damaged config.json is named.
  std::ofstream(base_ / "good" / "config.json", std::ios::trunc) << R"({"eval_episodes": 0})";
  const CliRun episodes = Cli("plot --out " + out + " " + run.string());
  EXPECT_EQ(episodes.status, 2) << episodes.output;
  EXPECT_NE(episodes.output.find("config.json: key 'eval_episodes' must be the number of evaluation episodes"),
            std::string::npos) << episodes.output;
  EXPECT_FALSE(std::filesystem::exists(out));
  const CliRun bad_band = Cli("plot --band sem --out " + out + " " + run.string());
  EXPECT_EQ(bad_band.status, 2) << bad_band.output;
  EXPECT_NE(bad_band.output.find("--band must be ci95 or std"), std::string::npos) << bad_band.output;
  std::ofstream(base_ / "good" / "config.json", std::ios::trunc) << R"({"eval_episodes": 5})";
  const CliRun proc = Cli("plot --out /proc/version.png " + run.string());
  EXPECT_NE(proc.status, 0) << proc.output;
  EXPECT_NE(proc.output.find("/proc/version.png"), std::string::npos) << proc.output;
  // A folder where the picture should go: refused before gnuplot, nothing created.
  std::filesystem::create_directories(base_ / "taken.png");
  const CliRun taken = Cli("plot --out " + (base_ / "taken.png").string() + " " + run.string());
  EXPECT_EQ(taken.status, 2) << taken.output;
  for (const auto& e : std::filesystem::directory_iterator(base_))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

}  // namespace
