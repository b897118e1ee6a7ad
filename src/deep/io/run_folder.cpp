#include "bpql/deep/io/run_folder.hpp"

#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <istream>
#include <mutex>
#include <ostream>
#include <streambuf>
#include <vector>

#include <fmt/format.h>

#include "bpql/support/file_io.hpp"

namespace bpql::deep {

namespace fs = std::filesystem;

// ---- Fault injection ---------------------------------------------------------------------

namespace {

struct FaultSpec {
  std::string name;
  long count = 1;
  bool stop = false;
  long hits = 0;
};

FaultSpec ParseFaultSpec(const std::string& spec) {
  FaultSpec f;
  std::size_t colon = spec.find(':');
  f.name = spec.substr(0, colon);
  while (colon != std::string::npos) {
    const std::size_t next = spec.find(':', colon + 1);
    const std::string part = spec.substr(colon + 1, next == std::string::npos ? std::string::npos : next - colon - 1);
    if (part == "stop") {
      f.stop = true;
    } else {
      char* end = nullptr;
      const long n = std::strtol(part.c_str(), &end, 10);
      if (end != part.c_str() && *end == '\0' && n > 0) f.count = n;
    }
    colon = next;
  }
  return f;
}

FaultSpec& Fault() {
  static FaultSpec spec = [] {
    const char* v = std::getenv("BPQL_FAULT_POINT");
    return v == nullptr ? FaultSpec() : ParseFaultSpec(v);
  }();
  return spec;
}

// True on the armed arrival at `name`.
bool FaultHit(const char* name) {
  FaultSpec& f = Fault();
  if (f.name.empty() || f.name != name) return false;
  return ++f.hits == f.count;
}

bool FaultNamed(const char* name) { return !Fault().name.empty() && Fault().name == name; }

std::string ErrnoText() { return std::strerror(errno); }

}  // namespace

void FaultPoint(const char* name) {
  if (!FaultHit(name)) return;
  if (Fault().stop) {
    ::raise(SIGSTOP);
    return;
  }
  ::_exit(137);
}

bool FaultPoison(const char* name) { return FaultHit(name); }

void SetFaultPointForTesting(const std::string& spec) { Fault() = spec.empty() ? FaultSpec() : ParseFaultSpec(spec); }

// ---- Checksums -----------------------------------------------------------------------------

namespace {
constexpr std::uint64_t kFnvPrime = 0x100000001b3ULL;
constexpr char kTrailerMagic[8] = {'B', 'P', 'Q', 'L', 'S', 'U', 'M', '1'};

std::uint64_t LoadLittle64(const unsigned char* p) {
  std::uint64_t w = 0;
  for (int i = 7; i >= 0; --i) w = (w << 8) | p[i];
  return w;
}
void StoreLittle64(std::uint64_t w, unsigned char* p) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<unsigned char>(w >> (8 * i));
}
}  // namespace

void Checksum::Update(const void* data, std::size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  length_ += n;
  // Complete a word left over from the previous call first.
  while (n > 0 && pending_bytes_ > 0) {
    pending_ |= static_cast<std::uint64_t>(*p++) << (8 * pending_bytes_);
    --n;
    if (++pending_bytes_ == 8) {
      hash_ = (hash_ ^ pending_) * kFnvPrime;
      pending_ = 0;
      pending_bytes_ = 0;
    }
  }
  for (; n >= 8; n -= 8, p += 8) hash_ = (hash_ ^ LoadLittle64(p)) * kFnvPrime;
  for (; n > 0; --n) pending_ |= static_cast<std::uint64_t>(*p++) << (8 * pending_bytes_++);
}

std::uint64_t Checksum::Final() const {
  std::uint64_t h = hash_;
  if (pending_bytes_ > 0) h = (h ^ pending_) * kFnvPrime;
  h ^= length_;
  // Avalanche (MurmurHash3's finaliser), so that one flipped bit changes about half the bits.
  h ^= h >> 33;
  h *= 0xff51afd7ed558ccdULL;
  h ^= h >> 33;
  h *= 0xc4ceb9fe1a85ec53ULL;
  h ^= h >> 33;
  return h;
}

namespace {

// Forwards writes to another stream buffer and checksums them on the way.
class ChecksummingBuf : public std::streambuf {
 public:
  explicit ChecksummingBuf(std::streambuf* sink) : sink_(sink) {}
  const Checksum& checksum() const { return sum_; }

