// Reads that refuse what is not a regular file, writes that are all or nothing, and names
// made safe to print.
#include "bpql/support/file_io.hpp"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <fcntl.h>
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

// A symbolic link is written through: what it points to gets the new content and the link
// stays a link (renaming the staged file over the link would have replaced it). Relative and
// absolute links, a chain, and a dangling link whose target is then created.
TEST_F(FileIoTest, ALinkIsWrittenThroughAndStaysALink) {
  fs::create_directories(dir_ / "real");
  std::ofstream(Path("real/x.json")) << "old";
  fs::create_symlink("real/x.json", dir_ / "relative");
  fs::create_symlink(dir_ / "relative", dir_ / "chain");
  fs::create_symlink(dir_ / "real" / "new.json", dir_ / "dangling");
  ASSERT_TRUE(WriteFileAtomically(Path("relative"), "one").ok());
  EXPECT_EQ(Read(Path("real/x.json")), "one");
  ASSERT_TRUE(WriteFileAtomically(Path("chain"), "two").ok());
  EXPECT_EQ(Read(Path("real/x.json")), "two");
  ASSERT_TRUE(WriteFileAtomically(Path("dangling"), "three").ok());
  EXPECT_EQ(Read(Path("real/new.json")), "three");
  for (const char* link : {"relative", "chain", "dangling"}) EXPECT_TRUE(fs::is_symlink(dir_ / link)) << link;
  EXPECT_EQ(Names(), (std::vector<std::string>{"chain", "dangling", "real", "relative"}));
  std::vector<std::string> real;
  for (const auto& e : fs::directory_iterator(dir_ / "real")) real.push_back(e.path().filename().string());
  std::sort(real.begin(), real.end());
  EXPECT_EQ(real, (std::vector<std::string>{"new.json", "x.json"})) << "no temporary left beside the target";
  OutputTarget t;
  ASSERT_TRUE(ResolveOutputTarget(Path("chain"), &t).ok());
  EXPECT_EQ(t.kind, OutputTarget::Kind::kFile);
  EXPECT_EQ(fs::weakly_canonical(t.path), fs::weakly_canonical(dir_ / "real" / "x.json"));
  // A loop of links is refused, naming the path.
  fs::create_symlink(dir_ / "loop-b", dir_ / "loop-a");
  fs::create_symlink(dir_ / "loop-a", dir_ / "loop-b");
  const Status loop = WriteFileAtomically(Path("loop-a"), "x");
  EXPECT_FALSE(loop.ok());
  EXPECT_NE(loop.message().find("too many levels of symbolic links"), std::string::npos) << loop.message();
  EXPECT_FALSE(CheckWritableOutput(Path("loop-a"), "--json").ok());
}

// /dev/stdout, /dev/fd/N and /proc/self/fd/N are this process's descriptors: written where the
// descriptor is open (here a file and a pipe), never replaced by a file of their own.
TEST_F(FileIoTest, DescriptorNamesAreWrittenWhereTheDescriptorIsOpen) {
  const int fd = ::open(Path("redirected").c_str(), O_CREAT | O_WRONLY | O_TRUNC | O_CLOEXEC, 0644);
  ASSERT_GE(fd, 0);
  struct stat before {};
  ASSERT_EQ(::fstat(fd, &before), 0);
  ASSERT_TRUE(WriteFileAtomically("/proc/self/fd/" + std::to_string(fd), "first ").ok());
  ASSERT_TRUE(WriteFileAtomically("/dev/fd/" + std::to_string(fd), "second").ok());
  struct stat after {};
  ASSERT_EQ(::stat(Path("redirected").c_str(), &after), 0);
  EXPECT_EQ(after.st_ino, before.st_ino) << "the file the descriptor is open on was replaced";
  EXPECT_EQ(Read(Path("redirected")), "first second") << "the writes share the descriptor's offset";
  EXPECT_TRUE(fs::is_symlink("/dev/fd")) << "/dev/fd is untouched";
  int pipe_fds[2];
  ASSERT_EQ(::pipe2(pipe_fds, O_CLOEXEC), 0);
  ASSERT_TRUE(WriteFileAtomically("/proc/self/fd/" + std::to_string(pipe_fds[1]), "through a pipe").ok());
  char buffer[64] = {};
  EXPECT_EQ(::read(pipe_fds[0], buffer, sizeof buffer), 14);
  EXPECT_EQ(std::string(buffer), "through a pipe");
  // Checked before the work: a closed descriptor, and one open for reading only.
  EXPECT_TRUE(CheckWritableOutput("/dev/fd/" + std::to_string(fd), "--json").ok());
  const Status read_only = CheckWritableOutput("/proc/self/fd/" + std::to_string(pipe_fds[0]), "--json");
  EXPECT_NE(read_only.message().find("open for reading only"), std::string::npos) << read_only.message();
  ::close(pipe_fds[0]);
  ::close(pipe_fds[1]);
  const Status closed = CheckWritableOutput("/proc/self/fd/" + std::to_string(pipe_fds[1]), "--json");
  EXPECT_NE(closed.message().find("is not open"), std::string::npos) << closed.message();
  ::close(fd);
  OutputTarget t;
  ASSERT_TRUE(ResolveOutputTarget("/dev/stdout", &t).ok());
  EXPECT_EQ(t.kind, OutputTarget::Kind::kDescriptor);
  EXPECT_EQ(t.fd, 1);
  ASSERT_TRUE(ResolveOutputTarget("-", &t).ok());
  EXPECT_EQ(t.fd, 1);
}

