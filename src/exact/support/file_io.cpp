#include "bpql/support/file_io.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <fmt/format.h>

#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <memory>
#include <streambuf>
#include <vector>

namespace bpql {

namespace {

std::string ErrnoText() { return std::strerror(errno); }

// What a non-regular file is, for the message.
const char* KindOf(mode_t mode) {
  if (S_ISDIR(mode)) return "a folder";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISFIFO(mode)) return "a fifo";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

// A buffered output stream over a file descriptor whose every write error is remembered
// (errno kept for the message), so "disk full" is reported as such.
class FdBuf : public std::streambuf {
 public:
  explicit FdBuf(int fd) : fd_(fd), buffer_(1 << 20) { setp(buffer_.data(), buffer_.data() + buffer_.size()); }
  bool Flush() {
    char* p = pbase();
    while (p < pptr()) {
      const ssize_t w = ::write(fd_, p, static_cast<std::size_t>(pptr() - p));
      if (w < 0) {
        if (errno == EINTR) continue;
        error_ = errno;
        setp(buffer_.data(), buffer_.data() + buffer_.size());
        return false;
      }
      p += w;
    }
    setp(buffer_.data(), buffer_.data() + buffer_.size());
    return error_ == 0;
  }
  int error() const { return error_; }

 protected:
  int_type overflow(int_type c) override {
    if (!Flush()) return traits_type::eof();
    if (!traits_type::eq_int_type(c, traits_type::eof())) {
      *pptr() = traits_type::to_char_type(c);
      pbump(1);
    }
    return traits_type::not_eof(c);
  }
  int sync() override { return Flush() ? 0 : -1; }

