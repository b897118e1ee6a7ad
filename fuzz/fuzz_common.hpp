// What the fuzz targets share: a private temporary folder for the files they feed to the
// readers, the seed corpus each target writes itself, and the checks every reader's answer
// must pass.
//
// A fuzz target (fuzz/<reader>_fuzz.cpp) defines LLVMFuzzerTestOneInput, which libFuzzer or
// fuzz/driver.cpp calls with one input: it writes the input to a file, calls the reader, and
// passes the Status to CheckReaderStatus. The reader may refuse the input (most mutants are
// refused); it must not crash, hang, allocate without bound or trip a sanitizer, and a refusal
// must be one line that names the file.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "bpql/support/status.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace bpql::fuzz {

/// The seed corpus of this target: valid files written through the library's own writers
/// (each must be accepted by the reader, which the driver checks before mutating them).
/// Defined by each target.
std::vector<std::string> Seeds();

/// A folder made with mkdtemp for this process, removed at normal exit (a crash leaves it for
/// inspection). Created on first use.
const std::string& WorkDir();

/// Writes `size` bytes to WorkDir()/name and returns the path. Aborts if the write fails:
/// the harness, not the reader, would be at fault.
std::string WriteInput(const std::string& name, const std::uint8_t* data, std::size_t size);
std::string WriteInput(const std::string& name, const std::string& text);
/// For the checksummed checkpoint formats: an input of even size of at least 24 bytes has its
/// last 24 bytes (a trailer, or what mutation made of one) replaced by a fresh checksum
/// trailer over the rest, so mutants reach the parser behind the checksum; an odd-sized
/// input is written as it is, so the trailer check itself is fuzzed too.
std::string WriteCheckpointInput(const std::string& name, const std::uint8_t* data, std::size_t size);
/// The whole of a file the harness wrote (aborts on failure).
std::string ReadBack(const std::string& path);

/// Records a reader's answer for the driver's summary. A refusal must be a single line that
/// names `named` (the path the reader was given, or the folder); otherwise the target fails
/// (the project promises such messages). With `strict` false, a known defect: such refusals
/// are counted and the driver's summary shows the count and the first one.
void CheckReaderStatus(const Status& status, const std::string& named, bool strict = true);

/// Fails the target with `what` (a property of an accepted input that does not hold).
[[noreturn]] void FailProperty(const std::string& what);

struct Counts {
  long accepted = 0, refused = 0;
  long unnamed = 0;           // refusals not naming the file (non-strict targets only)
  std::string first_unnamed;  // the first of them
};
/// Answers recorded so far.
const Counts& ReaderCounts();

}  // namespace bpql::fuzz
