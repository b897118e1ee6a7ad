// ParseArguments (src/cli/parse_options.cpp): every malformed word is
// refused as bad input naming the option (or the word), and nothing malformed passes.
#include "cli/parse_options.hpp"
#include "cli/commands.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

#include "bpql/support/random.hpp"

namespace bpql::cli {
namespace {

namespace po = boost::program_options;

struct Values {
  int count = 0;
  std::int64_t steps = 0;
  double rate = 0.0;
  std::string name;
  bool flag = false;
  std::vector<std::string> words;
};

po::options_description Describe(Values& v) {
  po::options_description desc("test");
  desc.add_options()("count", po::value(&v.count))("steps", po::value(&v.steps))("rate", po::value(&v.rate))(
      "name", po::value(&v.name))("flag", po::bool_switch(&v.flag))("words", po::value(&v.words));
  return desc;
}

Status Parse(const std::vector<std::string>& args, Values* v, bool positional = false) {
  po::options_description desc = Describe(*v);
  po::positional_options_description words;
  words.add("words", -1);
  po::variables_map vm;
  return ParseArguments("test", desc, args, &vm, positional ? &words : nullptr);
}

void ExpectRefused(const std::vector<std::string>& args, const std::string& named) {
  Values v;
  const Status st = Parse(args, &v);
  std::string shown;
  for (const auto& a : args) shown += a + " ";
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << shown;
  EXPECT_NE(st.message().find(named), std::string::npos) << shown << ": " << st.message();
  EXPECT_NE(st.message().find("(bpql test "), std::string::npos) << st.message();
  EXPECT_EQ(st.message().find('\n'), std::string::npos) << st.message();
}

TEST(ParseOptionsTest, WellFormedValuesAreStored) {
  Values v;
  ASSERT_TRUE(Parse({"--count", "-7", "--steps", "12345678901", "--rate=2.5e-3", "--name", "a b", "--flag"}, &v).ok());
  EXPECT_EQ(v.count, -7);
  EXPECT_EQ(v.steps, 12345678901);
  EXPECT_EQ(v.rate, 2.5e-3);
  EXPECT_EQ(v.name, "a b");
  EXPECT_TRUE(v.flag);
  Values w;
  ASSERT_TRUE(Parse({"one", "--count", "1", "two"}, &w, /*positional=*/true).ok());
  EXPECT_EQ(w.words, (std::vector<std::string>{"one", "two"}));
}

// Malformed numbers, fixed and random: never stored, always refused naming the option.
TEST(ParseOptionsTest, EveryMalformedNumberIsRefusedNamingTheOption) {
  for (const char* bad : {"x", "1x", "1.5", "1e3", "0x10", "1,5", "99999999999", "--"}) ExpectRefused({"--count", bad}, "--count");
  for (const char* bad : {"x", "1x", "1.5", "99999999999999999999", "12 34"}) ExpectRefused({"--steps", bad}, "--steps");
  for (const char* bad : {"x", "1.2.3", "1e", "1,5", "e5", "0.5x"}) ExpectRefused({"--rate", bad}, "--rate");
  Rng rng(12);
  const std::string alphabet = "abcdfghjklmopqrstuvwxyz.,:;!?'\"\\ /()[]{}<>=+*&%$#@~`|^";
  for (int trial = 0; trial < 300; ++trial) {
    std::string word(1, "bcdfghjklmopqrstuvwxyz"[rng.UniformInt(22)]);  // not inf, nan or a digit
    const int length = static_cast<int>(rng.UniformInt(8));
    for (int k = 0; k < length; ++k) {
      const std::uint64_t pick = rng.UniformInt(alphabet.size() + 10);
      word += pick < alphabet.size() ? alphabet[pick] : static_cast<char>('0' + (pick - alphabet.size()));
    }
    for (const char* option : {"--count", "--steps", "--rate"}) ExpectRefused({option, word}, option);
  }
}

TEST(ParseOptionsTest, MissingValuesUnknownOptionsAndRepeatsAreRefusedNamingTheOption) {
  ExpectRefused({"--count"}, "--count");
  ExpectRefused({"--rate", "1", "--steps"}, "--steps");
  ExpectRefused({"--bogus", "1"}, "--bogus");
  ExpectRefused({"--count", "1", "--count", "2"}, "--count");
  ExpectRefused({"--flag=maybe"}, "--flag");
}

// An empty value is refused for every option that takes one and for positional words, never
// read as "the default" (issue 29: `--mdp ""` ran the built-in MDP, `--threads ""` was unset).
TEST(ParseOptionsTest, EmptyValuesAreRefusedNamingTheOption) {
  for (const char* option : {"--count", "--steps", "--rate", "--name", "--words"}) {
    ExpectRefused({option, ""}, std::string(option) + ": the value is empty");
    ExpectRefused({std::string(option) + "="}, option);  // Boost refuses that form itself, naming the option
  }
  ExpectRefused({"--name", "x", "--words", "a", "--words", ""}, "--words: the value is empty");
  Values v;
  const Status st = Parse({"one", ""}, &v, /*positional=*/true);
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("argument 2: the value is empty"), std::string::npos) << st.message();
  Values w;
  ASSERT_TRUE(Parse({"--name", " "}, &w).ok()) << "a blank is a value, left to the option's own check";
}

// Without positional words, a stray word (a typo, a value that lost its option) is refused
// naming the word; printed, control characters in it are escaped.
TEST(ParseOptionsTest, StrayWordsAreRefusedNamingThem) {
  ExpectRefused({"pendulum"}, "unexpected argument 'pendulum' (bpql test takes options only; --help lists them)");
  ExpectRefused({"--count", "1", "2"}, "unexpected argument '2'");
  ExpectRefused({"--flag", "x\x1b[2J"}, "unexpected argument 'x\x1b[2J'");
  Values v;
  po::options_description desc = Describe(v);
  po::variables_map vm;
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(ReportFailure("test", ParseArguments("test", desc, {"--flag", "x\x1b[2J"}, &vm)), 2);
  EXPECT_EQ(::testing::internal::GetCapturedStderr(),
            "bpql test: unexpected argument 'x\\x1b[2J' (bpql test takes options only; --help lists them)\n");
}

}  // namespace
}  // namespace bpql::cli