 private:
  int fd_;
  std::vector<char> buffer_;
  int error_ = 0;
};

std::string ParentOf(const std::string& path) {
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  return parent.empty() ? std::string(".") : parent.string();
}

// The descriptor that a name of this process's descriptors denotes, or -1: "-", /dev/stdout,
// /dev/stderr, /dev/stdin, and N under /dev/fd/, /proc/self/fd/, /proc/thread-self/fd/ and
// /proc/<this pid>/fd/. Renaming over such a name would replace a link of the system (as root,
// /dev/stdout itself) instead of writing where the descriptor is open.
int DescriptorOfName(const std::string& path) {
  if (path == "-" || path == "/dev/stdout") return 1;
  if (path == "/dev/stderr") return 2;
  if (path == "/dev/stdin") return 0;
  const std::string own = fmt::format("/proc/{}/fd/", ::getpid());
  for (const std::string& prefix : {std::string("/dev/fd/"), std::string("/proc/self/fd/"),
                                    std::string("/proc/thread-self/fd/"), own}) {
    if (path.size() <= prefix.size() || path.compare(0, prefix.size(), prefix) != 0) continue;
    long long fd = 0;
    for (std::size_t i = prefix.size(); i < path.size(); ++i) {
      if (path[i] < '0' || path[i] > '9' || fd > INT_MAX / 10) return -1;
      fd = fd * 10 + (path[i] - '0');
    }
    return fd <= INT_MAX ? static_cast<int>(fd) : -1;
  }
  return -1;
}

// The target of the symbolic link `path`, relative targets taken from the link's folder.
bool ReadLinkTarget(const std::string& path, std::string* next) {
  std::vector<char> buffer(PATH_MAX + 1);
  const ssize_t n = ::readlink(path.c_str(), buffer.data(), buffer.size());
  if (n < 0 || static_cast<std::size_t>(n) >= buffer.size()) return false;
  const std::filesystem::path target(std::string(buffer.data(), static_cast<std::size_t>(n)));
  *next = target.is_absolute() ? target.string() : (std::filesystem::path(path).parent_path() / target).string();
  return true;
}

// What identifies a resolved target for CheckWritableOutputs: its device and inode where it
// exists, its absolute normal path where it does not yet.
std::string TargetIdentity(const OutputTarget& t, bool* character_device) {
  struct stat st {};
  const int rc = t.kind == OutputTarget::Kind::kDescriptor ? ::fstat(t.fd, &st) : ::stat(t.path.c_str(), &st);
  *character_device = rc == 0 && S_ISCHR(st.st_mode);
  if (rc == 0) return fmt::format("inode {}:{}", static_cast<unsigned long long>(st.st_dev), static_cast<unsigned long long>(st.st_ino));
  std::error_code ec;
  const std::filesystem::path normal = std::filesystem::weakly_canonical(std::filesystem::absolute(t.path, ec), ec);
  return "path " + (ec ? t.path : normal.string());
}

}  // namespace

Status ResolveOutputTarget(const std::string& path, OutputTarget* target) {
  if (path.empty()) return Status::InvalidArgument("output file name is empty");
  std::string p = path;
  for (int hop = 0; hop <= 40; ++hop) {
    if (const int fd = DescriptorOfName(p); fd >= 0) {
      *target = OutputTarget{OutputTarget::Kind::kDescriptor, fd, p};
      return Status::Ok();
    }
    struct stat st {};
    if (::lstat(p.c_str(), &st) != 0) {
      // Nothing there yet (a new file, or what a dangling link points to): created at commit;
      // CheckWritableOutput checks its folder.
      if (errno == ENOENT) {
        *target = OutputTarget{OutputTarget::Kind::kFile, -1, p};
        return Status::Ok();
      }
      return Status::InvalidArgument(fmt::format("{}: cannot be written ({})", path, ErrnoText()));
    }
    if (S_ISLNK(st.st_mode)) {
      if (!ReadLinkTarget(p, &p))
        return Status::InvalidArgument(fmt::format("{}: its link cannot be read ({})", path, ErrnoText()));
      continue;
    }
    if (S_ISDIR(st.st_mode)) return Status::InvalidArgument(fmt::format("{}: is a folder", path));
    *target = OutputTarget{S_ISREG(st.st_mode) ? OutputTarget::Kind::kFile : OutputTarget::Kind::kSpecial, -1, p};
    return Status::Ok();
  }
  return Status::InvalidArgument(fmt::format("{}: too many levels of symbolic links", path));
}

std::uint64_t MaxInputBytes() {
  if (const char* v = std::getenv("BPQL_MAX_INPUT_BYTES")) {
    char* end = nullptr;
    const unsigned long long x = std::strtoull(v, &end, 10);
    if (end != v && *end == '\0' && x > 0) return x;
  }
  return std::uint64_t{4} << 30;
}

Status ReadRegularFile(const std::string& path, std::uint64_t max_bytes, std::string* text) {
  // Open first, then fstat the open file: what is read is what was checked.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) return Status::InvalidArgument(fmt::format("{}: cannot be read ({})", path, ErrnoText()));
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const std::string why = ErrnoText();
    ::close(fd);
    return Status::InvalidArgument(fmt::format("{}: cannot be read ({})", path, why));
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    return Status::InvalidArgument(fmt::format("{}: is {}, not a regular file", path, KindOf(st.st_mode)));
  }
  const auto size = static_cast<std::uint64_t>(st.st_size);
  if (size > max_bytes) {
    ::close(fd);
    return Status::InvalidArgument(fmt::format("{}: is {} bytes, over the input limit of {} bytes (BPQL_MAX_INPUT_BYTES)",
                                               path, size, max_bytes));
  }
  text->clear();
  text->resize(static_cast<std::size_t>(size));
  std::size_t done = 0;
  while (done < size) {
    const ssize_t r = ::read(fd, text->data() + done, static_cast<std::size_t>(size - done));
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) {
      const std::string why = ErrnoText();
      ::close(fd);
      return Status::InvalidArgument(fmt::format("{}: read failed ({})", path, why));
    }
    if (r == 0) break;  // shrank while reading: take what is there
    done += static_cast<std::size_t>(r);
  }
  text->resize(done);
  ::close(fd);
  return Status::Ok();
}

Status ReadRegularFile(const std::string& path, std::string* text) { return ReadRegularFile(path, MaxInputBytes(), text); }

