// `bpql sweep --aux-table N,M,D` (src/cli/aux_sweep.cpp): one CSV row per (branching, seed,
// auxiliary delay, critic), no improved policy above the optimum, and refusals with one line,
// exit 2 and no file.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "cli_run.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

namespace fs = std::filesystem;

fs::path TempDir() {
  const fs::path dir = fs::temp_directory_path() / ("bpql_aux_sweep_" + std::to_string(::getpid()) + "_" +
                                                    ::testing::UnitTest::GetInstance()->current_test_info()->name());
  fs::create_directories(dir);
  return dir;
}

TEST(AuxSweepTest, OneRowPerRunAndNoPolicyAboveTheOptimum) {
  const fs::path dir = TempDir();
  const std::string csv = (dir / "aux.csv").string();
  const testing::CliRun run =
      testing::Cli("sweep --aux-table 4,2,2 --branchings 1,4 --seeds 2 --pi-alpha 0.2 --csv " + csv);
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("P n=2"), std::string::npos) << run.output;
  // Gaps that are 0 up to round-off (b = 4 at n = D) print as 0.0000, never -0.0000.
  EXPECT_EQ(run.output.find("-0.0000"), std::string::npos) << run.output;
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "branching,seed,aux_delay,critic,return,optimal_return,soft_return,soft_optimal_return,iterations,converged");
  int rows = 0;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream s(line);
    for (std::string x; std::getline(s, x, ',');) f.push_back(x);
    ASSERT_EQ(f.size(), 10u) << line;
    const double value = std::stod(f[4]), best = std::stod(f[5]), soft = std::stod(f[6]), soft_best = std::stod(f[7]);
    // The soft optimum bounds every soft return, and policy iteration from n = D reaches it
    // (1e-7) where every augmented state is recurrent: b = N = 4 moves every (s, a) to every
    // state. (With b = 1 the critics are 0 on transient states, which the start law holds.)
    EXPECT_LE(soft, soft_best + testing::Tolerance(1e-8) * (1 + std::abs(soft_best))) << line;
    if (f[2] == "2" && f[0] == "4") {
      EXPECT_NEAR(soft, soft_best, testing::Tolerance(1e-7) * (1 + std::abs(soft_best))) << line;
    }
    // The optimum (α = 0 value iteration, error bound ~1e-11) bounds every policy's return.
    EXPECT_LE(value, best + testing::Tolerance(1e-8) * (1 + std::abs(best))) << line;
    ++rows;
  }
  EXPECT_EQ(rows, 2 * 2 * 3 * 2);
  fs::remove_all(dir);
}

// With --concentrations every (branching, concentration) pair is a row of runs, the CSV gains
// the concentration column, and the plot appears with the CSV.
TEST(AuxSweepTest, ConcentrationsAddRowsAColumnAndAPlot) {
  const fs::path dir = TempDir();
  const std::string csv = (dir / "aux.csv").string(), png = (dir / "aux.png").string();
  const testing::CliRun run = testing::Cli("sweep --aux-table 4,2,1 --branchings 2,4 --concentrations 0.1,10 --seeds 1 "
                                           "--pi-alpha 0.2 --csv " + csv + " --plot " + png);
  ASSERT_EQ(run.status, 0) << run.output;
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line,
            "branching,seed,aux_delay,critic,return,optimal_return,soft_return,soft_optimal_return,iterations,converged,"
            "concentration");
  std::vector<std::pair<std::string, std::string>> seen;  // (branching, concentration)
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream s(line);
    for (std::string x; std::getline(s, x, ',');) f.push_back(x);
    ASSERT_EQ(f.size(), 11u) << line;
    seen.emplace_back(f[0], f[10]);
  }
  // 2 branchings x 2 concentrations x 1 seed x (n = 0, 1) x 2 critics.
  ASSERT_EQ(seen.size(), 16u);
  EXPECT_EQ(std::count(seen.begin(), seen.end(), std::make_pair(std::string("4"), std::string("0.1"))), 4);
  EXPECT_EQ(std::count(seen.begin(), seen.end(), std::make_pair(std::string("2"), std::string("10"))), 4);
  std::ifstream picture(png, std::ios::binary);
  char magic[4] = {};
  picture.read(magic, 4);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
  fs::remove_all(dir);
}

TEST(AuxSweepTest, RefusalsAreOneLineWithStatus2AndNoFile) {
  const fs::path dir = TempDir();
  const std::string csv = (dir / "never.csv").string();
  for (const char* args : {"--aux-table 4,2", "--aux-table 4,2,x", "--aux-table 4,2,2 --branchings 0",
                           "--aux-table 4,2,2 --branchings 5", "--aux-table 4,2,2 --seeds 0",
                           "--aux-table 4,2,2 --toy ring", "--aux-table 4,2,2 --pi-alpha 0",
                           "--aux-table 4,2,2 --concentrations 0", "--aux-table 4,2,2 --concentrations 1,x",
                           "--aux-table 4,2,2 --concentrations inf", "--aux-table 4,2,2 --concentration 1",
                           "--aux-table 4,2,1 --plot never.gif", "--toy ring --concentrations 1",
                           "--toy ring --branchings 2"}) {
    SCOPED_TRACE(args);
    const testing::CliRun r = testing::Cli(fmt::format("sweep {} --csv {}", args, csv));
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
    EXPECT_FALSE(fs::exists(csv));
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace bpql