 protected:
  std::streamsize xsputn(const char* s, std::streamsize n) override {
    const std::streamsize w = sink_->sputn(s, n);
    if (w > 0) sum_.Update(s, static_cast<std::size_t>(w));
    return w;
  }
  int_type overflow(int_type c) override {
    if (traits_type::eq_int_type(c, traits_type::eof())) return traits_type::not_eof(c);
    const char ch = traits_type::to_char_type(c);
    return xsputn(&ch, 1) == 1 ? c : traits_type::eof();
  }

 private:
  std::streambuf* sink_;
  Checksum sum_;
};

}  // namespace

Status WriteChecksummedFile(const std::string& path, const std::function<Status(std::ostream&)>& write) {
  Status payload;
  const Status written = WriteFileAtomically(path, [&](std::ostream& out) {
    ChecksummingBuf buf(out.rdbuf());
    std::ostream hashed(&buf);
    payload = write(hashed);
    if (!payload.ok() || !hashed) {
      out.setstate(std::ios::badbit);  // makes WriteFileAtomically give up and leave `path` alone
      return;
    }
    unsigned char trailer[kChecksumTrailerBytes];
    std::memcpy(trailer, kTrailerMagic, 8);
    StoreLittle64(buf.checksum().length(), trailer + 8);
    StoreLittle64(buf.checksum().Final(), trailer + 16);
    out.write(reinterpret_cast<const char*>(trailer), sizeof trailer);
  });
  if (!payload.ok()) return Status(payload.code(), path + ": " + payload.message());
  BPQL_RETURN_IF_ERROR(written);
  FaultPoint("file");
  return Status::Ok();
}

namespace {

// Reads only the first `limit` bytes of a file stream: the payload before the trailer.
class LimitedBuf : public std::streambuf {
 public:
  LimitedBuf(std::streambuf* source, std::uint64_t limit) : source_(source), left_(limit), buffer_(1 << 16) {}
  std::uint64_t left() const { return left_ + static_cast<std::uint64_t>(egptr() - gptr()); }

 protected:
  int_type underflow() override {
    if (gptr() < egptr()) return traits_type::to_int_type(*gptr());
    if (left_ == 0) return traits_type::eof();
    const std::streamsize want = static_cast<std::streamsize>(std::min<std::uint64_t>(left_, buffer_.size()));
    const std::streamsize got = source_->sgetn(buffer_.data(), want);
    if (got <= 0) return traits_type::eof();
    left_ -= static_cast<std::uint64_t>(got);
    setg(buffer_.data(), buffer_.data(), buffer_.data() + got);
    return traits_type::to_int_type(*gptr());
  }

 private:
  std::streambuf* source_;
  std::uint64_t left_;
  std::vector<char> buffer_;
};

}  // namespace

Status ReadChecksummedFile(const std::string& path, const std::function<Status(std::istream&)>& parse) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) return Status::InvalidArgument(fmt::format("{}: cannot be read ({})", path, ErrnoText()));
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    return Status::InvalidArgument(path + ": is not a regular file");
  }
  const auto size = static_cast<std::uint64_t>(st.st_size);
  auto refuse = [&](const std::string& why) {
    ::close(fd);
    return Status::InvalidArgument(path + ": " + why);
  };
  if (size > MaxInputBytes())
    return refuse(fmt::format("is {} bytes, over the input limit of {} bytes (BPQL_MAX_INPUT_BYTES)", size, MaxInputBytes()));
  if (size < kChecksumTrailerBytes) return refuse(fmt::format("truncated ({} bytes, no checksum trailer)", size));
  unsigned char trailer[kChecksumTrailerBytes];
  if (::pread(fd, trailer, sizeof trailer, static_cast<off_t>(size - sizeof trailer)) != static_cast<ssize_t>(sizeof trailer))
    return refuse(fmt::format("read failed ({})", ErrnoText()));
  if (std::memcmp(trailer, kTrailerMagic, 8) != 0)
    return refuse("no checksum trailer (truncated, damaged, or written by an older version)");
  const std::uint64_t length = LoadLittle64(trailer + 8), expected = LoadLittle64(trailer + 16);
  if (length != size - sizeof trailer)
    return refuse(fmt::format("truncated or padded: the trailer counts {} bytes of data, the file holds {}", length,
                              size - sizeof trailer));
  Checksum sum;
  std::vector<char> chunk(1 << 20);
  std::uint64_t done = 0;
  while (done < length) {
    const std::size_t want = static_cast<std::size_t>(std::min<std::uint64_t>(chunk.size(), length - done));
    const ssize_t r = ::pread(fd, chunk.data(), want, static_cast<off_t>(done));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return refuse(r < 0 ? fmt::format("read failed ({})", ErrnoText()) : std::string("shrank while read"));
    sum.Update(chunk.data(), static_cast<std::size_t>(r));
    done += static_cast<std::uint64_t>(r);
  }
  if (sum.Final() != expected) return refuse("checksum mismatch (the file is damaged)");
  ::close(fd);
  std::filebuf file;
  if (file.open(path, std::ios::in | std::ios::binary) == nullptr) return Status::InvalidArgument(path + ": cannot be read");
  LimitedBuf limited(&file, length);
  std::istream in(&limited);
  Status parsed;
  try {
    parsed = parse(in);
  } catch (const std::exception& e) {
    parsed = Status::InvalidArgument(e.what());
  }
  if (!parsed.ok()) return Status(parsed.code(), path + ": " + parsed.message());
  if (limited.left() != 0) return Status::InvalidArgument(fmt::format("{}: {} bytes of data left over", path, limited.left()));
  return Status::Ok();
}