Status CheckWritableOutput(const std::string& path, const std::string& what) {
  if (path.empty()) return Status::InvalidArgument(fmt::format("{}: the file name is empty", what));
  OutputTarget t;
  if (Status st = ResolveOutputTarget(path, &t); !st.ok()) return Status::InvalidArgument(fmt::format("{} {}", what, st.message()));
  switch (t.kind) {
    case OutputTarget::Kind::kDescriptor: {
      const int flags = ::fcntl(t.fd, F_GETFL);
      if (flags < 0) return Status::InvalidArgument(fmt::format("{} {}: descriptor {} is not open", what, path, t.fd));
      if ((flags & O_ACCMODE) == O_RDONLY)
        return Status::InvalidArgument(fmt::format("{} {}: descriptor {} is open for reading only", what, path, t.fd));
      return Status::Ok();
    }
    case OutputTarget::Kind::kSpecial:
      // A device or a pipe is written in place: it must be writable as it is.
      if (::access(t.path.c_str(), W_OK) != 0)
        return Status::InvalidArgument(fmt::format("{} {}: cannot be written ({})", what, path, ErrnoText()));
      return Status::Ok();
    case OutputTarget::Kind::kFile: break;
  }
  const std::string parent = ParentOf(t.path);
  struct stat st {};
  if (::stat(parent.c_str(), &st) != 0)
    return Status::InvalidArgument(fmt::format("{} {}: folder {} does not exist", what, path, parent));
  if (!S_ISDIR(st.st_mode)) return Status::InvalidArgument(fmt::format("{} {}: {} is not a folder", what, path, parent));
  if (::access(parent.c_str(), W_OK | X_OK) != 0)
    return Status::InvalidArgument(fmt::format("{} {}: folder {} is not writable ({})", what, path, parent, ErrnoText()));
  // The staging name Commit will use, created and removed: a name too long for the file
  // system or a read-only mount is refused now, not after the work.
  const std::string probe = fmt::format("{}.tmp.{}", t.path, ::getpid());
  const int fd = ::open(probe.c_str(), O_CREAT | O_EXCL | O_WRONLY | O_CLOEXEC, 0600);
  if (fd < 0 && errno != EEXIST)
    return Status::InvalidArgument(fmt::format("{} {}: cannot be written ({})", what, path, ErrnoText()));
  if (fd >= 0) {
    ::close(fd);
    ::unlink(probe.c_str());
  }
  return Status::Ok();
}

Status CheckWritableOutputs(const std::vector<NamedOutput>& outputs) {
  std::vector<std::pair<std::string, const NamedOutput*>> seen;
  for (const NamedOutput& o : outputs) {
    BPQL_RETURN_IF_ERROR(CheckWritableOutput(o.path, o.option));
    OutputTarget t;
    BPQL_RETURN_IF_ERROR(ResolveOutputTarget(o.path, &t));
    bool character_device = false;
    const std::string identity = TargetIdentity(t, &character_device);
    // Writes to a terminal or /dev/null follow each other; nothing is replaced.
    if (character_device) continue;
    for (const auto& [other_identity, other] : seen)
      if (other_identity == identity)
        return Status::InvalidArgument(fmt::format("{} {} and {} {} are the same file: one would replace the other",
                                                   other->option, other->path, o.option, o.path));
    seen.emplace_back(identity, &o);
  }
  return Status::Ok();
}

Status SyncPath(const std::filesystem::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return Status::IoError(fmt::format("{}: cannot be opened to sync ({})", path.string(), ErrnoText()));
  const int rc = ::fsync(fd);
  const std::string why = rc != 0 ? ErrnoText() : std::string();
  ::close(fd);
  // Some file systems refuse fsync on a folder (EINVAL): nothing more can be done there.
  if (rc != 0 && errno != EINVAL) return Status::IoError(fmt::format("{}: sync failed ({})", path.string(), why));
  return Status::Ok();
}

Status WriteFileAtomically(const std::string& path, const std::string& text) {
  return WriteFileAtomically(path, [&text](std::ostream& out) { out.write(text.data(), static_cast<std::streamsize>(text.size())); });
}

