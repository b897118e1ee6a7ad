// Files in and out: regular-file reads with a size cap, atomic replacement of files and
// folders, and names made safe to print.
//
// Every output of the toolkit goes through WriteFileAtomically or ReplaceDirectory, so a
// reader (or a process killed at any instant) sees either the old content or the new, never
// half of it; every file input goes through ReadRegularFile, so a device, a folder or a fifo
// given where a file is expected is refused with a message instead of read forever.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

#include "bpql/support/status.hpp"

namespace bpql {

/// Default cap on one input file: 4 GiB, or BPQL_MAX_INPUT_BYTES from the environment.
std::uint64_t MaxInputBytes();

/// Reads the whole of `path` into `text`. Refuses (InvalidArgument, message naming the path
/// and what it is) anything that is not a regular file: a folder, a device such as /dev/zero,
/// a fifo, a socket; refuses a file larger than `max_bytes` before reading it.
[[nodiscard]] Status ReadRegularFile(const std::string& path, std::uint64_t max_bytes, std::string* text);
/// As above with the default cap MaxInputBytes().
[[nodiscard]] Status ReadRegularFile(const std::string& path, std::string* text);

/// Where the data written to an output path go, every symbolic link followed.
struct OutputTarget {
  enum class Kind {
    kDescriptor,  // "-", /dev/stdout, /dev/stderr, /dev/fd/N, /proc/self/fd/N: this process's descriptor `fd`
    kSpecial,     // an existing fifo, terminal, device or socket: opened and written in place at `path`
    kFile,        // a regular file, existing or to be created: staged beside `path`, renamed over it
  };
  Kind kind = Kind::kFile;
  int fd = -1;       // kDescriptor
  std::string path;  // kSpecial, kFile: the final target, links resolved (the links themselves stay)
};

/// Resolves an output path as the writers use it: a symbolic link (a chain of up to 40) is
/// followed to what it points to, existing or not, so the data go there and the link stays;
/// a name of one of this process's descriptors, given or reached through links, is that
/// descriptor, written where it is open (a pipe, a terminal, the file a shell redirected).
/// InvalidArgument naming `path` for a folder, a loop of links or an empty name.
[[nodiscard]] Status ResolveOutputTarget(const std::string& path, OutputTarget* target);

/// Checks, before any work is done, that `path` can later be written by
/// WriteFileAtomically, the way it will be written: a descriptor must be open for writing, a
/// special file writable, and for a file the staging name beside the resolved target is
/// created and removed again, so that a folder that does not exist or is not writable, a
/// read-only file system or a name too long for the file system is refused now. `what` names
/// the option in the message (e.g. "--json").
[[nodiscard]] Status CheckWritableOutput(const std::string& path, const std::string& what);

/// One output of a command: the option that names it and the path given.
struct NamedOutput {
  std::string option;
  std::string path;
};
/// CheckWritableOutput for each, then refuses two outputs that reach the same target (the same
/// file through links, `..` or another spelling, or the same descriptor or special file), with
/// one InvalidArgument naming both options, so that one cannot silently replace the other.
[[nodiscard]] Status CheckWritableOutputs(const std::vector<NamedOutput>& outputs);

/// Writes `text` to `path` atomically: the data go to an unnamed temporary file in the same
/// folder (O_TMPFILE, so a kill leaves nothing behind; a named `.tmp` file where the file
/// system has no O_TMPFILE), are flushed to disk (fsync), and the file is then renamed over
/// `path`, and the folder synced. A reader sees the old content or the new, never a mixture.
/// A symbolic link is written through (ResolveOutputTarget): the file it points to is
/// replaced and the link stays. "-" and the names of this process's descriptors write to the
/// descriptor; an existing special file (a device, a pipe) is written in place, since renaming
/// over it would replace it. On failure `path` is untouched and no temporary file is left; the
/// message names `path`.
[[nodiscard]] Status WriteFileAtomically(const std::string& path, const std::string& text);
/// As above, with the contents written by `write` into a buffered stream, so a large
/// document never has to exist in memory as one string.
[[nodiscard]] Status WriteFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write);

/// Several outputs of one command, all or nothing: each is written to its temporary file and
/// synced by Stage, and only Commit puts them in place (renames), so a command that fails
/// after writing one output (its second output cannot be written, a later step fails) leaves
/// every target as it was. Destroying it without Commit discards what was staged. Standard
/// output ("-") and special files are written at Commit, in place.
class StagedOutputs {
 public:
  StagedOutputs() = default;
  StagedOutputs(const StagedOutputs&) = delete;
  StagedOutputs& operator=(const StagedOutputs&) = delete;
  ~StagedOutputs();
  /// Writes the contents of `path` aside; IoError naming `path` on failure.
  [[nodiscard]] Status Stage(const std::string& path, const std::function<void(std::ostream&)>& write);
  [[nodiscard]] Status Stage(const std::string& path, const std::string& text);
  /// Writes the in-place targets (standard output, devices), then renames every staged file
  /// over its target (in the order staged) and syncs the folders: when an in-place write
  /// fails, no target has been replaced yet.
  [[nodiscard]] Status Commit();

 private:
  struct Entry {
    std::string path;                             // as given, for messages
    OutputTarget target;                          // where the data go (ResolveOutputTarget)
    std::string named_tmp;
    int fd = -1;                                  // an unnamed O_TMPFILE file, still to be linked
    std::function<void(std::ostream&)> in_place;  // descriptors and special files: written at Commit
  };
  void Discard();
  std::vector<Entry> entries_;
};

/// Flushes a file or a folder entry to disk (fsync); IoError naming the path on failure.
[[nodiscard]] Status SyncPath(const std::filesystem::path& path);

/// `text` with every control character (and DEL, and invalid UTF-8) shown as \xNN, so that
/// names from files cannot move the cursor or recolour a terminal when printed.
std::string PrintableText(std::string_view text);

/// Whether `text` is well-formed UTF-8 (what a JSON document can hold): no stray continuation
/// bytes, overlong forms, surrogates or code points past U+10FFFF.
bool IsValidUtf8(std::string_view text);

}  // namespace bpql