// ---- Folders -------------------------------------------------------------------------------

RunFolderLock::~RunFolderLock() {
  // The lock file goes with the lock (a finished run leaves no empty .lock): unlinked while
  // still held, so that a process waiting on this inode finds, by Acquire's check, that the
  // path names another file now and tries again.
  if (fd_ >= 0) {
    ::unlink(path_.c_str());
    ::close(fd_);  // closing the descriptor releases the flock
  }
}

Status RunFolderLock::Acquire(const std::string& dir) {
  const std::string path = (fs::path(dir) / ".lock").string();
  for (int attempt = 0; attempt < 100; ++attempt) {
    // O_NOFOLLOW: a .lock that is a symbolic link (dangling or not) is refused, never
    // followed to create or lock what it points to.
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0644);
    if (fd < 0 && errno == ELOOP)
      return Status::InvalidArgument(fmt::format("{}: is a symbolic link; a run folder's lock must be a file of its own", path));
    if (fd < 0) return Status::IoError(fmt::format("{}: cannot be created ({})", path, ErrnoText()));
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const int err = errno;
      ::close(fd);
      if (err == EWOULDBLOCK)
        return Status::InvalidArgument(
            fmt::format("{}: another bpql train (or --resume) is using this run folder ({} is locked)", dir, path));
      return Status::IoError(fmt::format("{}: cannot be locked ({})", path, std::strerror(err)));
    }
    // Locked: but if the holder before us removed the file meanwhile, the lock is on a file
    // that no longer has this name. Only a lock on the file the path names now counts.
    struct stat held {}, named {};
    if (::fstat(fd, &held) == 0 && ::lstat(path.c_str(), &named) == 0 && held.st_dev == named.st_dev &&
        held.st_ino == named.st_ino) {
      if (fd_ >= 0) ::close(fd_);
      fd_ = fd;
      path_ = path;
      FaultPoint("lock-held");
      return Status::Ok();
    }
    ::close(fd);
  }
  return Status::IoError(fmt::format("{}: the lock file kept changing under this process", path));
}

Status CheckRunFolderPath(const std::string& dir) {
  std::error_code ec;
  const fs::file_status link = fs::symlink_status(dir, ec);
  if (ec || !fs::exists(link)) return Status::Ok();  // to be made
  const fs::file_status target = fs::status(dir, ec);
  if (fs::is_symlink(link) && !fs::exists(target)) {
    std::error_code read_ec;
    const fs::path to = fs::read_symlink(dir, read_ec);
    return Status::InvalidArgument(fmt::format("--out {}: is a symbolic link to {}, which does not exist (make that folder, "
                                               "or give another --out)",
                                               PrintableText(dir), PrintableText(read_ec ? "?" : to.string())));
  }
  if (!fs::is_directory(target)) return Status::InvalidArgument(fmt::format("--out {}: not a folder", PrintableText(dir)));
  return Status::Ok();
}