Status WriteFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write) {
  StagedOutputs out;
  BPQL_RETURN_IF_ERROR(out.Stage(path, write));
  return out.Commit();
}

StagedOutputs::~StagedOutputs() { Discard(); }

void StagedOutputs::Discard() {
  for (Entry& e : entries_) {
    if (e.fd >= 0) ::close(e.fd);
    if (!e.named_tmp.empty()) ::unlink(e.named_tmp.c_str());
  }
  entries_.clear();
}

Status StagedOutputs::Stage(const std::string& path, const std::string& text) {
  // The text is copied into the writer: it may be written only at Commit (standard output).
  return Stage(path, [text](std::ostream& out) { out.write(text.data(), static_cast<std::streamsize>(text.size())); });
}

Status StagedOutputs::Stage(const std::string& path, const std::function<void(std::ostream&)>& write) {
  if (path.empty()) return Status::InvalidArgument("output file name is empty");
  Entry e;
  e.path = path;
  if (Status st = ResolveOutputTarget(path, &e.target); !st.ok()) return Status::IoError(st.message());
  if (e.target.kind != OutputTarget::Kind::kFile) {
    // Renaming over a descriptor's name, a device or a pipe would replace it by a regular
    // file: written in place at Commit.
    e.in_place = write;
    entries_.push_back(std::move(e));
    return Status::Ok();
  }
  const std::string parent = ParentOf(e.target.path);
  // An unnamed file in the target's folder: nothing to clean up if the process dies.
  e.fd = ::open(parent.c_str(), O_TMPFILE | O_WRONLY | O_CLOEXEC, 0644);
  if (e.fd < 0) {
    e.named_tmp = fmt::format("{}.tmp.{}.{}", e.target.path, ::getpid(), entries_.size());
    e.fd = ::open(e.named_tmp.c_str(), O_CREAT | O_TRUNC | O_WRONLY | O_CLOEXEC, 0644);
    if (e.fd < 0) return Status::IoError(fmt::format("{}: cannot be written ({})", path, ErrnoText()));
  } else {
    // open(2) applies the umask to O_TMPFILE's mode too, but linkat keeps the mode as is:
    // set what a plain create would have given.
    const mode_t mask = ::umask(0);
    ::umask(mask);
    ::fchmod(e.fd, 0666 & ~mask);
  }
  auto fail = [&](const std::string& what) {
    ::close(e.fd);
    if (!e.named_tmp.empty()) ::unlink(e.named_tmp.c_str());
    return Status::IoError(fmt::format("{}: {}", path, what));
  };
  {
    FdBuf buf(e.fd);
    std::ostream out(&buf);
    write(out);
    if (!buf.Flush() || !out.good())
      return fail(fmt::format("write failed ({})", buf.error() != 0 ? std::strerror(buf.error()) : "stream error"));
  }
  if (::fsync(e.fd) != 0) return fail(fmt::format("sync failed ({})", ErrnoText()));
  if (!e.named_tmp.empty()) {
    ::close(e.fd);
    e.fd = -1;
  }
  entries_.push_back(std::move(e));
  return Status::Ok();
}

