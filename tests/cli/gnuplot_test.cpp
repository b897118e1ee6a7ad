// Drawing with gnuplot (src/cli/gnuplot.cpp): no text from a user ever reaches gnuplot as
// code. The scripts here print what gnuplot received as its string arguments into the
// "picture", so a round trip shows that quotes, backslashes, newlines, backquotes, macros and
// system() calls arrive as the same bytes of data and run nothing.
#include "cli/gnuplot.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "bpql/support/file_io.hpp"
#include "bpql/support/random.hpp"

namespace bpql::cli {
namespace {

namespace fs = std::filesystem;

// Texts built to break out of a quoted gnuplot string or to run something if evaluated.
std::vector<std::string> HostileTexts(const std::string& marker) {
  return {
      "plain title",
      "q'.system('touch " + marker + "').'",
      "d\".system(\"touch " + marker + "\").\"",
      "`touch " + marker + "`",
      "@ARG1 @OUTPUT",
      "back\\slash \\\" \\' \\n",
      "new\nline; system('touch " + marker + "')",
      "semi; set output '/tmp/x'; print 1",
      "ünïcødé ✓",
  };
}

class GnuplotTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("bpql_gnuplot_" + std::to_string(::getpid()) + "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    marker_ = (dir_ / "PWNED").string();
    previous_cwd_ = fs::current_path();
    fs::current_path(dir_);  // gnuplot runs here: a relative `touch PWNED` would land here too
  }
  void TearDown() override {
    fs::current_path(previous_cwd_);
    fs::remove_all(dir_);
  }
  bool Pwned() const { return fs::exists(marker_) || fs::exists(dir_ / "PWNED"); }