// The up-front check makes the staging name the write will make: a name too long for the file
// system is refused before the work, and the check leaves nothing behind.
TEST_F(FileIoTest, TheCheckCreatesTheStagingNameTheWriteWillUse) {
  const std::string at_limit = Path(std::string(255, 'a'));  // fits; its staging name does not
  const Status too_long = CheckWritableOutput(at_limit, "--json");
  EXPECT_EQ(too_long.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(too_long.message().find("File name too long"), std::string::npos) << too_long.message();
  EXPECT_FALSE(WriteFileAtomically(at_limit, "x").ok()) << "the check and the write agree";
  EXPECT_FALSE(CheckWritableOutput(Path(std::string(300, 'b')), "--json").ok());
  EXPECT_TRUE(CheckWritableOutput(Path(std::string(200, 'c')), "--json").ok());
  EXPECT_TRUE(Names().empty());
}

// Two outputs that reach one file are refused naming both options: through a link, through
// "..", or spelled twice. Character devices (a terminal, /dev/null) may take both.
TEST_F(FileIoTest, TwoOutputsOfOneFileAreRefusedNamingBoth) {
  fs::create_directories(dir_ / "sub");
  std::ofstream(Path("x.json")) << "x";
  fs::create_symlink(dir_ / "x.json", dir_ / "link");
  for (const auto& [a, b] : {std::pair{Path("x.json"), Path("link")}, std::pair{Path("x.json"), Path("sub/../x.json")},
                             std::pair{Path("new.json"), Path("sub/../new.json")}}) {
    const Status st = CheckWritableOutputs({{"--json", a}, {"--write-mdp", b}});
    EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << a << " " << b;
    EXPECT_NE(st.message().find("--json"), std::string::npos) << st.message();
    EXPECT_NE(st.message().find("--write-mdp"), std::string::npos) << st.message();
    EXPECT_NE(st.message().find("same file"), std::string::npos) << st.message();
  }
  EXPECT_TRUE(CheckWritableOutputs({{"--json", Path("a.json")}, {"--write-mdp", Path("b.json")}}).ok());
  EXPECT_TRUE(CheckWritableOutputs({{"--json", "/dev/null"}, {"--write-mdp", "/dev/null"}}).ok());
  EXPECT_FALSE(fs::exists(dir_ / "new.json"));
}

TEST_F(FileIoTest, IsValidUtf8AcceptsWellFormedTextOnly) {
  for (const char* good : {"", "plain", "caf\xc3\xa9", "\xe2\x82\xac", "\xf0\x9f\x98\x80", "\x7f\x01"})
    EXPECT_TRUE(IsValidUtf8(good)) << PrintableText(good);
  for (const char* bad : {"\xff", "caf\xe9", "\xc3", "\x80", "\xc0\xaf", "\xe0\x80\xaf", "\xed\xa0\x80",
                          "\xf4\x90\x80\x80", "\xf8\x88\x80\x80\x80"})
    EXPECT_FALSE(IsValidUtf8(bad)) << PrintableText(bad);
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
