// BuildVersion and BuildCommit (include/bpql/support/version.hpp), against the source tree read
// independently: the version on CMakeLists.txt's project() line, the commit from git's files.
#include "bpql/support/version.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <regex>
#include <string>

namespace bpql {
namespace {

namespace fs = std::filesystem;

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

TEST(VersionTest, TheVersionIsTheCMakeProjectVersion) {
  const std::string cmake = ReadText(fs::path(BPQL_SOURCE_DIR) / "CMakeLists.txt");
  std::smatch match;
  ASSERT_TRUE(std::regex_search(cmake, match, std::regex(R"(project\(bpql VERSION ([0-9]+\.[0-9]+\.[0-9]+))")));
  EXPECT_EQ(std::string(BuildVersion()), match[1].str());
}

// HEAD's commit read from git's own files: a loose ref or packed-refs ("" when unreadable).
std::string HeadCommit(const fs::path& git) {
  std::string head = ReadText(git / "HEAD");
  while (!head.empty() && (head.back() == '\n' || head.back() == '\r')) head.pop_back();
  if (head.rfind("ref: ", 0) != 0) return head;  // a detached HEAD holds the commit itself
  const std::string ref = head.substr(5);
  std::string loose = ReadText(git / ref);
  if (!loose.empty()) return loose.substr(0, 40);
  const std::string packed = ReadText(git / "packed-refs");
  std::smatch match;
  if (std::regex_search(packed, match, std::regex("([0-9a-f]{40}) " + ref + "\n"))) return match[1].str();
  return "";
}

TEST(VersionTest, ABuildConfiguredInAGitCheckoutNamesItsHeadCommit) {
  const std::string commit = BuildCommit();
  const fs::path git = fs::path(BPQL_SOURCE_DIR) / ".git";
  if (!fs::exists(git)) {
    EXPECT_EQ(commit, "unknown");  // an unpacked source archive
    return;
  }
  if (!fs::is_directory(git)) GTEST_SKIP() << "a git worktree (.git is a file)";
  // CMake configures again when HEAD moves, so a build that is up to date names HEAD.
  EXPECT_EQ(commit, HeadCommit(git));
  EXPECT_TRUE(std::regex_match(commit, std::regex("[0-9a-f]{40}"))) << commit;
}

}  // namespace
}  // namespace bpql