  fs::path dir_, previous_cwd_;
  std::string marker_;
};

TEST_F(GnuplotTest, StringArgumentsArriveAsTheSameBytesAndRunNothing) {
  const std::vector<std::string> texts = HostileTexts(marker_);
  for (const std::string& text : texts) {
    SCOPED_TRACE(text);
    std::string printed;
    // ARG2 printed as data; the picture is whatever `set print OUTPUT` wrote.
    const Status st = RunGnuplot("set print OUTPUT\nprint ARG2\nprint strlen(ARG2)\n", {text}, "out.png", &printed);
    ASSERT_TRUE(st.ok()) << st.message();
    EXPECT_EQ(printed.substr(0, text.size() + 1), text + "\n");
    EXPECT_FALSE(Pwned());
  }
  std::string printed;
  const std::vector<std::string> eight(texts.begin(), texts.begin() + 8);  // ARG2..ARG9
  ASSERT_TRUE(RunGnuplot("set print OUTPUT\ndo for [i=2:ARGC] { print value(sprintf('ARG%d', i)) }\n", eight, "o.png",
                         &printed)
                  .ok());
  std::string expected;
  for (const std::string& t : eight) expected += t + "\n";
  EXPECT_EQ(printed, expected);
  EXPECT_FALSE(Pwned());
}

// Data travel as a file the script names DATA, after the string arguments: its numbers are
// read as data, blocks by `index`; with data, at most seven string arguments.
TEST_F(GnuplotTest, DataArriveAsAFileAfterTheArguments) {
  std::string printed;
  const Status st = RunGnuplot(
      "set print OUTPUT\nstats DATA index 1 using 2 nooutput\nprint STATS_records, STATS_sum\nprint ARG2\n",
      {"title"}, "o.png", &printed, "1 10\n2 20\n\n\n3 30\n4 40\n5 50\n");
  ASSERT_TRUE(st.ok()) << st.message();
  EXPECT_EQ(printed, "3 120.0\ntitle\n");
  const std::vector<std::string> eight(8, "x");
  EXPECT_EQ(RunGnuplot("set print OUTPUT\n", eight, "o.png", &printed, "1\n").code(), StatusCode::kInvalidArgument);
}

// Labels joined by JoinGnuplotLabels and split by GnuplotSplitLabels come back as the
// labels made printable, one each, whatever bytes they held (the separator among them).
TEST_F(GnuplotTest, LabelsSplitBackIntoThemselvesWhateverTheirBytes) {
  Rng rng(9);
  for (int trial = 0; trial < 12; ++trial) {
    std::vector<std::string> labels = HostileTexts(marker_);
    std::rotate(labels.begin(), labels.begin() + trial % static_cast<int>(labels.size()), labels.end());
    labels.resize(1 + rng.UniformInt(labels.size()));
    std::string random;
    for (int k = 0; k < 12; ++k) random += static_cast<char>(1 + rng.UniformInt(255));
    labels.push_back(random);
    labels.push_back("");
    labels.push_back("sep\x1finside");
    const std::string joined = JoinGnuplotLabels(labels);
    EXPECT_EQ(static_cast<std::size_t>(std::count(joined.begin(), joined.end(), '\x1f')), labels.size());
    const std::string script = "set print OUTPUT\n" + GnuplotSplitLabels(labels.size()) +
                               "do for [i=1:" + std::to_string(labels.size()) + "] { print '[' . LABEL[i] . ']' }\n";
    std::string printed;
    const Status st = RunGnuplot(script, {"title", joined}, "labels.png", &printed);
    ASSERT_TRUE(st.ok()) << st.message();
    std::string expected;
    for (const std::string& label : labels) expected += fmt::format("[{}]\n", PrintableText(label));
    EXPECT_EQ(printed, expected);
    EXPECT_FALSE(Pwned());
  }
}

// The split fragment is constants and the count only: no label text is ever in a script.
TEST_F(GnuplotTest, TheSplitFragmentIsConstantsAndTheCount) {
  auto with_placeholder = [](std::size_t count) {
    std::string fragment = GnuplotSplitLabels(count);
    for (const std::string& place : {fmt::format("[{}]", count), fmt::format(":{}]", count)}) {
      const std::size_t at = fragment.find(place);
      EXPECT_NE(at, std::string::npos) << fragment;
      if (at != std::string::npos)
        fragment = fragment.substr(0, at + 1) + "N" + fragment.substr(at + place.size() - 1);
    }
    return fragment;
  };
  for (std::size_t count : {7u, 120u, 4321u}) EXPECT_EQ(with_placeholder(count), with_placeholder(99991)) << count;
}

// The picture goes to a private temporary folder (TMPDIR) and the output path is only named
// in messages: quotes, spaces and newlines in either change nothing.
TEST_F(GnuplotTest, PathsWithQuotesAndNewlinesAreOnlyData) {
  const fs::path odd = dir_ / "tmp 'q\" \\ \nx";
  fs::create_directories(odd);
  const char* previous = std::getenv("TMPDIR");
  const std::string saved = previous != nullptr ? previous : "";
  ::setenv("TMPDIR", odd.c_str(), 1);
  std::string printed;
  const Status st = RunGnuplot("set print OUTPUT\nprint 'ok'\n", {}, "a'b\"c\nd.png", &printed);
  const Status failed = RunGnuplot("set print OUTPUT\nthis is not gnuplot\n", {}, "a'b\"c\nd.png", &printed);
  if (previous != nullptr) ::setenv("TMPDIR", saved.c_str(), 1);
  else ::unsetenv("TMPDIR");
  ASSERT_TRUE(st.ok()) << st.message();
  EXPECT_EQ(printed, "ok\n");
  EXPECT_TRUE(fs::is_empty(odd)) << "the temporary folder is removed";
  EXPECT_EQ(failed.code(), StatusCode::kIoError);
  EXPECT_NE(failed.message().find("gnuplot failed on a'b\"c\\x0ad.png: "), std::string::npos) << failed.message();
  EXPECT_EQ(failed.message().find('\n'), std::string::npos) << failed.message();
  EXPECT_FALSE(Pwned());
}

TEST_F(GnuplotTest, FailuresAreOneLineNamingTheOutput) {
  std::string picture = "unchanged";
  Status st = RunGnuplot("print 'nothing drawn'\n", {}, "empty.png", &picture);
  EXPECT_EQ(st.code(), StatusCode::kIoError);
  EXPECT_NE(st.message().find("gnuplot wrote no picture for empty.png"), std::string::npos) << st.message();
  st = RunGnuplot("set print OUTPUT\n", std::vector<std::string>(9, "x"), "many.png", &picture);
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("at most 8"), std::string::npos) << st.message();
}

TEST(GnuplotTerminalTest, TheExtensionChoosesTheTerminalAndAnythingElseIsRefused) {
  const std::pair<const char*, const char*> good[] = {{"a.png", "pngcairo"}, {"b.PNG", "pngcairo"}, {"c.svg", "svg"},
                                                      {"d.Svg", "svg"},      {"e.pdf", "pdfcairo"}, {"dir.x/f.pdf", "pdfcairo"}};
  for (const auto& [path, terminal] : good) {
    std::string chosen;
    ASSERT_TRUE(GnuplotTerminalFor(path, "--plot", &chosen).ok()) << path;
    EXPECT_EQ(chosen.rfind(terminal, 0), 0u) << path << ": " << chosen;
    EXPECT_NE(chosen.find("noenhanced"), std::string::npos) << "labels are drawn as typed: " << chosen;
  }
  for (const char* path : {"a.gif", "png", "a.png.txt", "a.", "", "a.png\x1b"}) {
    std::string chosen = "unchanged";
    const Status st = GnuplotTerminalFor(path, "--out", &chosen);
    EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << path;
    EXPECT_EQ(st.message(), "--out " + PrintableText(path) + ": the extension must be .png, .svg or .pdf (it chooses the format)");
    EXPECT_EQ(chosen, "unchanged");
  }
}

}  // namespace
}  // namespace bpql::cli