Status StagedOutputs::Commit() {
  // In-place targets (standard output, devices) first: their writes are what can still fail
  // (a full device), and nothing has been renamed into place yet when they do.
  for (Entry& e : entries_) {
    if (!e.in_place) continue;
    int fd = e.target.fd;
    if (e.target.kind == OutputTarget::Kind::kDescriptor) {
      // What the process printed through its streams comes first, as it would in a pipe.
      std::cout.flush();
      std::cerr.flush();
    } else {
      fd = ::open(e.target.path.c_str(), O_WRONLY | O_CLOEXEC);
      if (fd < 0) {
        const std::string why = ErrnoText();
        Discard();
        return Status::IoError(fmt::format("{}: cannot be written ({})", e.path, why));
      }
    }
    FdBuf buf(fd);
    std::ostream out(&buf);
    e.in_place(out);
    const bool ok = buf.Flush() && out.good();
    const int err = buf.error();
    if (e.target.kind != OutputTarget::Kind::kDescriptor) ::close(fd);
    if (!ok) {
      Discard();
      return Status::IoError(fmt::format("{}: write failed ({})", e.path, err != 0 ? std::strerror(err) : "stream error"));
    }
  }
  Status result = Status::Ok();
  for (Entry& e : entries_) {
    if (e.in_place || !result.ok()) continue;
    if (e.fd >= 0) {
      // Give the unnamed file a name beside the target, then rename it over the target.
      e.named_tmp = fmt::format("{}.tmp.{}", e.target.path, ::getpid());
      ::unlink(e.named_tmp.c_str());
      const std::string proc = fmt::format("/proc/self/fd/{}", e.fd);
      const int rc = ::linkat(AT_FDCWD, proc.c_str(), AT_FDCWD, e.named_tmp.c_str(), AT_SYMLINK_FOLLOW);
      const std::string why = rc != 0 ? ErrnoText() : std::string();
      ::close(e.fd);
      e.fd = -1;
      if (rc != 0) {
        e.named_tmp.clear();
        result = Status::IoError(fmt::format("{}: cannot be written ({})", e.path, why));
        continue;
      }
    }
    if (std::rename(e.named_tmp.c_str(), e.target.path.c_str()) != 0) {
      result = Status::IoError(fmt::format("{}: cannot be replaced ({})", e.path, ErrnoText()));
      continue;
    }
    e.named_tmp.clear();
    if (Status st = SyncPath(ParentOf(e.target.path)); !st.ok()) result = st;
  }
  Discard();
  return result;
}

namespace {
// The length of the well-formed UTF-8 sequence at p[i] of 2 to 4 bytes, or 0.
int Utf8SequenceLength(const unsigned char* p, std::size_t i, std::size_t n) {
  const unsigned char c = p[i];
  const int len = c >= 0xc2 && c <= 0xdf ? 2 : c >= 0xe0 && c <= 0xef ? 3 : c >= 0xf0 && c <= 0xf4 ? 4 : 0;
  bool ok = len > 0 && i + static_cast<std::size_t>(len) <= n;
  for (int k = 1; ok && k < len; ++k) ok = (p[i + k] & 0xc0) == 0x80;
  if (ok && len == 3 && c == 0xe0 && p[i + 1] < 0xa0) ok = false;   // overlong
  if (ok && len == 3 && c == 0xed && p[i + 1] >= 0xa0) ok = false;  // surrogates
  if (ok && len == 4 && c == 0xf0 && p[i + 1] < 0x90) ok = false;   // overlong
  if (ok && len == 4 && c == 0xf4 && p[i + 1] >= 0x90) ok = false;  // beyond U+10FFFF
  return ok ? len : 0;
}
}  // namespace

bool IsValidUtf8(std::string_view text) {
  const auto* p = reinterpret_cast<const unsigned char*>(text.data());
  for (std::size_t i = 0; i < text.size();) {
    if (p[i] < 0x80) {
      ++i;
      continue;
    }
    const int len = Utf8SequenceLength(p, i, text.size());
    if (len == 0) return false;
    i += static_cast<std::size_t>(len);
  }
  return true;
}

std::string PrintableText(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  const auto* p = reinterpret_cast<const unsigned char*>(text.data());
  const std::size_t n = text.size();
  for (std::size_t i = 0; i < n;) {
    const unsigned char c = p[i];
    if (c >= 0x20 && c < 0x7f) {
      out.push_back(static_cast<char>(c));
      ++i;
      continue;
    }
    // A well-formed UTF-8 sequence of 2-4 bytes (no C1 controls U+0080..U+009F) passes.
    const int len = Utf8SequenceLength(p, i, n);
    const bool ok = len > 0 && !(len == 2 && c == 0xc2 && p[i + 1] < 0xa0);
    if (ok) {
      out.append(text.substr(i, static_cast<std::size_t>(len)));
      i += static_cast<std::size_t>(len);
      continue;
    }
    out += fmt::format("\\x{:02x}", c);
    ++i;
  }
  return out;
}

}  // namespace bpql
