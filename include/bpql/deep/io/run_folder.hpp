// The crash-safety machinery of a training run folder: checksummed binary files, folders
// replaced whole (staged aside, then swapped in), the exclusive lock of a run folder,
// whole-line CSV appends, detection and repair of what a kill left half done, and the
// fault-injection hook that lets tests kill the trainer at each of these steps.
//
// What a run folder promises (trainer.cpp uses these pieces to keep it):
//  - every file is either absent or whole: single files are replaced with WriteFileAtomically,
//    the folders checkpoint/ and resume/ are staged as NAME.tmp/ and swapped in with one
//    rename (RENAME_EXCHANGE), so a reader never sees a folder with files of two saves;
//  - every binary file carries its own magic and a checksum trailer, verified on load;
//  - one process at a time writes a run folder (flock on DIR/.lock).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <iosfwd>
#include <string>

#include "bpql/support/status.hpp"

namespace bpql::deep {

// ---- Fault injection (tests) -----------------------------------------------------------

/// Test hook. BPQL_FAULT_POINT=<name>[:<count>][:stop] (read once per process) makes the
/// <count>-th arrival (default 1) at the point <name> end the process at once with _exit(137),
/// as a kill -9 would, or, with ":stop", stop it (SIGSTOP) so a test can act while it holds
/// its run folder. The points:
///   config-written       a fresh run: config.json and run_info.json written, the CSV headers and the first resume point not yet
///   file                 after each checksummed file is written (any folder)
///   checkpoint-staged    checkpoint.tmp/ complete, before it is swapped in
///   checkpoint-swapped   swapped: the old checkpoint is in checkpoint.tmp/, not yet removed
///   resume-staged        resume.tmp/ complete, before it is swapped in
///   resume-swapped       swapped: the old resume point is in resume.tmp/, not yet removed
///   csv-row              half of a CSV row written (eval.csv or losses.csv), before the rest
///   resume-csv-rewritten --resume: eval.csv rewritten, losses.csv and config.json not yet
///   lock-held            the run folder is locked and about to be written (meant for :stop)
/// and points that poison instead of killing (FaultPoison): nan-loss (the critic loss of that
/// update becomes NaN), nan-eval (the mean return of that evaluation becomes NaN) and
/// nan-params (at that agent save, the actor's first parameter becomes NaN before it is written).
void FaultPoint(const char* name);
/// For the poison points: true on the <count>-th arrival at `name` when it is armed.
bool FaultPoison(const char* name);
/// Replaces the armed point (same syntax as BPQL_FAULT_POINT; empty disarms), for tests that
/// fork instead of starting a new process.
void SetFaultPointForTesting(const std::string& spec);

// ---- Checksummed files -------------------------------------------------------------------

/// 64-bit checksum of a byte stream (FNV-1a over little-endian 64-bit words, tail bytes
/// last, then a final avalanche with the length). Used for the trailer below; exposed so
/// tests can forge a trailer that matches altered contents.
class Checksum {
 public:
  void Update(const void* data, std::size_t n);
  std::uint64_t Final() const;
  /// Bytes seen so far.
  std::uint64_t length() const { return length_; }

 private:
  std::uint64_t hash_ = 0xcbf29ce484222325ULL, length_ = 0, pending_ = 0;
  int pending_bytes_ = 0;
};

/// Size of the trailer: "BPQLSUM1", the payload length and its checksum (both u64, little endian).
inline constexpr std::size_t kChecksumTrailerBytes = 24;

/// Writes `path` atomically (WriteFileAtomically) with the payload written by `write`
/// followed by the checksum trailer. The message of a failure names `path`. Passes the fault
/// point "file" once the file is in place.
[[nodiscard]] Status WriteChecksummedFile(const std::string& path, const std::function<Status(std::ostream&)>& write);

/// Verifies the trailer and checksum of `path` (a regular file; one streaming pass), then
/// hands its payload to `parse` as a stream, and refuses a payload that `parse` does not read
/// to its end. Every message (InvalidArgument) starts with `path`: a truncated file, one
/// without a trailer (damaged, or written by an older version), a checksum mismatch, or what
/// `parse` reported.
[[nodiscard]] Status ReadChecksummedFile(const std::string& path, const std::function<Status(std::istream&)>& parse);

// ---- Folders -----------------------------------------------------------------------------

/// Holds the exclusive lock of a run folder (flock on DIR/.lock) for its lifetime.
class RunFolderLock {
 public:
  RunFolderLock() = default;
  RunFolderLock(const RunFolderLock&) = delete;
  RunFolderLock& operator=(const RunFolderLock&) = delete;
  ~RunFolderLock();
  /// Locks `dir` (which must exist) through the file DIR/.lock, which the lock's end removes.
  /// Another process holding it: InvalidArgument saying so; a .lock that is a symbolic link:
  /// InvalidArgument (it is never followed).
  [[nodiscard]] Status Acquire(const std::string& dir);