Status StageFolder(const std::string& staged) {
  std::error_code ec;
  fs::remove_all(staged, ec);
  if (ec) return Status::IoError(fmt::format("{}: cannot be removed ({})", staged, ec.message()));
  fs::create_directories(staged, ec);
  if (ec) return Status::IoError(fmt::format("{}: cannot be created ({})", staged, ec.message()));
  return Status::Ok();
}

namespace {
std::string ParentOf(const std::string& path) {
  const fs::path parent = fs::path(path).parent_path();
  return parent.empty() ? std::string(".") : parent.string();
}
Status RenamePath(const std::string& from, const std::string& to) {
  if (std::rename(from.c_str(), to.c_str()) != 0)
    return Status::IoError(fmt::format("{}: cannot be renamed to {} ({})", from, to, ErrnoText()));
  return Status::Ok();
}
Status RemovePath(const std::string& path) {
  std::error_code ec;
  fs::remove_all(path, ec);
  if (ec) return Status::IoError(fmt::format("{}: cannot be removed ({})", path, ec.message()));
  return Status::Ok();
}
bool Exists(const std::string& path) {
  std::error_code ec;
  return fs::exists(fs::symlink_status(path, ec));
}
}  // namespace

Status CommitFolder(const std::string& staged, const std::string& target, const std::string& fault_prefix,
                    bool allow_exchange) {
  BPQL_RETURN_IF_ERROR(SyncPath(staged));
  FaultPoint((fault_prefix + "-staged").c_str());
  const std::string parent = ParentOf(target);
  if (!Exists(target)) {
    BPQL_RETURN_IF_ERROR(RenamePath(staged, target));
    return SyncPath(parent);
  }
  if (allow_exchange) {
    if (::renameat2(AT_FDCWD, staged.c_str(), AT_FDCWD, target.c_str(), RENAME_EXCHANGE) == 0) {
      BPQL_RETURN_IF_ERROR(SyncPath(parent));
      FaultPoint((fault_prefix + "-swapped").c_str());
      return RemovePath(staged);
    }
    if (errno != EINVAL && errno != ENOSYS && errno != ENOTSUP)
      return Status::IoError(fmt::format("{}: cannot be swapped with {} ({})", staged, target, ErrnoText()));
  }
  // No atomic exchange here: two renames, which RepairFolder completes after a kill.
  const std::string old = target + ".old";
  BPQL_RETURN_IF_ERROR(RemovePath(old));
  BPQL_RETURN_IF_ERROR(RenamePath(target, old));
  FaultPoint((fault_prefix + "-swapped").c_str());
  BPQL_RETURN_IF_ERROR(RenamePath(staged, target));
  BPQL_RETURN_IF_ERROR(SyncPath(parent));
  return RemovePath(old);
}

Status RepairFolder(const std::string& target, std::string* actions) {
  const std::string tmp = target + ".tmp", old = target + ".old";
  auto say = [&](const std::string& line) {
    if (actions != nullptr) *actions += line + "\n";
  };
  const bool has_target = Exists(target), has_tmp = Exists(tmp), has_old = Exists(old);
  if (!has_tmp && !has_old) return Status::Ok();
  if (has_target) {
    if (has_tmp) {
      BPQL_RETURN_IF_ERROR(RemovePath(tmp));
      say(tmp + ": removed (an unfinished save, or the folder it replaced)");
    }
    if (has_old) {
      BPQL_RETURN_IF_ERROR(RemovePath(old));
      say(old + ": removed (the folder already replaced)");
    }
  } else if (has_old && has_tmp) {
    BPQL_RETURN_IF_ERROR(RenamePath(tmp, target));
    BPQL_RETURN_IF_ERROR(RemovePath(old));
    say(target + ": the interrupted replacement completed from " + tmp);
  } else if (has_old) {
    BPQL_RETURN_IF_ERROR(RenamePath(old, target));
    say(target + ": put back from " + old);
  } else {
    BPQL_RETURN_IF_ERROR(RemovePath(tmp));
    say(tmp + ": removed (an unfinished first save)");
  }
  return SyncPath(ParentOf(target));
}

namespace {
const char* const kRunEntries[] = {"config.json",    "eval.csv",       "losses.csv",    "checkpoint",    "resume",
                                   "checkpoint.tmp", "checkpoint.old", "resume.tmp",    "resume.old",    "episodes.csv",
                                   "run_info.json",  "run_summary.json", "events.out.tfevents.bpql", "checkpoints"};
}  // namespace

