// Reads that refuse what is not a regular file, writes that are all or nothing, and names
// made safe to print.
#include "bpql/support/file_io.hpp"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace bpql {
namespace {

namespace fs = std::filesystem;

class FileIoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("bpql_file_io_" + std::to_string(::getpid()) + "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  static std::string Read(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }
  // Every name in the folder: a temporary file left behind would show here.
  std::vector<std::string> Names() const {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir_)) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  }
  fs::path dir_;
};

TEST_F(FileIoTest, ReadsRegularFilesAndRefusesEverythingElse) {
  std::ofstream(Path("a.txt")) << "hello";
  std::string text;
  ASSERT_TRUE(ReadRegularFile(Path("a.txt"), &text).ok());
  EXPECT_EQ(text, "hello");
  ASSERT_EQ(::mkfifo(Path("fifo").c_str(), 0600), 0);
  const std::pair<std::string, std::string> refused[] = {{"/dev/zero", "is a character device"},
                                                         {dir_.string(), "is a folder"},
                                                         {Path("fifo"), "is a fifo"},
                                                         {Path("absent"), "cannot be read"}};
  for (const auto& [path, what] : refused) {
    const Status st = ReadRegularFile(path, &text);
    EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << path;
    EXPECT_NE(st.message().find(path + ": " + what), std::string::npos) << st.message();
  }
  const Status big = ReadRegularFile(Path("a.txt"), 4, &text);
  EXPECT_FALSE(big.ok());
  EXPECT_NE(big.message().find("5 bytes, over the input limit of 4"), std::string::npos) << big.message();
}

TEST_F(FileIoTest, AtomicWriteReplacesAndLeavesNoTemporary) {
  const std::string path = Path("out.json");
  ASSERT_TRUE(WriteFileAtomically(path, "first").ok());
  ASSERT_TRUE(WriteFileAtomically(path, "second, longer").ok());
  EXPECT_EQ(Read(path), "second, longer");
  EXPECT_EQ(Names(), std::vector<std::string>{"out.json"});
  // The file gets the mode a plain create would give under the process's umask.
  struct stat st {};
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  const mode_t mask = ::umask(0);
  ::umask(mask);
  EXPECT_EQ(st.st_mode & 0777, 0666 & ~mask);
  // A folder is no target, and a missing folder is reported with the path.
  EXPECT_FALSE(WriteFileAtomically(dir_.string(), "x").ok());
  const Status missing = WriteFileAtomically(Path("no/such/file"), "x");
  EXPECT_EQ(missing.code(), StatusCode::kIoError);
  EXPECT_NE(missing.message().find(Path("no/such/file")), std::string::npos) << missing.message();
}

// A full disk while writing: the old content stays, no temporary is left, and the message
// names the file and the reason. Simulated by a file-size limit in a child process.
TEST_F(FileIoTest, FullDiskKeepsTheOldContent) {
  const std::string path = Path("out.txt");
  ASSERT_TRUE(WriteFileAtomically(path, "old").ok());
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    std::signal(SIGXFSZ, SIG_IGN);
    rlimit limit{1000, 1000};
    ::setrlimit(RLIMIT_FSIZE, &limit);
    const Status st = WriteFileAtomically(path, std::string(1 << 20, 'x'));
    const bool named = st.message().find(path) != std::string::npos && st.message().find("write failed") != std::string::npos;
    _exit(st.ok() ? 10 : named ? 0 : 11);
  }
  int raw = 0;
  ASSERT_EQ(::waitpid(pid, &raw, 0), pid);
  ASSERT_TRUE(WIFEXITED(raw));
  EXPECT_EQ(WEXITSTATUS(raw), 0) << "10: the write succeeded; 11: the message does not name the file and the cause";
  EXPECT_EQ(Read(path), "old");
  EXPECT_EQ(Names(), std::vector<std::string>{"out.txt"});
}

// Staged outputs appear together or not at all.
TEST_F(FileIoTest, StagedOutputsCommitTogetherOrNotAtAll) {
  {
    StagedOutputs out;
    ASSERT_TRUE(out.Stage(Path("a"), "A").ok());
    ASSERT_TRUE(out.Stage(Path("b"), "B").ok());
    EXPECT_TRUE(Names().empty()) << "nothing is visible before Commit";
    ASSERT_TRUE(out.Commit().ok());
  }
  EXPECT_EQ(Read(Path("a")), "A");
  EXPECT_EQ(Read(Path("b")), "B");
  {
    // Destroyed without Commit (a later step failed): nothing changes.
    StagedOutputs out;
    ASSERT_TRUE(out.Stage(Path("a"), "A2").ok());
  }
  EXPECT_EQ(Read(Path("a")), "A");
  {
    // A device that fails the write (/dev/full) is written first, before any rename.
    StagedOutputs out;
    ASSERT_TRUE(out.Stage(Path("a"), "A3").ok());
    ASSERT_TRUE(out.Stage("/dev/full", "data").ok());
    const Status st = out.Commit();
    EXPECT_EQ(st.code(), StatusCode::kIoError);
    EXPECT_NE(st.message().find("/dev/full"), std::string::npos) << st.message();
  }
  EXPECT_EQ(Read(Path("a")), "A");
  EXPECT_EQ(Names(), (std::vector<std::string>{"a", "b"}));
}

TEST_F(FileIoTest, WritabilityIsCheckedUpFront) {
  EXPECT_TRUE(CheckWritableOutput(Path("new.json"), "--json").ok());
  EXPECT_TRUE(CheckWritableOutput("-", "--json").ok());
  EXPECT_TRUE(CheckWritableOutput("/dev/null", "--json").ok());
  const Status empty = CheckWritableOutput("", "--json");
  EXPECT_EQ(empty.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(empty.message().find("--json"), std::string::npos);
  const Status folder = CheckWritableOutput(dir_.string(), "--json");
  EXPECT_NE(folder.message().find("is a folder"), std::string::npos) << folder.message();
  const Status missing = CheckWritableOutput(Path("no/x.json"), "--out");
  EXPECT_NE(missing.message().find("does not exist"), std::string::npos) << missing.message();
  EXPECT_TRUE(Names().empty()) << "checking writes nothing";
}

TEST_F(FileIoTest, PrintableTextEscapesControlsAndKeepsLetters) {
  EXPECT_EQ(PrintableText("plain name-1.json"), "plain name-1.json");
  EXPECT_EQ(PrintableText("a\x1b[31mb"), "a\\x1b[31mb");
  EXPECT_EQ(PrintableText(std::string("n\0l\n\r\t\x7f", 7)), "n\\x00l\\x0a\\x0d\\x09\\x7f");
  EXPECT_EQ(PrintableText("caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\x98\x80"), "caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\x98\x80");
  EXPECT_EQ(PrintableText("\xc2\x9b" "1m"), "\\xc2\\x9b1m") << "C1 control (CSI) escaped";
  EXPECT_EQ(PrintableText("\xff\xc3"), "\\xff\\xc3") << "invalid and cut UTF-8 escaped";
  EXPECT_EQ(PrintableText("\xe0\x80\xaf"), "\\xe0\\x80\\xaf") << "overlong form escaped";
  EXPECT_EQ(PrintableText("\xed\xa0\x80"), "\\xed\\xa0\\x80") << "surrogate escaped";
}

}  // namespace
}  // namespace bpql