 private:
  int fd_ = -1;
  std::string path_;
};

/// Checks the run folder named by --out before it is made: a symbolic link is followed (the
/// run goes where it points), but a link to nothing, or a path that exists and is not a folder,
/// is InvalidArgument naming `dir` and what it is (instead of create_directories' "File
/// exists").
[[nodiscard]] Status CheckRunFolderPath(const std::string& dir);

/// Makes `staged` an empty folder (removing what a killed save left there).
[[nodiscard]] Status StageFolder(const std::string& staged);

/// Puts the complete folder `staged` in place of `target` so that `target` is never absent
/// nor half written: renameat2(RENAME_EXCHANGE) where the file system allows it, then the old
/// folder (now at `staged`) is removed; otherwise `target` is renamed to `target`.old, `staged`
/// to `target`, and the old one removed (RepairFolder undoes a kill between the renames).
/// `fault_prefix` names the fault points passed ("<prefix>-staged", "<prefix>-swapped").
/// `allow_exchange` false forces the second way (for tests).
[[nodiscard]] Status CommitFolder(const std::string& staged, const std::string& target, const std::string& fault_prefix,
                                  bool allow_exchange = true);

/// Leaves `target` whole after a kill during StageFolder/CommitFolder: a `target`.tmp or
/// `target`.old beside a present `target` is removed (it is either a half-staged save or the
/// old folder already replaced); with `target` absent, a complete `target`.tmp (one beside a
/// `target`.old, since the renames start only after staging is done) is put in place, or
/// else `target`.old is put back, and a lone `target`.tmp (an unfinished first save) removed.
/// `*actions` (if not null) gets a line per thing done, for the user.
[[nodiscard]] Status RepairFolder(const std::string& target, std::string* actions);

/// The entries of a run folder that `bpql train` writes (config.json, eval.csv, losses.csv,
/// checkpoint/, resume/ and their staging names, episodes.csv, run_info.json,
/// run_summary.json) and the `eval-<step>.json` documents `bpql eval` adds, for refusing or
/// clearing an existing run.
/// `dir` holding any of them: their names, comma separated, in `*found`.
bool HoldsRunFiles(const std::string& dir, std::string* found);
/// Removes those entries (not .lock, nor files bpql did not write).
[[nodiscard]] Status RemoveRunFiles(const std::string& dir);

// ---- CSVs --------------------------------------------------------------------------------

/// Appends whole lines to a CSV file (O_APPEND, one write per line); the message of a
/// failure names the file. A kill can still cut the last line; readers drop such a line.
class CsvAppender {
 public:
  CsvAppender() = default;
  CsvAppender(const CsvAppender&) = delete;
  CsvAppender& operator=(const CsvAppender&) = delete;
  ~CsvAppender();
  [[nodiscard]] Status Open(const std::string& path);
  bool is_open() const { return fd_ >= 0; }
  /// Appends `line` (a CSV row, which ends with '\n', or another file's record); passes the
  /// fault point `fault` halfway ("csv-row" for rows, "event-record" for TensorBoard's).
  [[nodiscard]] Status Append(const std::string& line, const char* fault = "csv-row");
  /// Flushes the file to disk (before a resume point that counts on its rows is committed).
  [[nodiscard]] Status Sync();

 private:
  int fd_ = -1;
  std::string path_;
};

/// The text of a CSV with its header line and then only its whole, well-formed rows with a
/// step (first field, digits only) <= `last_step`: a row must end with '\n', have `fields`
/// comma-separated fields and a step above the row before. A cut last line (even one that
/// reads as a smaller step, "12" of "1200") is dropped. `*rows` gets the number kept.
/// A header that differs from `header` or a malformed row before the cut is InvalidArgument
/// naming `path` and the line.
[[nodiscard]] Status KeepCsvRows(const std::string& path, const std::string& text, const std::string& header,
                                 int fields, long last_step, std::string* kept, long* rows);

}  // namespace bpql::deep