namespace {
// `bpql eval`'s documents, eval-<step>.json: results of the run they sit beside.
std::vector<std::string> EvaluationFiles(const std::string& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.size() > 10 && name.rfind("eval-", 0) == 0 && name.compare(name.size() - 5, 5, ".json") == 0 &&
        std::all_of(name.begin() + 5, name.end() - 5, [](char c) { return c >= '0' && c <= '9'; }))
      names.push_back(name);
  }
  std::sort(names.begin(), names.end());
  return names;
}
}  // namespace

bool HoldsRunFiles(const std::string& dir, std::string* found) {
  found->clear();
  for (const char* name : kRunEntries)
    if (Exists((fs::path(dir) / name).string())) *found += (found->empty() ? "" : ", ") + std::string(name);
  for (const std::string& name : EvaluationFiles(dir)) *found += (found->empty() ? "" : ", ") + name;
  return !found->empty();
}

Status RemoveRunFiles(const std::string& dir) {
  for (const char* name : kRunEntries) BPQL_RETURN_IF_ERROR(RemovePath((fs::path(dir) / name).string()));
  for (const std::string& name : EvaluationFiles(dir)) BPQL_RETURN_IF_ERROR(RemovePath((fs::path(dir) / name).string()));
  return SyncPath(dir);
}

// ---- CSVs ----------------------------------------------------------------------------------

CsvAppender::~CsvAppender() {
  if (fd_ >= 0) ::close(fd_);
}

Status CsvAppender::Open(const std::string& path) {
  if (fd_ >= 0) ::close(fd_);
  path_ = path;
  fd_ = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
  if (fd_ < 0) return Status::IoError(fmt::format("{}: cannot be opened for appending ({})", path, ErrnoText()));
  return Status::Ok();
}

Status CsvAppender::Append(const std::string& line, const char* fault) {
  auto put = [&](const char* p, std::size_t n) -> Status {
    while (n > 0) {
      const ssize_t w = ::write(fd_, p, n);
      if (w < 0 && errno == EINTR) continue;
      if (w < 0) return Status::IoError(fmt::format("{}: write failed ({})", path_, ErrnoText()));
      p += w;
      n -= static_cast<std::size_t>(w);
    }
    return Status::Ok();
  };
  if (FaultNamed(fault)) {
    const std::size_t half = line.size() / 2;
    BPQL_RETURN_IF_ERROR(put(line.data(), half));
    FaultPoint(fault);
    return put(line.data() + half, line.size() - half);
  }
  return put(line.data(), line.size());
}

Status CsvAppender::Sync() {
  if (fd_ >= 0 && ::fdatasync(fd_) != 0) return Status::IoError(fmt::format("{}: sync failed ({})", path_, ErrnoText()));
  return Status::Ok();
}

Status KeepCsvRows(const std::string& path, const std::string& text, const std::string& header, int fields,
                   long last_step, std::string* kept, long* rows) {
  kept->clear();
  *rows = 0;
  std::size_t at = text.find('\n');
  if (at == std::string::npos || text.compare(0, at, header) != 0 || at != header.size())
    return Status::InvalidArgument(fmt::format("{}: line 1: header '{}' expected", path, header));
  *kept = text.substr(0, at + 1);
  ++at;
  long number = 1, previous = -1;
  while (at < text.size()) {
    const std::size_t end = text.find('\n', at);
    if (end == std::string::npos) break;  // a row cut by a kill or a full disk: dropped
    ++number;
    const std::string line = text.substr(at, end - at);
    at = end + 1;
    std::size_t digits = 0;
    while (digits < line.size() && line[digits] >= '0' && line[digits] <= '9') ++digits;
    long commas = 0;
    for (char c : line) commas += c == ',';
    if (digits == 0 || digits > 18 || digits >= line.size() || line[digits] != ',' || commas != fields - 1)
      return Status::InvalidArgument(
          fmt::format("{}: line {}: not a row of {} fields starting with a step", path, number, fields));
    const long step = std::strtol(line.c_str(), nullptr, 10);
    if (step <= previous)
      return Status::InvalidArgument(fmt::format("{}: line {}: step {} does not follow step {}", path, number, step, previous));
    previous = step;
    if (step > last_step) break;  // rows after the resume point are written again
    *kept += line + "\n";
    ++*rows;
  }
  return Status::Ok();
}

}  // namespace bpql::deep
