#include "fuzz_common.hpp"

#include "bpql/deep/io/run_folder.hpp"

#include <stdlib.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace bpql::fuzz {
namespace {

Counts counts;

void RemoveWorkDir();

std::string MakeWorkDir() {
  const char* tmp = std::getenv("TMPDIR");
  std::string pattern = std::string(tmp != nullptr && *tmp != '\0' ? tmp : "/tmp") + "/bpql_fuzz_XXXXXX";
  if (mkdtemp(pattern.data()) == nullptr) {
    std::perror("fuzz: mkdtemp");
    std::abort();
  }
  return pattern;
}

// Never destroyed: RemoveWorkDir runs at exit, after static destructors would have run.
const std::string* work_dir = nullptr;

void RemoveWorkDir() {
  std::error_code ignored;
  std::filesystem::remove_all(*work_dir, ignored);
}

}  // namespace

const std::string& WorkDir() {
  if (work_dir == nullptr) {
    work_dir = new std::string(MakeWorkDir());
    std::atexit(RemoveWorkDir);
  }
  return *work_dir;
}

std::string WriteInput(const std::string& name, const std::uint8_t* data, std::size_t size) {
  const std::string path = WorkDir() + "/" + name;
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr || (size > 0 && std::fwrite(data, 1, size, f) != size) || std::fclose(f) != 0) {
    std::perror(("fuzz: cannot write " + path).c_str());
    std::abort();
  }
  return path;
}

std::string WriteCheckpointInput(const std::string& name, const std::uint8_t* data, std::size_t size) {
  if (size % 2 != 0 || size < deep::kChecksumTrailerBytes) return WriteInput(name, data, size);
  const std::size_t payload = size - deep::kChecksumTrailerBytes;
  deep::Checksum checksum;
  checksum.Update(data, payload);
  std::string bytes(reinterpret_cast<const char*>(data), payload);
  bytes += "BPQLSUM1";
  for (const std::uint64_t word : {checksum.length(), checksum.Final()})
    for (int b = 0; b < 8; ++b) bytes.push_back(static_cast<char>((word >> (8 * b)) & 0xff));
  return WriteInput(name, bytes);
}

std::string WriteInput(const std::string& name, const std::string& text) {
  return WriteInput(name, reinterpret_cast<const std::uint8_t*>(text.data()), text.size());
}

std::string ReadBack(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "fuzz: cannot read back %s\n", path.c_str());
    std::abort();
  }
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void CheckReaderStatus(const Status& status, const std::string& named, bool strict) {
  if (status.ok()) {
    ++counts.accepted;
    return;
  }
  ++counts.refused;
  const std::string& m = status.message();
  if (m.find('\n') == std::string::npos && m.find(named) != std::string::npos) return;
  if (strict) FailProperty("a refusal must be one line naming " + named + "; got: " + m);
  if (counts.unnamed++ == 0) counts.first_unnamed = m;
}

void FailProperty(const std::string& what) {
  std::fprintf(stderr, "fuzz: PROPERTY VIOLATED: %s\n", what.c_str());
  std::fflush(stderr);
  std::abort();  // through the driver's SIGABRT handler, which saves the input
}

const Counts& ReaderCounts() { return counts; }

}  // namespace bpql::fuzz
