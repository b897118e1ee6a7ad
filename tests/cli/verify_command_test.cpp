// `bpql verify` as a user runs it: the JSON result against the dense reference, and every
// bad-input case of the contract rejected with one line, exit status 2 and no output file.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <limits>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "bpql/io/mdp_io.hpp"
#include "bpql/delay/policy.hpp"
#include "cli_run.hpp"
#include "dense_reference.hpp"
#include "petsc_binary_bytes.hpp"
#include "random_cases.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct RunResult {
  int exit_status;
  std::string out, err;
};

std::string ReadAll(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("bpql_cli_" + std::to_string(::getpid()) + "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  RunResult Run(const std::string& args) {
    const std::string cmd = testing::CliPath() + " " + args + " >" + (dir_ / "out").string() + " 2>" +
                            (dir_ / "err").string();
    const int raw = std::system(cmd.c_str());
    RunResult r{WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, ReadAll(dir_ / "out"), ReadAll(dir_ / "err")};
    testing::ExpectNoSanitizerReport(args, r.err);
    return r;
  }
  std::string Write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
    return (dir_ / name).string();
  }
  fs::path dir_;
};

// One [s, a, s', p] per entry of a valid 2-state, 2-action MDP, as text to tamper with.
const char* kGoodMdp = R"({"format": "bpql-mdp/1", "num_states": 2, "num_actions": 2, "discount": 0.9,
  "transitions": [[0,0,0,0.5],[0,0,1,0.5],[0,1,1,1.0],[1,0,0,1.0],[1,1,0,0.25],[1,1,1,0.75]],
  "rewards": [[1.0, 0.0], [0.0, 0.5]]})";

TEST_F(CliTest, JsonResultMatchesDenseReference) {
  int compared = 0;
  for (const auto& c : testing::MakeRandomCases(12, 200, 1200, 23, 2)) {
    const auto built = testing::BuildCase(c);
    const std::string mdp = Write("m.json", MdpToJson(built.mdp).dump());
    const std::string pol = Write("p.json", PolicyToJson(built.space, built.policy).dump());
    const std::string out = (dir_ / "v.json").string();
    const RunResult r = Run(fmt::format("verify --mdp {} --delay {} --policy {} --alpha {:.17g} --json {} --quiet", mdp,
                                        c.delay, pol, c.alpha, out));
    ASSERT_EQ(r.exit_status, 0) << r.err;
    const json v = json::parse(ReadAll(out));
    if (!v["irreducible"].get<bool>()) continue;
    ++compared;
    const auto ref = testing::ComputeDenseReference(built.mdp, c.delay, Eigen::MatrixXd(built.policy), c.alpha);
    EXPECT_EQ(v["format"], "bpql-verify/1");
    EXPECT_EQ(v["augmented_states"].get<int>(), ref.j);
    const double tol = testing::Tolerance(1e-8);
    for (int i = 0; i < ref.j; ++i) {
      EXPECT_NEAR(v["stationary"][i].get<double>(), ref.stationary[i], tol);
      EXPECT_NEAR(v["augmented_values"][i].get<double>(), ref.values[i], tol);
      for (int a = 0; a < ref.m; ++a) EXPECT_NEAR(v["augmented_q"][i][a].get<double>(), ref.q(i, a), tol);
    }
    for (int s = 0; s < ref.n; ++s) {
      EXPECT_NEAR(v["beta_values"][s].get<double>(), ref.beta_values[s], tol);
      for (int a = 0; a < ref.m; ++a) {
        EXPECT_NEAR(v["beta_q_projected"][s][a].get<double>(), ref.beta_q_projected(s, a), tol);
        if (std::isnan(ref.beta_q_sampled(s, a))) {
          EXPECT_TRUE(v["beta_q_sampled"][s][a].is_null());
        } else {
          EXPECT_NEAR(v["beta_q_sampled"][s][a].get<double>(), ref.beta_q_sampled(s, a), tol);
        }
      }
    }
    EXPECT_NEAR(v["contraction"]["modulus"].get<double>(), ref.modulus, tol);
    EXPECT_NEAR(v["contraction"]["spectral_radius"].get<double>(), ref.spectral_radius, tol);
    EXPECT_NEAR(v["contraction"]["gamma"].get<double>(), c.gamma, 0.0);
  }
  EXPECT_GE(compared, 8);
}

TEST_F(CliTest, DefaultRunPrintsAReport) {
  const RunResult r = Run("verify");
  ASSERT_EQ(r.exit_status, 0) << r.err;
  EXPECT_NE(r.out.find("irreducible: yes"), std::string::npos);
  EXPECT_NE(r.out.find("a gamma-contraction"), std::string::npos);
  EXPECT_NE(r.out.find("sampled critic fixed point"), std::string::npos);
}

