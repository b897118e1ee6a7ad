// `bpql verify --aux-delay n` as a user runs it: the aux_delay object appears only with the
// option and leaves every other key as it was; n = 0 gives the beta values and n = d the
// augmented values; refusals (n outside 0..d, the matrix-free engine) are one line, exit 2 and
// no file.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cli_run.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

class VerifyAuxDelayTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("bpql_aux_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  static json Read(const std::string& path) {
    std::ifstream in(path);
    return json::parse(in);
  }
  fs::path dir_;
};

double MaxDifference(const json& a, const json& b) {
  double worst = 0.0;
  EXPECT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < std::min(a.size(), b.size()); ++i) {
    if (a[i].is_array()) {
      worst = std::max(worst, MaxDifference(a[i], b[i]));
    } else {
      worst = std::max(worst, std::abs(a[i].get<double>() - b[i].get<double>()));
    }
  }
  return worst;
}

TEST_F(VerifyAuxDelayTest, AddsOnlyTheAuxDelayObjectAndMatchesBothEnds) {
  const std::string problem = "--garnet 6,2,3 --seed 5 --delay 2 --policy softmax:3:1 --alpha 0.1 --quiet";
  ASSERT_EQ(testing::Cli("verify " + problem + " --json " + Path("plain.json")).status, 0);
  json plain = Read(Path("plain.json"));
  EXPECT_FALSE(plain.contains("aux_delay"));
  for (int n = 0; n <= 2; ++n) {
    SCOPED_TRACE(n);
    const std::string out = Path("aux" + std::to_string(n) + ".json");
    const testing::CliRun run = testing::Cli(fmt::format("verify {} --aux-delay {} --json {}", problem, n, out));
    ASSERT_EQ(run.status, 0) << run.output;
    json doc = Read(out);
    ASSERT_TRUE(doc.contains("aux_delay"));
    const json aux = doc["aux_delay"];
    EXPECT_EQ(aux["aux_delay"], n);
    const int jn = 6 * (n == 0 ? 1 : n == 1 ? 2 : 4);
    EXPECT_EQ(aux["augmented_states"], jn);
    EXPECT_EQ(aux["values"].size(), static_cast<std::size_t>(jn));
    EXPECT_EQ(aux["q_projected"].size(), static_cast<std::size_t>(jn));
    EXPECT_EQ(aux["q_sampled"].size(), static_cast<std::size_t>(jn));
    EXPECT_TRUE(aux["contraction"]["computed"].get<bool>());
    EXPECT_NEAR(aux["contraction"]["modulus"].get<double>(), 0.9, testing::Tolerance(1e-9));
    // n = 0 is BPQL's beta values and beta Q; n = d the augmented values and Q (1e-10).
    if (n == 0) {
      EXPECT_LT(MaxDifference(aux["values"], doc["beta_values"]), testing::Tolerance(1e-10));
      EXPECT_LT(MaxDifference(aux["q_projected"], doc["beta_q_projected"]), testing::Tolerance(1e-10));
      EXPECT_LT(MaxDifference(aux["q_sampled"], doc["beta_q_sampled"]), testing::Tolerance(1e-10));
    }
    if (n == 2) {
      ASSERT_TRUE(doc["irreducible"].get<bool>());
      EXPECT_LT(MaxDifference(aux["values"], doc["augmented_values"]), testing::Tolerance(1e-10));
      EXPECT_LT(MaxDifference(aux["q_projected"], doc["augmented_q"]), testing::Tolerance(1e-10));
      EXPECT_LT(MaxDifference(aux["q_sampled"], doc["augmented_q"]), testing::Tolerance(1e-10));
    }
    // Every other key is as without the option (timings aside).
    doc.erase("aux_delay");
    for (json* d : {&doc, &plain}) (*d)["diagnostics"].erase("seconds_total"), (*d)["diagnostics"].erase("seconds_beta_q_sampled");
    EXPECT_EQ(doc, plain);
  }
  // The report gains the auxiliary-delay lines only with the option.
  const std::string report = "--garnet 6,2,3 --seed 5 --delay 2";
  EXPECT_EQ(testing::Cli("verify " + report).output.find("Auxiliary delay"), std::string::npos);
  const testing::CliRun with = testing::Cli("verify " + report + " --aux-delay 1");
  EXPECT_NE(with.output.find("Auxiliary delay n = 1"), std::string::npos) << with.output;
  EXPECT_NE(with.output.find("a gamma-contraction"), std::string::npos);
}

TEST_F(VerifyAuxDelayTest, RefusalsAreOneLineWithStatus2AndNoFile) {
  const struct {
    const char* args;
    const char* expect;
  } cases[] = {
      {"--delay 2 --aux-delay 3", "--aux-delay: 3 is not in 0..2"},
      {"--delay 2 --aux-delay -1", "--aux-delay: -1"},
      {"--delay 0 --aux-delay 1", "--aux-delay: 1"},
      {"--delay 2 --aux-delay x", "aux-delay"},
      {"--delay 2 --engine matrix-free --aux-delay 1", "explicit engine"},
      {"--delay 2 --aux-delay 1 --aux-dense-limit -5", "--aux-dense-limit"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.args);
    const std::string out = Path("never.json");
    const testing::CliRun r = testing::Cli(fmt::format("verify --garnet 5,2,2 --seed 1 {} --json {}", c.args, out));
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
    EXPECT_NE(r.output.find(c.expect), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(out));
  }
}

}  // namespace
}  // namespace bpql
