#include "bpql/support/file_io.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <fmt/format.h>

#include <cerrno>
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

}  // namespace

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
  if (path == "-") return Status::Ok();
  if (path.empty()) return Status::InvalidArgument(fmt::format("{}: the file name is empty", what));
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (!ec && std::filesystem::is_directory(status))
    return Status::InvalidArgument(fmt::format("{} {}: is a folder", what, path));
  if (!ec && std::filesystem::exists(status) && !std::filesystem::is_regular_file(status)) {
    // A device or a pipe is written in place: it must be writable as it is.
    if (::access(path.c_str(), W_OK) != 0)
      return Status::InvalidArgument(fmt::format("{} {}: cannot be written ({})", what, path, ErrnoText()));
    return Status::Ok();
  }
  const std::string parent = ParentOf(path);
  struct stat st {};
  if (::stat(parent.c_str(), &st) != 0)
    return Status::InvalidArgument(fmt::format("{} {}: folder {} does not exist", what, path, parent));
  if (!S_ISDIR(st.st_mode)) return Status::InvalidArgument(fmt::format("{} {}: {} is not a folder", what, path, parent));
  if (::access(parent.c_str(), W_OK | X_OK) != 0)
    return Status::InvalidArgument(fmt::format("{} {}: folder {} is not writable ({})", what, path, parent, ErrnoText()));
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
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (path != "-" && !ec && std::filesystem::is_directory(status)) return Status::IoError(fmt::format("{}: is a folder", path));
  if (path == "-" || (!ec && std::filesystem::exists(status) && !std::filesystem::is_regular_file(status))) {
    // Renaming over a device or a pipe would replace it by a regular file: written in place.
    e.in_place = write;
    entries_.push_back(std::move(e));
    return Status::Ok();
  }
  const std::string parent = ParentOf(path);
  // An unnamed file in the target's folder: nothing to clean up if the process dies.
  e.fd = ::open(parent.c_str(), O_TMPFILE | O_WRONLY | O_CLOEXEC, 0644);
  if (e.fd < 0) {
    e.named_tmp = fmt::format("{}.tmp.{}.{}", path, ::getpid(), entries_.size());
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
    if (e.path == "-") {
      std::cout.flush();
      e.in_place(std::cout);
      std::cout.flush();
      if (!std::cout) {
        Discard();
        return Status::IoError("standard output: write failed");
      }
      continue;
    }
    const int fd = ::open(e.path.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd < 0) {
      const std::string why = ErrnoText();
      Discard();
      return Status::IoError(fmt::format("{}: cannot be written ({})", e.path, why));
    }
    FdBuf buf(fd);
    std::ostream out(&buf);
    e.in_place(out);
    const bool ok = buf.Flush() && out.good();
    const int err = buf.error();
    ::close(fd);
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
      e.named_tmp = fmt::format("{}.tmp.{}", e.path, ::getpid());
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
    if (std::rename(e.named_tmp.c_str(), e.path.c_str()) != 0) {
      result = Status::IoError(fmt::format("{}: cannot be replaced ({})", e.path, ErrnoText()));
      continue;
    }
    e.named_tmp.clear();
    if (Status st = SyncPath(ParentOf(e.path)); !st.ok()) result = st;
  }
  Discard();
  return result;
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
    int len = c >= 0xc2 && c <= 0xdf ? 2 : c >= 0xe0 && c <= 0xef ? 3 : c >= 0xf0 && c <= 0xf4 ? 4 : 0;
    bool ok = len > 0 && i + static_cast<std::size_t>(len) <= n;
    for (int k = 1; ok && k < len; ++k) ok = (p[i + k] & 0xc0) == 0x80;
    if (ok && len == 2 && c == 0xc2 && p[i + 1] < 0xa0) ok = false;  // C1 controls
    if (ok && len == 3 && c == 0xe0 && p[i + 1] < 0xa0) ok = false;  // overlong
    if (ok && len == 3 && c == 0xed && p[i + 1] >= 0xa0) ok = false; // surrogates
    if (ok && len == 4 && c == 0xf0 && p[i + 1] < 0x90) ok = false;  // overlong
    if (ok && len == 4 && c == 0xf4 && p[i + 1] >= 0x90) ok = false; // beyond U+10FFFF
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
