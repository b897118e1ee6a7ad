// End-to-end checks of `bpql sweep` through the real executable.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include "command_folder.hpp"

namespace {

namespace fs = std::filesystem;

class SweepCliTest : public bpql::testing::CommandFolderTest {
 protected:
  SweepCliTest() : CommandFolderTest("bpql_sweep_cli") {}
};

// A small sweep writes one CSV row per (delay, column) and a PNG.
TEST_F(SweepCliTest, SweepWritesCsvAndPlot) {
  const Run r = Bpql("sweep --toy two-state --max-delay 1 --seeds 2 --steps 3000 --algos bpql,normal --csv " +
                     Path("sweep.csv") + " --plot " + Path("sweep.png") + " --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  std::ifstream csv(Path("sweep.csv"));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "delay,total_delay,algorithm,mean,std,min,max,runs");
  int rows = 0;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 2 * (4 + 2));  // delays 0..1 x (optimal, uniform, 2 policy iterations, 2 learners)
  std::ifstream png(Path("sweep.png"), std::ios::binary);
  char magic[4] = {};
  png.read(magic, 4);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
}

// Nothing that a user writes (a path, an MDP's name) reaches gnuplot as code: a name built to
// call gnuplot's system() is drawn as text, and the file it would create never appears.
TEST_F(SweepCliTest, SweepPlotPassesNamesToGnuplotAsData) {
  const std::string pwned = Path("PWNED");
  const std::string mdp = Path("named.json");
  std::ofstream(mdp) << R"({"format": "bpql-mdp/1", "name": "n\".system(\"touch )" << pwned
                     << R"(\").\"", "num_states": 2, "num_actions": 2, "discount": 0.9,
    "transitions": [[0,0,0,0.5],[0,0,1,0.5],[0,1,1,1.0],[1,0,0,1.0],[1,1,0,0.25],[1,1,1,0.75]],
    "rewards": [[1.0, 0.0], [0.0, 0.5]]})";
  // gnuplot runs in this process's working folder: a relative `touch PWNED` would land here.
  const std::string quoted_png = Path("q'.system('touch PWNED').'.png");
  const Run r = Bpql("sweep --mdp " + mdp + " --max-delay 1 --seeds 1 --steps 500 --algos bpql --plot \"" +
                        quoted_png + "\" --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_FALSE(fs::exists(pwned));
  EXPECT_FALSE(fs::exists("PWNED"));
  EXPECT_TRUE(fs::exists(quoted_png));
  // No side files beside the picture, no temporary left behind.
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir_)) files += entry.is_regular_file() ? 1 : 0;
  EXPECT_EQ(files, 4) << "named.json, the picture, stdout.txt and stderr.txt only";
}

// Outputs are checked before the learning runs, and a sweep that fails leaves no output.
TEST_F(SweepCliTest, SweepChecksItsOutputsFirst) {
  Run r = Bpql("sweep --toy two-state --max-delay 1 --seeds 1 --steps 500 --csv " + Path("missing/x.csv"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("does not exist"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("delay 0 done"), std::string::npos) << "refused before any learning: " << r.err;
  r = Bpql("sweep --toy two-state --max-delay 1 --seeds 1 --steps 500 --plot " + Path("p.gif"));
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(".png, .svg or .pdf"), std::string::npos) << r.err;
  // The CSV is staged with the picture: when the picture cannot be written neither appears.
  fs::create_directories(Path("taken.png"));
  r = Bpql("sweep --toy two-state --max-delay 0 --seeds 1 --steps 500 --algos bpql --csv " + Path("s.csv") + " --plot " +
           Path("taken.png") + " --quiet");
  EXPECT_EQ(r.status, 2);
  EXPECT_FALSE(fs::exists(Path("s.csv")));
}

// Malformed lists and settings outside their range are refused with one line naming the
// option, status 2, before any learning (the sweep's part of LearnRejectsBadInputWithExitStatus2).
TEST_F(SweepCliTest, SweepRefusesBadListsAndRangesNamingTheOption) {
  const std::pair<const char*, const char*> cases[] = {
      {"--algos bpql,sac", "--algos: 'sac'"},
      {"--algos bpql,", "--algos: ''"},
      {"--algos ,bpql", "--algos: ''"},
      {"--algos bpql,,normal", "--algos: ''"},
      {"--algos ''", "--algos: the value is empty"},
      {"--max-delay 13", "--max-delay: 13 is not in [0, 12]"},
      {"--max-delay -1", "--max-delay: -1"},
      {"--max-delay 1x", "--max-delay"},
      {"--delay-kind both", "--delay-kind: 'both'"},
      {"--delay-kind action --action-delay 1", "--action-delay: not with --delay-kind action"},
      {"--seeds 0", "--seeds: 0 is not positive"},
      {"--seeds 2,3", "--seeds"},
      {"--pi-alpha 0", "--pi-alpha: 0 is not a finite positive number"},
      {"--pi-alpha inf", "--pi-alpha: inf is not a finite positive number"},
      {"--delay 2", "--delay: not used by sweep"},
      {"--policy uniform", "--policy: not used by sweep"},
  };
  for (const auto& [bad, named] : cases) {
    const Run r = Bpql(std::string("sweep --toy two-state --steps 100 ") + bad);
    EXPECT_EQ(r.status, 2) << bad << ": " << r.err;
    EXPECT_NE(r.err.find(named), std::string::npos) << bad << ": " << r.err;
    EXPECT_EQ(r.err.rfind("bpql sweep: ", 0), 0u) << bad << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << bad << ": " << r.err;
  }
}

}  // namespace
