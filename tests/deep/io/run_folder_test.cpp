#include "bpql/deep/io/run_folder.hpp"

#include <sys/resource.h>
#include <sys/wait.h>
#include <signal.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

namespace bpql::deep {
namespace {

namespace fs = std::filesystem;

fs::path TempDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("bpql_run_folder_" + name + "_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void WriteFile(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}

// Writes `text` as a checksummed file.
Status WriteText(const fs::path& path, const std::string& text) {
  return WriteChecksummedFile(path.string(), [&](std::ostream& out) {
    out << text;
    return Status::Ok();
  });
}

// Reads a checksummed file of text back (all of its payload).
Status ReadText(const fs::path& path, std::string* text) {
  return ReadChecksummedFile(path.string(), [&](std::istream& in) {
    *text = std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    return Status::Ok();
  });
}

TEST(RunFolderTest, ChecksumDependsOnEveryByteAndNotOnHowTheStreamIsCut) {
  const std::string text = "the quick brown fox jumps over the lazy dog, 0123456789";
  Checksum whole;
  whole.Update(text.data(), text.size());
  for (std::size_t cut = 0; cut <= text.size(); ++cut) {
    Checksum pieces;
    pieces.Update(text.data(), cut);
    pieces.Update(text.data() + cut, text.size() - cut);
    EXPECT_EQ(pieces.Final(), whole.Final()) << cut;
  }
  for (std::size_t i = 0; i < text.size(); ++i) {
    std::string changed = text;
    changed[i] ^= 1;
    Checksum other;
    other.Update(changed.data(), changed.size());
    EXPECT_NE(other.Final(), whole.Final()) << i;
  }
  Checksum shorter;
  shorter.Update(text.data(), text.size() - 1);
  EXPECT_NE(shorter.Final(), whole.Final());
  std::string zeros(16, '\0');
  Checksum z8, z16;
  z8.Update(zeros.data(), 8);
  z16.Update(zeros.data(), 16);
  EXPECT_NE(z8.Final(), z16.Final());  // the length counts too
}

TEST(RunFolderTest, ChecksummedFilesRoundTripAndDamageIsRefusedWithThePath) {
  const fs::path dir = TempDir("sum");
  const fs::path file = dir / "data.bin";
  const std::string text(1000, 'x');
  ASSERT_TRUE(WriteText(file, text).ok());
  EXPECT_EQ(fs::file_size(file), text.size() + kChecksumTrailerBytes);
  std::string back;
  ASSERT_TRUE(ReadText(file, &back).ok());
  EXPECT_EQ(back, text);
  const std::string good = ReadFile(file);

  // A flipped byte in the payload.
  std::string damaged = good;
  damaged[500] = 'y';
  WriteFile(file, damaged);
  Status s = ReadText(file, &back);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find(file.string() + ": checksum mismatch"), std::string::npos) << s.message();
  // Cut anywhere: short of a trailer, or with the trailer's length not matching.
  for (std::size_t keep : {std::size_t{0}, std::size_t{10}, good.size() - 1, good.size() - 30}) {
    WriteFile(file, good.substr(0, keep));
    s = ReadText(file, &back);
    EXPECT_FALSE(s.ok()) << keep;
    EXPECT_EQ(s.message().rfind(file.string() + ": ", 0), 0u) << s.message();
  }
  // Bytes appended after the trailer.
  WriteFile(file, good + "junk");
  EXPECT_FALSE(ReadText(file, &back).ok());
  // A payload that the parser does not read to its end.
  WriteFile(file, good);
  s = ReadChecksummedFile(file.string(), [](std::istream& in) {
    char c;
    in.read(&c, 1);
    return Status::Ok();
  });
  EXPECT_NE(s.message().find("999 bytes of data left over"), std::string::npos) << s.message();
  // The parser's refusal is prefixed with the path.
  s = ReadChecksummedFile(file.string(), [](std::istream&) { return Status::InvalidArgument("network: bad layer size"); });
  EXPECT_EQ(s.message(), file.string() + ": network: bad layer size");
  // A folder is not a file.
  s = ReadText(dir, &back);
  EXPECT_NE(s.message().find("not a regular file"), std::string::npos) << s.message();
  // A writer's refusal leaves the old file alone.
  s = WriteChecksummedFile(file.string(), [](std::ostream& out) {
    out << "partial";
    return Status::NonFinite("parameter 3 is nan");
  });
  EXPECT_EQ(s.code(), StatusCode::kNonFinite);
  EXPECT_EQ(s.message(), file.string() + ": parameter 3 is nan");
  EXPECT_EQ(ReadFile(file), good);
  fs::remove_all(dir);
}

// Runs `body` in a child process and returns its exit status (-1 unless it exited).
template <typename Body>
int InChild(Body body) {
  const pid_t pid = fork();
  if (pid == 0) {
    body();
    _exit(0);
  }
  int raw = 0;
  waitpid(pid, &raw, 0);
  return WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
}

void MakeFolder(const fs::path& dir, const std::string& content) {
  fs::create_directories(dir);
  WriteFile(dir / "a.txt", content);
  WriteFile(dir / "b.txt", content + content);
}

TEST(RunFolderTest, CommitFolderSwapsAWholeFolderIn) {
  const fs::path dir = TempDir("commit");
  const std::string target = (dir / "resume").string(), staged = (dir / "resume.tmp").string();
  for (bool exchange : {true, false}) {
    fs::remove_all(target);
    ASSERT_TRUE(StageFolder(staged).ok());
    MakeFolder(staged, "first");
    ASSERT_TRUE(CommitFolder(staged, target, "x", exchange).ok());  // no target yet: a rename
    EXPECT_EQ(ReadFile(fs::path(target) / "a.txt"), "first");
    WriteFile(staged + "-junk", "");
    ASSERT_TRUE(StageFolder(staged).ok());
    EXPECT_TRUE(fs::is_empty(staged));
    MakeFolder(staged, "second");
    ASSERT_TRUE(CommitFolder(staged, target, "x", exchange).ok());
    EXPECT_EQ(ReadFile(fs::path(target) / "b.txt"), "secondsecond");
    EXPECT_FALSE(fs::exists(staged));
    EXPECT_FALSE(fs::exists(target + ".old"));
  }
  fs::remove_all(dir);
}

// A kill at each step of a folder replacement leaves a state that RepairFolder turns into a
// whole folder: the old one before the swap, the new one after it.
TEST(RunFolderTest, AKillAtEveryStepOfAReplacementIsRepaired) {
  const fs::path dir = TempDir("repair");
  const std::string target = (dir / "checkpoint").string(), staged = (dir / "checkpoint.tmp").string();
  struct Case {
    const char* point;
    bool exchange;
    const char* expected;
  };
  for (const Case& c : {Case{"x-staged", true, "old"}, Case{"x-swapped", true, "new"}, Case{"x-staged", false, "old"},
                        Case{"x-swapped", false, "new"}}) {
    fs::remove_all(target);
    MakeFolder(target, "old");
    ASSERT_TRUE(StageFolder(staged).ok());
    MakeFolder(staged, "new");
    const int status = InChild([&] {
      SetFaultPointForTesting(c.point);
      (void)CommitFolder(staged, target, "x", c.exchange);
    });
    EXPECT_EQ(status, 137) << c.point;
    if (!c.exchange && std::string(c.point) == "x-swapped") {
      // The two-rename replacement, killed between its renames: no target at all.
      EXPECT_FALSE(fs::exists(target));
      EXPECT_TRUE(fs::exists(target + ".old"));
    }
    std::string actions;
    ASSERT_TRUE(RepairFolder(target, &actions).ok());
    EXPECT_EQ(ReadFile(fs::path(target) / "a.txt"), c.expected) << c.point << " " << c.exchange;
    EXPECT_EQ(ReadFile(fs::path(target) / "b.txt"), std::string(c.expected) + c.expected);
    EXPECT_FALSE(fs::exists(staged));
    EXPECT_FALSE(fs::exists(target + ".old"));
    EXPECT_FALSE(actions.empty());
  }
  // An unfinished first save (no target, no .old) is removed; a lone .old is put back.
  fs::remove_all(target);
  MakeFolder(staged, "half");
  std::string actions;
  ASSERT_TRUE(RepairFolder(target, &actions).ok());
  EXPECT_FALSE(fs::exists(staged));
  EXPECT_FALSE(fs::exists(target));
  MakeFolder(target + ".old", "old");
  ASSERT_TRUE(RepairFolder(target, &actions).ok());
  EXPECT_EQ(ReadFile(fs::path(target) / "a.txt"), "old");
  // Nothing to repair: nothing done.
  actions.clear();
  ASSERT_TRUE(RepairFolder(target, &actions).ok());
  EXPECT_EQ(actions, "");
  fs::remove_all(dir);
}

TEST(RunFolderTest, TheLockIsExclusive) {
  const fs::path dir = TempDir("lock");
  {
    RunFolderLock first, second;
    ASSERT_TRUE(first.Acquire(dir.string()).ok());
    const Status s = second.Acquire(dir.string());
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
    EXPECT_NE(s.message().find("is locked"), std::string::npos) << s.message();
  }
  RunFolderLock again;  // released with its holder
  EXPECT_TRUE(again.Acquire(dir.string()).ok());
  fs::remove_all(dir);
}

// Issue 29: the lock's file goes with the lock (no empty .lock after a run), and a .lock that
// is a symbolic link is refused, never followed (it created its dangling target).
TEST(RunFolderTest, TheLockLeavesNoFileAndNeverFollowsALink) {
  const fs::path dir = TempDir("lock-file");
  {
    RunFolderLock lock;
    ASSERT_TRUE(lock.Acquire(dir.string()).ok());
    EXPECT_TRUE(fs::is_regular_file(dir / ".lock"));
  }
  EXPECT_FALSE(fs::exists(dir / ".lock"));
  fs::create_symlink(dir / "elsewhere", dir / ".lock");
  RunFolderLock lock;
  const Status s = lock.Acquire(dir.string());
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("is a symbolic link"), std::string::npos) << s.message();
  EXPECT_FALSE(fs::exists(dir / "elsewhere"));
  fs::remove_all(dir);
}

TEST(RunFolderTest, RunFilesAreFoundAndRemovedButNotOthers) {
  const fs::path dir = TempDir("files");
  std::string found;
  EXPECT_FALSE(HoldsRunFiles(dir.string(), &found));
  WriteFile(dir / "eval.csv", "x");
  fs::create_directories(dir / "resume.tmp");
  WriteFile(dir / "notes.txt", "mine");
  EXPECT_TRUE(HoldsRunFiles(dir.string(), &found));
  EXPECT_EQ(found, "eval.csv, resume.tmp");
  ASSERT_TRUE(RemoveRunFiles(dir.string()).ok());
  EXPECT_FALSE(HoldsRunFiles(dir.string(), &found));
  EXPECT_TRUE(fs::exists(dir / "notes.txt"));
  fs::remove_all(dir);
}

TEST(RunFolderTest, KeepCsvRowsDropsACutLastLineEvenIfItLooksLikeAStep) {
  const std::string header = "step,a,b";
  std::string kept;
  long rows = 0;
  // "12" is the start of "1200,..." cut by a kill: not a row with step 12.
  ASSERT_TRUE(KeepCsvRows("l.csv", "step,a,b\n400,1,2\n800,3,4\n12", header, 3, 2000, &kept, &rows).ok());
  EXPECT_EQ(kept, "step,a,b\n400,1,2\n800,3,4\n");
  EXPECT_EQ(rows, 2);
  ASSERT_TRUE(KeepCsvRows("l.csv", "step,a,b\n400,1,2\n800,3,4\n1200,5,6\n", header, 3, 800, &kept, &rows).ok());
  EXPECT_EQ(kept, "step,a,b\n400,1,2\n800,3,4\n");
  ASSERT_TRUE(KeepCsvRows("l.csv", "step,a,b\n", header, 3, 800, &kept, &rows).ok());
  EXPECT_EQ(rows, 0);
  Status s = KeepCsvRows("l.csv", "step,a,b\n400,1\n", header, 3, 800, &kept, &rows);
  EXPECT_NE(s.message().find("l.csv: line 2"), std::string::npos) << s.message();
  s = KeepCsvRows("l.csv", "step,a,b\n400,1,2\n300,1,2\n", header, 3, 800, &kept, &rows);
  EXPECT_NE(s.message().find("line 3: step 300 does not follow step 400"), std::string::npos) << s.message();
  s = KeepCsvRows("l.csv", "step,a", header, 3, 800, &kept, &rows);
  EXPECT_NE(s.message().find("header"), std::string::npos) << s.message();
  s = KeepCsvRows("l.csv", "x400,1,2\n", header, 3, 800, &kept, &rows);
  EXPECT_FALSE(s.ok());
}

TEST(RunFolderTest, WriteFailuresNameTheFile) {
  // A full device.
  CsvAppender full;
  ASSERT_TRUE(full.Open("/dev/full").ok());
  Status s = full.Append("100,1,2\n");
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_NE(s.message().find("/dev/full: write failed"), std::string::npos) << s.message();
  // A file-size limit (as a full disk): the checksummed file is refused with its name and
  // the file it would have replaced is left whole.
  const fs::path dir = TempDir("fsize");
  const fs::path file = dir / "replay.bin";
  ASSERT_TRUE(WriteText(file, "old").ok());
  const std::string message_file = (dir / "message").string();
  const int status = InChild([&] {
    signal(SIGXFSZ, SIG_IGN);
    struct rlimit limit {4096, 4096};
    setrlimit(RLIMIT_FSIZE, &limit);
    const Status w = WriteText(file, std::string(100000, 'z'));
    std::ofstream(message_file) << w.message();
    _exit(w.code() == StatusCode::kIoError ? 0 : 1);
  });
  EXPECT_EQ(status, 0);
  EXPECT_NE(ReadFile(message_file).find(file.string() + ": write failed"), std::string::npos) << ReadFile(message_file);
  std::string back;
  ASSERT_TRUE(ReadText(file, &back).ok());
  EXPECT_EQ(back, "old");
  fs::remove_all(dir);
}

TEST(RunFolderTest, FaultPointsCountArrivals) {
  SetFaultPointForTesting("nan-loss:3");
  EXPECT_FALSE(FaultPoison("nan-loss"));
  EXPECT_FALSE(FaultPoison("nan-eval"));
  EXPECT_FALSE(FaultPoison("nan-loss"));
  EXPECT_TRUE(FaultPoison("nan-loss"));
  EXPECT_FALSE(FaultPoison("nan-loss"));
  SetFaultPointForTesting("");
  EXPECT_FALSE(FaultPoison("nan-loss"));
  FaultPoint("file");  // disarmed: returns
  EXPECT_EQ(InChild([] {
              SetFaultPointForTesting("file:2");
              FaultPoint("file");
              FaultPoint("file");
              _exit(5);
            }),
            137);
}

}  // namespace
}  // namespace bpql::deep
