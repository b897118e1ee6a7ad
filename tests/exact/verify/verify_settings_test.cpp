// The options table of verify (src/exact/verify/verify_settings.cpp): its words, ranges,
// defaults and the checks across settings, as both doors see them.
#include "bpql/verify/verify_settings.hpp"

#include <gtest/gtest.h>

#include <set>
#include <string>

namespace bpql {
namespace {

std::span<const OptionRow<VerifySettings>> Rows() { return VerifySettingRows(); }

const OptionRow<VerifySettings>& Row(const char* name) {
  const OptionRow<VerifySettings>* row = FindOption(Rows(), name);
  EXPECT_NE(row, nullptr) << name;
  return *row;
}

TEST(VerifySettingsTest, NamesAreUniqueAndEveryRowHasHelp) {
  std::set<std::string> names;
  for (const OptionRow<VerifySettings>& o : Rows()) {
    EXPECT_TRUE(names.insert(o.name).second) << o.name;
    EXPECT_GT(std::string(o.help).size(), 5u) << o.name;
  }
}

// The defaults are the request's own: a fresh VerifySettings resolves to a VerifyOptions equal
// to the library's defaults, but for the delay (2) and the thread count (the process default).
TEST(VerifySettingsTest, DefaultsResolveToTheLibrarysOptions) {
  VerifySettings s;
  ASSERT_TRUE(CheckOptionRanges(Rows(), s).ok());
  ASSERT_TRUE(ResolveVerifySettings(false, &s).ok());
  const VerifyOptions defaults;
  EXPECT_EQ(s.options.delay, 2);
  EXPECT_EQ(s.options.engine, defaults.engine);
  EXPECT_EQ(s.options.solve.method, defaults.solve.method);
  EXPECT_EQ(s.options.solve.direct_limit, defaults.solve.direct_limit);
  EXPECT_EQ(s.options.explicit_limit, defaults.explicit_limit);
  EXPECT_EQ(s.options.krylov_tolerance, defaults.krylov_tolerance);
  EXPECT_EQ(s.options.iteration.tolerance, defaults.iteration.tolerance);
  EXPECT_EQ(s.options.weight_kind, WeightKind::kStationary);
  EXPECT_EQ(s.options.threads, ScopedParallelThreads::kProcessDefault);
  EXPECT_TRUE(ValidateVerifyOptions(s.options).ok());
}

// Each word maps to its value, and anything else is refused naming the option.
TEST(VerifySettingsTest, WordsParseToTheirValuesOrAreRefusedNamingTheOption) {
  VerifySettings s;
  for (const auto& [word, value] : {std::pair{"auto", VerifyEngine::kAuto}, std::pair{"explicit", VerifyEngine::kExplicit},
                                    std::pair{"matrix-free", VerifyEngine::kMatrixFree},
                                    std::pair{"petsc", VerifyEngine::kPetsc}}) {
    ASSERT_TRUE(ParseOptionText(Row("engine"), word, &s).ok()) << word;
    EXPECT_EQ(static_cast<VerifyEngine>(s.engine), value) << word;
  }
  EXPECT_EQ(ParseOptionText(Row("engine"), "gpu", &s).message(),
            "--engine must be auto, explicit, matrix-free or petsc, not 'gpu'");
  EXPECT_EQ(static_cast<VerifyEngine>(s.engine), VerifyEngine::kPetsc) << "unchanged by a refusal";
  for (const auto& [word, value] : {std::pair{"auto", SolveMethod::kAuto}, std::pair{"direct", SolveMethod::kDirect},
                                    std::pair{"iterative", SolveMethod::kIterative}}) {
    ASSERT_TRUE(ParseOptionText(Row("method"), word, &s).ok()) << word;
    EXPECT_EQ(static_cast<SolveMethod>(s.method), value) << word;
  }
  EXPECT_EQ(ParseOptionText(Row("method"), "lu", &s).message(), "--method must be auto, direct or iterative, not 'lu'");
  EXPECT_EQ(ParseOptionText(Row("threads"), "0", &s).message(),
            "--threads: a thread count must be 'auto' or a whole number from 1 to 64, not '0'");
  EXPECT_EQ(ParseOptionText(Row("memory-limit"), "8Q", &s).message(),
            "--memory-limit: '8Q' is not a positive size like 512M or 8G");
  ASSERT_TRUE(ParseOptionText(Row("memory-limit"), "2K", &s).ok());
  EXPECT_EQ(s.options.memory_limit_bytes, 2048u);
}

TEST(VerifySettingsTest, RangesAreTheRowsAndTheirMessagesNameTheOption) {
  auto refused = [](const char* name, const char* text) {
    VerifySettings s;
    EXPECT_TRUE(ParseOptionText(Row(name), text, &s).ok()) << name << " " << text;
    return CheckOptionRanges(VerifySettingRows(), s).message();
  };
  EXPECT_EQ(refused("delay", "-1"), "--delay: -1 is not >= 0");
  EXPECT_EQ(refused("alpha", "-0.5"), "--alpha: -0.5 is not a finite number >= 0");
  EXPECT_EQ(refused("alpha", "inf"), "--alpha: inf is not a finite number >= 0");
  EXPECT_EQ(refused("tolerance", "0"), "--tolerance: 0 is not in (0, 1]");
  EXPECT_EQ(refused("krylov-tolerance", "2"), "--krylov-tolerance: 2 is not in (0, 1]");
  EXPECT_EQ(refused("max-iterations", "0"), "--max-iterations: 0 is not positive");
  EXPECT_EQ(refused("modulus-iterations", "0"), "--modulus-iterations: 0 is not positive");
  EXPECT_EQ(refused("aux-dense-limit", "-1"), "--aux-dense-limit: -1 is not >= 0");
}

TEST(VerifySettingsTest, ChecksAcrossSettingsNameTheOption) {
  VerifySettings s;
  ASSERT_TRUE(ParseOptionText(Row("aux-delay"), "3", &s).ok());
  EXPECT_TRUE(s.aux_delay_given);
  EXPECT_EQ(ResolveVerifySettings(true, &s).message(), "--aux-delay: 3 is not in 0..2 (0 <= n <= --delay)");
  VerifySettings petsc;
  ASSERT_TRUE(ParseOptionText(Row("engine"), "petsc", &petsc).ok());
  EXPECT_TRUE(ResolveVerifySettings(true, &petsc).ok());
  EXPECT_EQ(ResolveVerifySettings(false, &petsc).message().rfind("--engine: petsc runs from the command line", 0), 0u);
  VerifySettings modulus;
  ASSERT_TRUE(ParseOptionText(Row("petsc-modulus"), "slepc", &modulus).ok());
  EXPECT_EQ(ResolveVerifySettings(true, &modulus).message(), "--petsc-modulus: only with --engine petsc");
}

}  // namespace
}  // namespace bpql