// --threads picks the matrix-free engine's threads (a count, or auto), OMP_NUM_THREADS is
// honoured when --threads is absent, and the report says which was used and why; a count
// outside 1..64 is refused with one line and status 2.
TEST_F(CliTest, ThreadCountsAreHonouredAndReported) {
  const std::string base = "verify --garnet 20,2,3 --seed 1 --delay 6 --engine matrix-free";
  RunResult r = Run(base + " --threads 3");
  ASSERT_EQ(r.exit_status, 0) << r.err;
  EXPECT_NE(r.out.find("engine: matrix-free, 3 threads (chosen)"), std::string::npos) << r.out;
  r = Run(base + " --threads auto");
  ASSERT_EQ(r.exit_status, 0) << r.err;
  EXPECT_NE(r.out.find("(auto: the CPUs this process may use)"), std::string::npos) << r.out;
  ::setenv("OMP_NUM_THREADS", "1", 1);
  r = Run(base);
  const RunResult explicit_count = Run(base + " --threads 2");
  ::unsetenv("OMP_NUM_THREADS");
  ASSERT_EQ(r.exit_status, 0) << r.err;
  EXPECT_NE(r.out.find("engine: matrix-free, 1 thread (OMP_NUM_THREADS)"), std::string::npos) << r.out;
  EXPECT_NE(explicit_count.out.find("2 threads (chosen)"), std::string::npos) << explicit_count.out;
  // A malformed OMP_NUM_THREADS is refused as --threads would be (issue 29: it meant "auto"),
  // unless --threads, which it would not set, is given.
  for (const char* bad : {"0", "-1", "abc", "2x"}) {
    ::setenv("OMP_NUM_THREADS", bad, 1);
    r = Run(base);
    const RunResult overridden = Run(base + " --threads 1");
    ::unsetenv("OMP_NUM_THREADS");
    EXPECT_EQ(r.exit_status, 2) << bad << ": " << r.err;
    EXPECT_NE(r.err.find("OMP_NUM_THREADS: \"" + std::string(bad) + "\" is not a thread count"), std::string::npos) << r.err;
    EXPECT_EQ(overridden.exit_status, 0) << bad << ": " << overridden.err;
  }
  for (const char* bad : {"0", "65", "two", "-1"}) {
    r = Run(base + " --threads " + bad);
    EXPECT_EQ(r.exit_status, 2) << bad;
    EXPECT_NE(r.err.find("--threads: a thread count must be 'auto' or a whole number from 1 to 64"), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
}

TEST_F(CliTest, HelpExplainsEveryOption) {
  const RunResult top = Run("--help");
  EXPECT_EQ(top.exit_status, 0);
  EXPECT_NE(top.out.find("verify"), std::string::npos);
  const RunResult r = Run("verify --help");
  EXPECT_EQ(r.exit_status, 0);
  for (const char* option : {"--mdp", "--garnet", "--toy", "--delay", "--policy", "--alpha", "--weights", "--json",
                             "--memory-limit"})
    EXPECT_NE(r.out.find(option), std::string::npos) << option;
}

struct BadInput {
  const char* name;
  std::string mdp_text;       // empty: use kGoodMdp
  std::string policy_text;    // empty: --policy uniform
  std::string extra;          // further options
  std::string expect_in_message;
};

TEST_F(CliTest, BadInputIsRejectedWithOneLineAndStatus2) {
  const std::string good = kGoodMdp;
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    const auto at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return t.replace(at, from.size(), to);
  };
  const std::vector<BadInput> cases = {
      {"malformed", "{\"format\": \"bpql-mdp/1\",", "", "", "malformed JSON"},
      {"wrong format", replace("bpql-mdp/1", "bpql-mdp/9"), "", "", "format"},
      {"rewards rows", replace("[[1.0, 0.0], [0.0, 0.5]]", "[[1.0, 0.0]]"), "", "", "rewards"},
      {"rewards width", replace("[0.0, 0.5]]", "[0.0]]"), "", "", "rewards[1]"},
      {"not stochastic", replace("[0,1,1,1.0]", "[0,1,1,0.9]"), "", "", "s=0, a=1"},
      {"negative", replace("[0,0,0,0.5],[0,0,1,0.5]", "[0,0,0,1.5],[0,0,1,-0.5]"), "", "", "transitions[1]"},
      {"non-finite", replace("[1.0, 0.0], [0.0, 0.5]", "[1.0, 0.0], [0.0, 1e999]"), "", "", "1e999"},
      {"state range", replace("[1,0,0,1.0]", "[1,0,7,1.0]"), "", "", "transitions[3]"},
      {"gamma one", replace("0.9", "1.0"), "", "", "discount"},
      {"gamma zero", replace("0.9", "0"), "", "", "discount"},
      {"policy delay", "", R"({"format":"bpql-policy/1","num_states":2,"num_actions":2,"delay":2,"probabilities":[]})",
       "--delay 1", "delay"},
      {"policy sizes", "", R"({"format":"bpql-policy/1","num_states":3,"num_actions":2,"delay":1,"probabilities":[]})",
       "--delay 1", "num_states"},
      {"policy rows", "",
       R"({"format":"bpql-policy/1","num_states":2,"num_actions":2,"delay":1,"probabilities":[[0.5,0.5],[1,0],[0.2,0.8]]})",
       "--delay 1", "probabilities"},
      {"policy not stochastic", "",
       R"({"format":"bpql-policy/1","num_states":2,"num_actions":2,"delay":1,"probabilities":[[0.5,0.5],[1,0],[0.2,0.7],[0,1]]})",
       "--delay 1", "probabilities[2]"},
      {"negative delay", "", "", "--delay -1", "delay"},
      {"bad option value", "", "", "--alpha abc", "alpha"},
      {"unknown option", "", "", "--frobnicate", "frobnicate"},
      {"bad weights", "", "", "--delay 1 --weights " + Write("w.json", "[1, 2, -3, 4]"), "weights[2]"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string mdp = Write("bad.json", c.mdp_text.empty() ? good : c.mdp_text);
    const std::string policy = c.policy_text.empty() ? "uniform" : Write("pol.json", c.policy_text);
    const std::string out = (dir_ / "never.json").string();
    const RunResult r = Run(fmt::format("verify --mdp {} --policy {} {} --json {}", mdp, policy, c.extra, out));
    EXPECT_EQ(r.exit_status, 2) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_NE(r.err.find(c.expect_in_message), std::string::npos) << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;
    EXPECT_FALSE(fs::exists(out));
  }
  // The file name appears in messages about file content.
  const std::string mdp = Write("named.json", replace("[0,1,1,1.0]", "[0,1,1,0.9]"));
  EXPECT_NE(Run("verify --mdp " + mdp).err.find("named.json"), std::string::npos);
  const RunResult missing = Run("verify --mdp " + (dir_ / "absent.json").string());
  EXPECT_EQ(missing.exit_status, 2);
  EXPECT_NE(missing.err.find("absent.json"), std::string::npos);
}

TEST_F(CliTest, OversizedRequestsAreRefusedUpFrontWithTheEstimate) {
  const RunResult overflow = Run("verify --garnet 50,3,5 --delay 30");
  EXPECT_EQ(overflow.exit_status, 2);
  EXPECT_NE(overflow.err.find("index limit"), std::string::npos) << overflow.err;
  const RunResult memory = Run("verify --garnet 50,3,5 --delay 8 --memory-limit 64M");
  EXPECT_EQ(memory.exit_status, 2);
  EXPECT_NE(memory.err.find("needs about"), std::string::npos) << memory.err;
  EXPECT_EQ(std::count(memory.err.begin(), memory.err.end(), '\n'), 1);
}

// Declared sizes are checked against the document before anything is sized from them: a
// 300-byte file declaring 46341 states and actions (n·m past 2^31) is refused at once, not
// after allocating gigabytes, and so is 2^30.
TEST_F(CliTest, DeclaredSizesAreCheckedBeforeAllocating) {
  for (const char* size : {"46341", "1073741824"}) {
    const std::string mdp = Write("big.json", fmt::format(R"({{"format": "bpql-mdp/1", "num_states": {0}, "num_actions": {0},
      "discount": 0.9, "transitions": [[0,0,0,1.0]], "rewards": [[1.0]]}})", size));
    const RunResult r = Run("verify --mdp " + mdp + " --delay 1");
    EXPECT_EQ(r.exit_status, 2) << r.err;
    EXPECT_NE(r.err.find("big.json: rewards"), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  // Rows all there, but far too few transition entries for n·m rows.
  const RunResult few = Run("verify --mdp " + Write("few.json", R"({"format": "bpql-mdp/1", "num_states": 2,
      "num_actions": 2, "discount": 0.9, "transitions": [[0,0,0,1.0]], "rewards": [[1,1],[1,1]]})"));
  EXPECT_EQ(few.exit_status, 2);
  EXPECT_NE(few.err.find("few.json: transitions"), std::string::npos) << few.err;
}

// Every allocation that grows with n counts in the estimate: the matrix-free engine's dense
// n x n work is what made --garnet 20000,2,30 --delay 1 grow past 12 GB under a 1 GB limit.
// Large Garnets are refused before they are generated.
TEST_F(CliTest, EstimatesCoverDenseWorkAndComeBeforeGeneration) {
  RunResult r = Run("verify --garnet 20000,2,30 --delay 1 --memory-limit 1G");
  EXPECT_EQ(r.exit_status, 2) << r.err;
  EXPECT_NE(r.err.find("dense n x n work"), std::string::npos) << r.err;
  r = Run("verify --garnet 400000,2,2 --delay 0 --memory-limit 1M");
  EXPECT_EQ(r.exit_status, 2) << r.err;
  EXPECT_NE(r.err.find("generating Garnet(400000, 2, 2)"), std::string::npos) << r.err;
  r = Run("verify --garnet 100000000,2,2 --delay 1");
  EXPECT_EQ(r.exit_status, 2) << r.err;
  EXPECT_NE(r.err.find("needs about"), std::string::npos) << r.err;
  r = Run("verify --garnet 5,2,6");
  EXPECT_EQ(r.exit_status, 2) << r.err;
}

// Input files must be regular files: a device or a folder is named for what it is instead of
// being read forever or reported as malformed JSON.
TEST_F(CliTest, InputsMustBeRegularFiles) {
  const std::string fifo = (dir_ / "fifo").string();
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const std::pair<std::string, std::string> cases[] = {
      {"/dev/zero", "is a character device"}, {"/dev/urandom", "is a character device"}, {dir_.string(), "is a folder"},
      {fifo, "is a fifo"}};
  for (const auto& [path, what] : cases) {
    for (const char* option : {"--mdp", "--policy", "--weights"}) {
      const std::string args = std::string(option) == "--mdp" ? std::string("--mdp ") + path
                                                              : std::string("--toy two-state --delay 1 ") + option + " " + path;
      const RunResult r = Run("verify " + args);
      EXPECT_EQ(r.exit_status, 2) << args << ": " << r.err;
      EXPECT_NE(r.err.find(path + ": " + what), std::string::npos) << args << ": " << r.err;
    }
  }
  ::setenv("BPQL_MAX_INPUT_BYTES", "10", 1);
  const RunResult big = Run("verify --mdp " + Write("m.json", kGoodMdp));
  ::unsetenv("BPQL_MAX_INPUT_BYTES");
  EXPECT_EQ(big.exit_status, 2);
  EXPECT_NE(big.err.find("over the input limit"), std::string::npos) << big.err;
}

// A request whose values would overflow a double is refused before any work, as bad input
// (status 2; issue 29: it was 3, the status of a non-finite *result*), never a report; weights
// near the largest double are normalised without overflow.
TEST_F(CliTest, NonFiniteResultsAreFailures) {
  std::string huge = kGoodMdp;
  huge.replace(huge.find("[[1.0, 0.0]"), 11, "[[-1e308, 0.0]");
  const std::string out = (dir_ / "v.json").string();
  RunResult r = Run("verify --mdp " + Write("huge.json", huge) + " --delay 1 --json " + out);
  EXPECT_EQ(r.exit_status, 2) << r.err;
  EXPECT_NE(r.err.find("overflow"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = Run("verify --toy two-state --delay 1 --alpha 1e308 --json " + out);
  EXPECT_EQ(r.exit_status, 2) << r.err;
  EXPECT_FALSE(fs::exists(out));
  // 8 weights of 1e308 are uniform weights: same beta values, same contraction numbers.
  std::string w = "[";
  for (int i = 0; i < 8; ++i) w += i ? ",1e308" : "1e308";
  const std::string weights = Write("w.json", w + "]");
  const std::string uniform_out = (dir_ / "u.json").string();
  r = Run("verify --toy two-state --delay 2 --quiet --weights " + weights + " --json " + out);
  ASSERT_EQ(r.exit_status, 0) << r.err;
  r = Run("verify --toy two-state --delay 2 --quiet --weights uniform --json " + uniform_out);
  ASSERT_EQ(r.exit_status, 0) << r.err;
  const json a = json::parse(ReadAll(out)), b = json::parse(ReadAll(uniform_out));
  const double tol = testing::Tolerance(1e-12);
  for (int s = 0; s < 2; ++s) EXPECT_NEAR(a["beta_values"][s].get<double>(), b["beta_values"][s].get<double>(), tol);
  EXPECT_NEAR(a["contraction"]["spectral_radius"].get<double>(), b["contraction"]["spectral_radius"].get<double>(), tol);
  EXPECT_GT(a["contraction"]["spectral_radius"].get<double>(), 0.0);
}

// Options outside their documented range, empty output names and stray words are refused
// before any work with one line naming the option.
TEST_F(CliTest, OptionsOutsideTheirRangeAreRefusedUpFront) {
  const std::pair<const char*, const char*> cases[] = {
      {"--max-iterations -5", "--max-iterations"},    {"--max-iterations 0", "--max-iterations"},
      {"--krylov-tolerance nan", "--krylov-tolerance"}, {"--krylov-tolerance 2", "--krylov-tolerance"},
      {"--tolerance 0", "--tolerance"},               {"--tolerance inf", "--tolerance"},
      {"--modulus-iterations 0", "--modulus-iterations"}, {"--explicit-limit -1", "--explicit-limit"},
      {"--direct-limit -1", "--direct-limit"},        {"--alpha nan", "--alpha"},
      {"--alpha -1", "--alpha"},                      {"--json ''", "--json"},
      {"--write-mdp ''", "--write-mdp"},              {"--delay -1", "--delay"},
      {"--memory-limit nan", "--memory-limit"},       {"--memory-limit infG", "--memory-limit"},
      {"--memory-limit 1e30G", "--memory-limit"},     {"--memory-limit 0", "--memory-limit"},
  };
  for (const auto& [bad, option] : cases) {
    const RunResult r = Run(std::string("verify --toy two-state --delay 1 ") + bad);
    EXPECT_EQ(r.exit_status, 2) << bad << ": " << r.err;
    EXPECT_NE(r.err.find(option), std::string::npos) << bad << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << bad << ": " << r.err;
  }
}

// Outputs are checked before the computation and written all together after it: a command
// that fails on its second output leaves the first one as it was, and no temporary file.
TEST_F(CliTest, OutputsAreCheckedFirstAndAppearTogether) {
  const std::string out = (dir_ / "v.json").string();
  RunResult r = Run("verify --garnet 50,3,5 --delay 6 --json " + (dir_ / "nonexist" / "x.json").string());
  EXPECT_EQ(r.exit_status, 2) << r.err;
  EXPECT_NE(r.err.find("does not exist"), std::string::npos) << r.err;
  r = Run("verify --toy two-state --delay 1 --json " + out + " --write-mdp " + dir_.string());
  EXPECT_EQ(r.exit_status, 2) << r.err;
  EXPECT_FALSE(fs::exists(out));
  // Standard output as a target, and a failure only at the last output: /dev/full accepts
  // the open and fails the write, after the JSON has been staged.
  Write("v.json", "old");
  r = Run("verify --toy two-state --delay 1 --json " + out + " --write-policy /dev/full");
  EXPECT_EQ(r.exit_status, 1) << r.err;
  EXPECT_NE(r.err.find("/dev/full"), std::string::npos) << r.err;
  EXPECT_EQ(ReadAll(out), "old") << "nothing is renamed into place before every output is written";
  for (const auto& entry : fs::directory_iterator(dir_))
    EXPECT_EQ(entry.path().filename().string().find(".tmp"), std::string::npos) << entry.path();
  r = Run("verify --toy two-state --delay 1 --quiet --json -");
  EXPECT_EQ(r.exit_status, 0) << r.err;
  EXPECT_EQ(json::parse(r.out)["format"], "bpql-verify/1");
}

// Outputs through links and descriptor names (issue 29): `--json /dev/stdout` with standard
// output redirected to a file writes the document there and leaves /dev/stdout a link; a link
// in an ordinary folder is written through; /proc/self/fd/N of a closed descriptor, two
// outputs of one file and a name too long for the file system are refused before the work.
TEST_F(CliTest, OutputsAreWrittenThroughLinksAndCheckedTheWayTheyWillBeWritten) {
  RunResult r = Run("verify --toy two-state --delay 1 --quiet --json /dev/stdout");
  ASSERT_EQ(r.exit_status, 0) << r.err;
  EXPECT_EQ(json::parse(r.out)["format"], "bpql-verify/1");
  EXPECT_TRUE(fs::is_symlink("/dev/stdout"));
  r = Run("verify --toy two-state --delay 1 --json /proc/self/fd/1");  // the report and the document, in order
  ASSERT_EQ(r.exit_status, 0) << r.err;
  EXPECT_NE(r.out.find("Belief projection"), std::string::npos);
  EXPECT_NE(r.out.find("bpql-verify/1"), std::string::npos);
  fs::create_directories(dir_ / "real");
  Write("real/v.json", "old");
  fs::create_symlink(dir_ / "real" / "v.json", dir_ / "link.json");
  fs::create_symlink(dir_ / "real" / "p.json", dir_ / "dangling.json");
  r = Run("verify --toy two-state --delay 1 --quiet --json " + (dir_ / "link.json").string() + " --write-policy " +
          (dir_ / "dangling.json").string());
  ASSERT_EQ(r.exit_status, 0) << r.err;
  EXPECT_TRUE(fs::is_symlink(dir_ / "link.json") && fs::is_symlink(dir_ / "dangling.json"));
  EXPECT_EQ(json::parse(ReadAll(dir_ / "real" / "v.json"))["format"], "bpql-verify/1");
  EXPECT_EQ(json::parse(ReadAll(dir_ / "real" / "p.json"))["format"], "bpql-policy/1");
  const std::pair<std::string, std::string> refused[] = {
      {"--json /proc/self/fd/9", "descriptor 9 is not open"},
      {"--json " + (dir_ / "same.json").string() + " --write-mdp " + (dir_ / "real" / ".." / "same.json").string(),
       "--json " + (dir_ / "same.json").string() + " and --write-mdp"},
      {"--write-mdp " + (dir_ / "real" / "v.json").string() + " --json " + (dir_ / "link.json").string(), "same file"},
      {"--json " + (dir_ / std::string(255, 'n')).string(), "File name too long"},
  };
  for (const auto& [args, message] : refused) {
    // A Garnet of 1.6 million augmented states: a refusal that came after the work would show.
    r = Run("verify --garnet 50,3,5 --delay 8 " + args);
    EXPECT_EQ(r.exit_status, 2) << args << ": " << r.err;
    EXPECT_NE(r.err.find(message), std::string::npos) << args << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_EQ(r.out, "") << args;
  }
  EXPECT_FALSE(fs::exists(dir_ / "same.json"));
}

// Issue 29: under `ulimit -v` (what clusters and containers set, like a cgroup's memory.max) a
// request over the limit is refused up front with the estimate and the limit that binds,
// instead of starting and dying with "out of memory".
TEST_F(CliTest, AnAddressSpaceLimitIsTheAvailableMemory) {
  if (std::getenv("BPQL_CLI_SANITIZED") != nullptr) GTEST_SKIP() << "the sanitized CLI reserves far more address space than the limit";
  // Garnet(50, 3, 5) at d = 12: 26.6 million augmented states, several GiB; the limit 2 GiB.
  const std::string cmd = "ulimit -v 2097152; exec " + testing::CliPath() +
                          " verify --garnet 50,3,5 --delay 12 --quiet --json " + (dir_ / "v.json").string() + " >" +
                          (dir_ / "out").string() + " 2>" + (dir_ / "err").string();
  const int raw = std::system(("bash -c '" + cmd + "'").c_str());
  ASSERT_TRUE(WIFEXITED(raw));
  const std::string err = ReadAll(dir_ / "err");
  EXPECT_EQ(WEXITSTATUS(raw), 2) << err;
  EXPECT_NE(err.find("request needs about"), std::string::npos) << err;
  EXPECT_NE(err.find("(ulimit -v)"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir_ / "v.json"));
}

// Issue 29: the report says which weights Proposition 3.2 is about: "applies" only under the
// stationary weights, never just above "NOT a gamma-contraction" under uniform ones.
TEST_F(CliTest, TheReportSaysWhichWeightsProposition32IsAbout) {
  RunResult r = Run("verify --toy ring --delay 2 --weights uniform");
  ASSERT_EQ(r.exit_status, 0) << r.err;
  EXPECT_EQ(r.out.find("Proposition 3.2 applies"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("Proposition 3.2 holds for the stationary weights;\n    the projection below uses the uniform "
                       "weights"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("NOT a gamma-contraction"), std::string::npos) << r.out;
  r = Run("verify --toy ring --delay 2");
  ASSERT_EQ(r.exit_status, 0) << r.err;
  EXPECT_NE(r.out.find("Proposition 3.2 applies to the projection below"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(": a gamma-contraction"), std::string::npos) << r.out;
}

// Names from files are printed with control characters escaped: an MDP name cannot move the
// cursor or recolour the terminal.
TEST_F(CliTest, NamesArePrintedSanitised) {
  std::string named = kGoodMdp;
  named.replace(named.find("\"num_states\""), 0, R"("name": "red\u001b[31m\u0007 \u00e9", )");
  const RunResult r = Run("verify --mdp " + Write("esc.json", named) + " --delay 1");
  ASSERT_EQ(r.exit_status, 0) << r.err;
  EXPECT_EQ(r.out.find('\x1b'), std::string::npos);
  EXPECT_EQ(r.out.find('\x07'), std::string::npos);
  EXPECT_NE(r.out.find("red\\x1b[31m\\x07 \xc3\xa9"), std::string::npos) << "UTF-8 letters stay as they are";
}

// The request is refused once, by the stage that first has what it needs, with one line and
// exit status 2, before any output is written: an engine that cannot take the delay, a
// request over the memory limit, a policy or weights of the wrong size, the petsc engine's
// --petsc-modulus without it (in any build) or with a value that is not a method.
TEST_F(CliTest, RequestRefusalsAreOneLineBeforeAnyOutput) {
  const std::string policy = Write("p.json", R"({"format": "bpql-policy/1", "num_states": 2, "num_actions": 2,
      "delay": 2, "probabilities": [[0.5, 0.5], [0.5, 0.5], [0.5, 0.5], [0.5, 0.5], [0.5, 0.5], [0.5, 0.5],
      [0.5, 0.5], [0.5, 0.5]]})");
  const std::string weights = Write("w.json", "[0.25, 0.25, 0.25, 0.25]");
  const std::pair<std::string, std::string> cases[] = {
      {"--toy two-state --delay 0 --engine matrix-free", "--engine matrix-free: needs --delay >= 1"},
      {"--toy two-state --delay 1 --memory-limit 1K", "but only 1.0 KiB is available"},
      {"--toy two-state --delay 1 --engine matrix-free --memory-limit 1K", "matrix-free, j = 4 augmented states"},
      {"--toy two-state --delay 1 --policy " + policy, "does not match --delay 1"},
      {"--toy two-state --delay 2 --weights " + weights, "4 entries, expected 8"},
      // The petsc engine's option, without it (in any build: refused before the engine is sought).
      {"--toy two-state --delay 1 --petsc-operators assembled", "--petsc-operators: only with --engine petsc"},
      {"--toy two-state --delay 1 --engine matrix-free --petsc-operators shell",
       "--petsc-operators: only with --engine petsc"},
      {"--toy two-state --delay 1 --petsc-modulus slepc", "--petsc-modulus: only with --engine petsc"},
      {"--toy two-state --delay 1 --engine matrix-free --petsc-modulus power", "--petsc-modulus: only with --engine petsc"},
      {"--toy two-state --delay 1 --petsc-modulus lanczos", "--petsc-modulus must be power or slepc, not 'lanczos'"},
  };
  const std::string out = (dir_ / "v.json").string();
  for (const auto& [args, message] : cases) {
    const RunResult r = Run("verify " + args + " --json " + out);
    EXPECT_EQ(r.exit_status, 2) << args << ": " << r.err;
    EXPECT_NE(r.err.find(message), std::string::npos) << args << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << args << ": " << r.err;
    EXPECT_FALSE(fs::exists(out)) << args;
  }
}

// Both engines write the same document: the same keys, the same numbers to the engines'
// agreement (1e-8), and each names itself.
TEST_F(CliTest, BothEnginesWriteTheSameDocument) {
  json docs[2];
  const char* engines[2] = {"explicit", "matrix-free"};
  for (int k = 0; k < 2; ++k) {
    const std::string out = (dir_ / (std::string(engines[k]) + ".json")).string();
    const RunResult r = Run(std::string("verify --garnet 12,2,3 --seed 4 --delay 3 --alpha 0.2 --quiet --engine ") +
                            engines[k] + " --modulus-iterations 2000 --json " + out);
    ASSERT_EQ(r.exit_status, 0) << r.err;
    docs[k] = json::parse(ReadAll(out));
    EXPECT_EQ(docs[k]["diagnostics"]["engine"], engines[k]);
  }
  for (const auto& [key, value] : docs[0].items()) EXPECT_TRUE(docs[1].contains(key)) << key;
  EXPECT_EQ(docs[0].size(), docs[1].size());
  const double tol = testing::Tolerance(1e-8) * 100.0;
  for (const char* key : {"beta_values", "augmented_values", "stationary"})
    for (std::size_t i = 0; i < docs[0][key].size(); ++i)
      EXPECT_NEAR(docs[0][key][i].get<double>(), docs[1][key][i].get<double>(), tol) << key << "[" << i << "]";
  EXPECT_NEAR(docs[0]["residual_w_norm"].get<double>(), docs[1]["residual_w_norm"].get<double>(), tol);
  EXPECT_NEAR(docs[0]["contraction"]["spectral_radius"].get<double>(),
              docs[1]["contraction"]["spectral_radius"].get<double>(), testing::Tolerance(1e-8));
}

// madupite's two PETSc binary files (docs/madupite.md): bpql verify --export-madupite writes
// them, and --madupite-prob/--madupite-cost read them back as the same MDP (the JSON result is
// the one of the bpql-mdp/1 file, bit for bit in its values).
TEST_F(CliTest, MadupiteFilesRoundTripThroughTheCli) {
  const std::string mdp = Write("good.json", kGoodMdp);
  const fs::path dir = dir_ / "madupite";
  fs::create_directories(dir);
  RunResult r = Run(fmt::format("verify --mdp {} --delay 0 --export-madupite {} --quiet", mdp, dir.string()));
  ASSERT_EQ(r.exit_status, 0) << r.err;
  EXPECT_EQ(fs::file_size(dir / "P.bin"), 16u + 4 * 4 + 6 * 12);  // 32-bit: header, 4 rows, 6 entries
  EXPECT_EQ(fs::file_size(dir / "g.bin"), 16u + 2 * 4 + 4 * 12);
  const std::string options = ReadAll(dir / "madupite.options");
  EXPECT_NE(options.find("\n-mode MAXREWARD\n"), std::string::npos) << options;
  EXPECT_NE(options.find("\n-discount_factor 0.9"), std::string::npos) << options;
  const std::string files =
      fmt::format("--madupite-prob {} --madupite-cost {}", (dir / "P.bin").string(), (dir / "g.bin").string());
  const std::string a = (dir_ / "a.json").string(), b = (dir_ / "b.json").string();
  r = Run(fmt::format("verify {} --madupite-mode maxreward --discount 0.9 --delay 2 --policy uniform --json {} --quiet",
                      files, a));
  ASSERT_EQ(r.exit_status, 0) << r.err;
  r = Run(fmt::format("verify --mdp {} --delay 2 --policy uniform --json {} --quiet", mdp, b));
  ASSERT_EQ(r.exit_status, 0) << r.err;
  const json ja = json::parse(ReadAll(a)), jb = json::parse(ReadAll(b));
  for (const char* key : {"augmented_values", "augmented_q", "stationary", "beta_values"}) {
    if (jb.contains(key)) {
      EXPECT_EQ(ja.at(key), jb.at(key)) << key;
    }
  }
  EXPECT_EQ(ja.at("augmented_values"), jb.at("augmented_values"));
  // --delay 1 exports the augmented MDP: j = n·m = 4 states, j·m = 8 rows of P̄.
  r = Run(fmt::format("verify --mdp {} --delay 1 --export-madupite {} --export-madupite-int 64 --quiet", mdp,
                      dir.string()));
  ASSERT_EQ(r.exit_status, 0) << r.err;
  EXPECT_EQ(fs::file_size(dir / "g.bin"), 32u + 4 * 8 + 8 * 16);
  r = Run(fmt::format("verify {} --madupite-mode mincost --delay 0 --json {} --quiet", files, a));
  EXPECT_EQ(r.exit_status, 0) << r.err;
  EXPECT_EQ(json::parse(ReadAll(a)).at("num_states"), 4);
}

// The export is one of the run's outputs: all of them appear, or none does. A g.bin that
// cannot be replaced (a folder is in its place) is refused before the run, leaving no P.bin,
// options file or JSON behind; so is an export over the memory limit.
TEST_F(CliTest, MadupiteExportIsAllOrNothingWithTheOtherOutputs) {
  const fs::path dir = dir_ / "madupite";
  fs::create_directories(dir / "g.bin");
  const std::string out = (dir_ / "v.json").string();
  RunResult r = Run(fmt::format("verify --toy ring --delay 1 --export-madupite {} --json {} --quiet", dir.string(), out));
  EXPECT_EQ(r.exit_status, 2) << r.err;
  EXPECT_NE(r.err.find("g.bin"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(dir / "P.bin"));
  EXPECT_FALSE(fs::exists(dir / "madupite.options"));
  EXPECT_TRUE(fs::is_directory(dir / "g.bin"));
  fs::remove(dir / "g.bin");
  // j = 17496: the run alone needs about 3.6 MiB, with the export (B, R-bar, the files) 7.1 MiB.
  const std::string big = "verify --garnet 8,3,2 --delay 7 --engine matrix-free --memory-limit 5M --quiet";
  EXPECT_EQ(Run(big).exit_status, 0);
  r = Run(fmt::format("{} --export-madupite {} --json {}", big, dir.string(), out));
  EXPECT_EQ(r.exit_status, 2) << r.err;
  EXPECT_NE(r.err.find("then exporting the augmented MDP for madupite"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_TRUE(fs::is_empty(dir));
}

TEST_F(CliTest, BadMadupiteInputIsRejectedWithOneLineAndStatus2) {
  const std::string mdp = Write("good.json", kGoodMdp);
  const fs::path dir = dir_ / "madupite";
  fs::create_directories(dir);
  ASSERT_EQ(Run(fmt::format("verify --mdp {} --delay 0 --export-madupite {} --quiet", mdp, dir.string())).exit_status, 0);
  const std::string good = ReadAll(dir / "P.bin"), cost = (dir / "g.bin").string();
  // 32-bit layout: header 16 bytes, 4 row counts, 6 column indices, 6 values.
  const std::size_t counts = 16, columns = 32, values = 56;
  const auto put32 = bpql::testing::WithBigEndian32;
  const auto put_double = bpql::testing::WithBigEndianDouble;
  struct Case {
    const char* name;
    std::string bytes;  // the P file; empty: the good one
    std::string options;
    std::string expect;
  };
  const std::string modes = "--madupite-mode maxreward";
  const std::vector<Case> cases = {
      {"truncated", good.substr(0, good.size() - 8), modes, "bad.bin: 96 bytes, but the header"},
      {"class id", put32(good, 0, 42), modes, "bad.bin: class id"},
      {"negative count", put32(good, counts, static_cast<std::uint32_t>(-2)), modes, "bad.bin: row 0: entry count -2"},
      {"column range", put32(good, columns + 4, 7), modes, "bad.bin: row 0, entry 1: column 7 is out of range 0..1"},
      {"non-finite", put_double(good, values + 8, std::numeric_limits<double>::infinity()), modes, "bad.bin: row 0, column 1"},
      {"not stochastic", put_double(good, values, 0.25), modes, "bad.bin: row 0 (s = 0, a = 0): probabilities sum to"},
      {"no mode", "", "", "--madupite-mode: needed"},
      {"bad mode", "", "--madupite-mode max", "--madupite-mode: 'max' is not maxreward or mincost"},
      {"gamma", "", modes + " --discount 1.5", "--discount"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string p = Write("bad.bin", c.bytes.empty() ? good : c.bytes);
    const std::string out = (dir_ / "never.json").string();
    for (const char* command : {"verify", "learn", "sweep"}) {
      SCOPED_TRACE(command);
      const std::string json_option = std::string(command) == "sweep" ? "" : "--json " + out;  // sweep has none
      const RunResult r = Run(fmt::format("{} --madupite-prob {} --madupite-cost {} {} {}", command, p, cost,
                                          c.options, json_option));
      EXPECT_EQ(r.exit_status, 2) << r.err;
      EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
      EXPECT_NE(r.err.find(c.expect), std::string::npos) << r.err;
      EXPECT_FALSE(fs::exists(out));
    }
  }
  const std::vector<std::pair<std::string, std::string>> refusals = {
      {"verify --madupite-prob " + cost + " " + modes, "--madupite-cost: needed"},
      {"verify --toy ring " + modes, "--madupite-mode: only used with"},
      {"verify --toy ring --madupite-prob " + cost + " --madupite-cost " + cost + " " + modes, "at most one"},
      {"verify --export-madupite " + (dir_ / "absent").string(), "--export-madupite: "},
      {"verify --export-madupite " + dir.string() + " --export-madupite-int 16", "--export-madupite-int must be 32 or 64, not '16'"},
  };
  for (const auto& [args, expect] : refusals) {
    SCOPED_TRACE(args);
    const RunResult r = Run(args);
    EXPECT_EQ(r.exit_status, 2) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_NE(r.err.find(expect), std::string::npos) << r.err;
  }
}

}  // namespace
}  // namespace bpql
