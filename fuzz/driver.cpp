// A small deterministic mutation driver for the fuzz targets, for compilers without libFuzzer
// (GCC). It runs every seed of the target (each must be accepted), the files of --corpus
// folders, then --iterations mutants: each starts from a pool entry (seeds, corpus files and
// accepted mutants) and gets one to five stacked mutations aimed at file readers: bit and byte
// flips, truncation, insertion, deletion, splicing of two entries, numbers in the text replaced
// by values that break naive size checks (1e308, 1e999, NaN, -0, 2147483648, 46341, ...),
// binary integers and floats overwritten with such values, values replaced by null or another
// type, deep nesting, repeated lines. The same --seed always gives the same inputs.
//
// A crash, a sanitizer report, a violated property (fuzz_common.hpp) or one input running past
// --input-timeout fails the run with a nonzero status; the input is saved under --artifacts
// and its path printed (after a UBSan report: <artifacts>/<target>-last-input), so
// `<target> --run <file>` reproduces it.
#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "fuzz_common.hpp"

#if defined(__has_include)
#if __has_include(<sanitizer/common_interface_defs.h>)
#include <sanitizer/common_interface_defs.h>
#define BPQL_FUZZ_HAVE_SANITIZER_API 1
#endif
#endif

namespace {

namespace fs = std::filesystem;
using bpql::fuzz::ReaderCounts;

// What the signal handlers need: the input being run and where to save it (set before each
// run, so the handlers only call async-signal-safe functions).
const std::string* g_input = nullptr;
char g_artifact_path[4096] = "";
char g_describe[256] = "";
int g_input_timeout = 0;

void WriteAll(int fd, const char* data, std::size_t size) {
  while (size > 0) {
    const ssize_t n = ::write(fd, data, size);
    if (n <= 0) return;
    data += n;
    size -= static_cast<std::size_t>(n);
  }
}
void Say(const char* text) { WriteAll(2, text, std::strlen(text)); }

void SaveCurrentInput() {
  if (g_input == nullptr || g_artifact_path[0] == '\0') return;
  const int fd = ::open(g_artifact_path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd < 0) {
    Say("fuzz: could not save the input\n");
    return;
  }
  WriteAll(fd, g_input->data(), g_input->size());
  ::close(fd);
  Say("fuzz: failing input (");
  Say(g_describe);
  Say(") saved as ");
  Say(g_artifact_path);
  Say("\n");
  g_input = nullptr;  // once
}

void OnTimeout(int) {
  Say("fuzz: TIMEOUT: one input ran past --input-timeout\n");
  SaveCurrentInput();
  ::_exit(70);
}
void OnFatalSignal(int sig) {
  SaveCurrentInput();
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}
void OnSanitizerDeath() { SaveCurrentInput(); }

class Random {
 public:
  explicit Random(std::uint64_t seed) : x_(seed * 0x9E3779B97F4A7C15ull + 1) {}
  std::uint64_t Next() {
    std::uint64_t z = (x_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  std::size_t Below(std::size_t n) { return n == 0 ? 0 : static_cast<std::size_t>(Next() % n); }
  bool OneIn(std::size_t n) { return Below(n) == 0; }

 private:
  std::uint64_t x_;
};

const char* const kNumbers[] = {
    "1e308", "-1e308", "1e999", "-1e999", "NaN", "nan", "Infinity", "-Infinity", "-0", "0", "-1", "1", "2",
    "0.5", "2147483648", "2147483647", "-2147483648", "-2147483649", "4294967296", "46341", "65536",
    "1073741824", "9223372036854775807", "9223372036854775808", "-9223372036854775809",
    "18446744073709551616", "1e18", "1e-320", "4.9e-324", "1.7976931348623157e308", "1.0000000000000002",
    "0x10", "01", "1e", "-", "3.", ".5", "100000000000000000000000000000000000000000"};
const char* const kValues[] = {"null", "true", "false", "\"\"", "\"x\"", "[]", "{}", "[null]", "{\"\":0}",
                               "\"\\u0000\"", "\"\\ud800\"", "[[[[[[[[[[]]]]]]]]]]"};
const std::uint8_t kBytes[] = {0, 1, 0x7f, 0x80, 0xff, '\n', '\r', '"', '\\', '[', ']', '{', '}', ',', ':', '-',
                               '.', 'e', '0', '9', ' '};
const std::int64_t kIntegers[] = {0, -1, 1, 2, 64, 65, 46341, 65536, 1 << 20, (1 << 20) + 1, 1 << 30,
                                  0x7fffffff, -0x7fffffffll - 1, 0x80000000ll, 0xffffffffll, 1ll << 40,
                                  0x7fffffffffffffffll, -0x7fffffffffffffffll - 1};

bool IsNumberChar(char c) { return (c >= '0' && c <= '9') || c == '-' || c == '+' || c == '.' || c == 'e' || c == 'E'; }

// A JSON value (number, literal, string start) replaced by another type.
void ReplaceJsonValue(Random& rng, std::string* s) {
  std::vector<std::size_t> starts;
  for (std::size_t i = 0; i < s->size(); ++i) {
    const char c = (*s)[i];
    if ((c >= '0' && c <= '9') || c == 't' || c == 'f' || c == 'n' || c == '"' || c == '[' || c == '{')
      if (i > 0 && ((*s)[i - 1] == ' ' || (*s)[i - 1] == ':' || (*s)[i - 1] == ',' || (*s)[i - 1] == '['))
        starts.push_back(i);
  }
  if (starts.empty()) return;
  const std::size_t b = starts[rng.Below(starts.size())];
  std::size_t e = b + 1;
  if ((*s)[b] == '"') {
    while (e < s->size() && (*s)[e] != '"') e += (*s)[e] == '\\' ? 2 : 1;
    e = std::min(e + 1, s->size());
  } else if ((*s)[b] == '[' || (*s)[b] == '{') {
    int depth = 1;
    for (; e < s->size() && depth > 0; ++e) depth += ((*s)[e] == '[' || (*s)[e] == '{') - ((*s)[e] == ']' || (*s)[e] == '}');
  } else {
    while (e < s->size() && (*s)[e] != ',' && (*s)[e] != ']' && (*s)[e] != '}' && (*s)[e] != '\n') ++e;
  }
  s->replace(b, e - b, kValues[rng.Below(std::size(kValues))]);
}

// A binary integer or float overwritten (little endian), mostly aligned.
void OverwriteBinary(Random& rng, std::string* s) {
  if (s->size() < 8) return;
  std::size_t at = rng.Below(s->size());
  if (!rng.OneIn(4)) at -= at % 4;
  std::uint8_t bytes[8];
  const int kind = static_cast<int>(rng.Below(4));
  std::size_t width = 4;
  if (kind == 0) {
    const auto v = static_cast<std::int32_t>(kIntegers[rng.Below(std::size(kIntegers))]);
    std::memcpy(bytes, &v, 4);
  } else if (kind == 1) {
    const std::int64_t v = kIntegers[rng.Below(std::size(kIntegers))];
    std::memcpy(bytes, &v, 8);
    width = 8;
  } else if (kind == 2) {
    const float fs[] = {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                        -std::numeric_limits<float>::infinity(), 3.4e38f, 1e-45f, -0.0f};
    std::memcpy(bytes, &fs[rng.Below(std::size(fs))], 4);
  } else {
    const double ds[] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(), 1e308, -0.0};
    std::memcpy(bytes, &ds[rng.Below(std::size(ds))], 8);
    width = 8;
  }
  if (at + width > s->size()) at = s->size() - width;
  std::memcpy(s->data() + at, bytes, width);
}

// A line repeated, or two lines swapped.
void RepeatOrSwapLine(Random& rng, std::string* s) {
  std::vector<std::size_t> lines{0};
  for (std::size_t i = 0; i < s->size(); ++i)
    if ((*s)[i] == '\n') lines.push_back(i + 1);
  if (lines.size() < 2) return;
  const std::size_t k = rng.Below(lines.size() - 1);
  const std::string line = s->substr(lines[k], lines[k + 1] - lines[k]);
  if (rng.OneIn(2)) {
    s->insert(lines[rng.Below(lines.size())], line);
  } else {
    const std::size_t k2 = rng.Below(lines.size() - 1);
    if (k2 == k) return;
    const std::string line2 = s->substr(lines[k2], lines[k2 + 1] - lines[k2]);
    const std::size_t a = std::min(k, k2), b = std::max(k, k2);
    const std::string first = a == k ? line : line2, second = a == k ? line2 : line;
    *s = s->substr(0, lines[a]) + second + s->substr(lines[a + 1], lines[b] - lines[a + 1]) + first + s->substr(lines[b + 1]);
  }
}

// One mutation of `s` (which may be empty) into at most `max_len` bytes.
void Mutate(Random& rng, const std::vector<std::string>& pool, std::size_t max_len, std::string* s) {
  auto pos = [&](bool inclusive_end) { return rng.Below(s->size() + (inclusive_end ? 1 : 0)); };
  switch (rng.Below(14)) {
    case 0:  // bit flip
      if (!s->empty()) (*s)[pos(false)] ^= static_cast<char>(1u << rng.Below(8));
      break;
    case 1:  // random byte
      if (!s->empty()) (*s)[pos(false)] = static_cast<char>(rng.Below(256));
      break;
    case 2:  // interesting byte, replaced or inserted
      if (!s->empty() && rng.OneIn(2))
        (*s)[pos(false)] = static_cast<char>(kBytes[rng.Below(std::size(kBytes))]);
      else
        s->insert(pos(true), 1, static_cast<char>(kBytes[rng.Below(std::size(kBytes))]));
      break;
    case 3: {  // delete a range
      if (s->empty()) break;
      const std::size_t at = pos(false);
      s->erase(at, 1 + rng.Below(rng.OneIn(4) ? s->size() - at : std::min<std::size_t>(16, s->size() - at)));
      break;
    }
    case 4: {  // duplicate a chunk in place
      if (s->empty()) break;
      const std::size_t at = pos(false), len = 1 + rng.Below(std::min<std::size_t>(64, s->size() - at));
      s->insert(pos(true), s->substr(at, len));
      break;
    }
    case 5:  // truncate
      s->resize(pos(true));
      break;
    case 6: {  // splice: a prefix of this one, a suffix of another pool entry
      const std::string& other = pool[rng.Below(pool.size())];
      const std::size_t cut = pos(true), from = rng.Below(other.size() + 1);
      *s = s->substr(0, cut) + other.substr(from);
      break;
    }
    case 7: {  // a number in the text replaced by an interesting one
      std::vector<std::size_t> starts;
      for (std::size_t i = 0; i < s->size(); ++i)
        if ((*s)[i] >= '0' && (*s)[i] <= '9' && (i == 0 || !IsNumberChar((*s)[i - 1]))) starts.push_back(i);
      if (starts.empty()) break;
      std::size_t b = starts[rng.Below(starts.size())];
      if (b > 0 && (*s)[b - 1] == '-') --b;
      std::size_t e = b + 1;
      while (e < s->size() && IsNumberChar((*s)[e])) ++e;
      s->replace(b, e - b, kNumbers[rng.Below(std::size(kNumbers))]);
      break;
    }
    case 8:  // a JSON value (number, literal, string start) replaced by another type
      ReplaceJsonValue(rng, s);
      break;
    case 9: {  // deep nesting
      const std::size_t depth = rng.OneIn(3) ? 100000 : (rng.OneIn(2) ? 10000 : 600);
      const std::size_t at = pos(true);
      const char open = rng.OneIn(2) ? '[' : '{';
      std::string nest(depth, open);
      if (open == '{') {
        nest.clear();
        for (std::size_t i = 0; i < depth / 5; ++i) nest += "{\"a\":";
      }
      s->insert(at, nest);
      if (rng.OneIn(2)) s->insert(std::min(s->size(), at + nest.size() + rng.Below(8)), std::string(depth, open == '[' ? ']' : '}'));
      break;
    }
    case 10:  // a binary integer or float overwritten (little endian), mostly aligned
      OverwriteBinary(rng, s);
      break;
    case 11:  // a line repeated, or two lines swapped
      RepeatOrSwapLine(rng, s);
      break;
    case 12: {  // a chunk repeated up to the size cap
      if (s->empty()) break;
      const std::size_t at = pos(false), len = 1 + rng.Below(std::min<std::size_t>(32, s->size() - at));
      const std::string chunk = s->substr(at, len);
      std::string grown;
      while (grown.size() + chunk.size() + s->size() < max_len && grown.size() < 65536) grown += chunk;
      s->insert(at, grown);
      break;
    }
    default:  // random bytes inserted
      s->insert(pos(true), std::string(1 + rng.Below(8), static_cast<char>(rng.Below(256))));
      break;
  }
  if (s->size() > max_len) s->resize(max_len);
}

std::string ReadFile(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

struct Options {
  long iterations = 1000;
  double max_seconds = 60;
  int input_timeout = 20;
  std::uint64_t seed = 1;
  std::vector<std::string> corpus, run;
  std::string artifacts = ".", write_seeds;
};

[[noreturn]] void Usage(const char* argv0) {
  std::fprintf(stderr,
               "usage: %s [--iterations N] [--max-seconds S] [--input-timeout S] [--seed X]\n"
               "          [--corpus DIR]... [--artifacts DIR] | --run FILE... | --write-seeds DIR\n",
               argv0);
  std::exit(2);
}

// The command line (Usage on anything else).
Options ParseOptions(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) Usage(argv[0]);
      return argv[++i];
    };
    if (a == "--iterations") o.iterations = std::stol(value());
    else if (a == "--max-seconds") o.max_seconds = std::stod(value());
    else if (a == "--input-timeout") o.input_timeout = std::stoi(value());
    else if (a == "--seed") o.seed = std::stoull(value());
    else if (a == "--corpus") o.corpus.push_back(value());
    else if (a == "--artifacts") o.artifacts = value();
    else if (a == "--write-seeds") o.write_seeds = value();
    else if (a == "--run") { while (i + 1 < argc) o.run.push_back(argv[++i]); }
    else Usage(argv[0]);
  }
  return o;
}

// The per-input timeout and the handlers that save the input that killed the process.
void InstallHandlers(int input_timeout) {
  g_input_timeout = input_timeout;
  ::signal(SIGALRM, OnTimeout);
  ::signal(SIGABRT, OnFatalSignal);
  ::signal(SIGSEGV, OnFatalSignal);
  ::signal(SIGBUS, OnFatalSignal);
  ::signal(SIGFPE, OnFatalSignal);
#ifdef BPQL_FUZZ_HAVE_SANITIZER_API
  __sanitizer_set_death_callback(OnSanitizerDeath);
#endif
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = ParseOptions(argc, argv);
  const std::string target = fs::path(argv[0]).filename().string();
  InstallHandlers(o.input_timeout);

  std::error_code ec;
  fs::create_directories(o.artifacts, ec);
  long runs = 0;
  const std::string last_input = o.artifacts + "/" + target + "-last-input";
  auto run_one = [&](const std::string& input, const std::string& what) {
    g_input = &input;
    std::snprintf(g_artifact_path, sizeof g_artifact_path, "%s/%s-%s", o.artifacts.c_str(), target.c_str(), what.c_str());
    std::snprintf(g_describe, sizeof g_describe, "%s %s, %zu bytes", target.c_str(), what.c_str(), input.size());
    // UBSan's runtime (separate from ASan's under GCC) calls no death callback: keep the input
    // on disk while it runs, removed at a normal exit.
    {
      const int fd = ::open(last_input.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (fd >= 0) {
        WriteAll(fd, input.data(), input.size());
        ::close(fd);
      }
    }
    ::alarm(static_cast<unsigned>(g_input_timeout));
    LLVMFuzzerTestOneInput(reinterpret_cast<const std::uint8_t*>(input.data()), input.size());
    ::alarm(0);
    g_input = nullptr;
    ++runs;
  };

  const std::vector<std::string> seeds = bpql::fuzz::Seeds();
  if (!o.write_seeds.empty()) {
    fs::create_directories(o.write_seeds);
    for (std::size_t k = 0; k < seeds.size(); ++k) std::ofstream(fs::path(o.write_seeds) / ("seed-" + std::to_string(k)), std::ios::binary) << seeds[k];
    std::printf("%s: %zu seeds written to %s\n", target.c_str(), seeds.size(), o.write_seeds.c_str());
    return 0;
  }
  if (!o.run.empty()) {
    for (const std::string& file : o.run) run_one(ReadFile(file), "rerun");
    ::unlink(last_input.c_str());
    std::printf("%s: %ld inputs ran; %ld accepted, %ld refused\n", target.c_str(), runs, ReaderCounts().accepted, ReaderCounts().refused);
    return 0;
  }

  // The seeds must be accepted: a target whose reader refuses every seed tests nothing.
  std::vector<std::string> pool;
  std::size_t max_len = 4096;
  for (std::size_t k = 0; k < seeds.size(); ++k) {
    const long before = ReaderCounts().accepted;
    run_one(seeds[k], "seed-" + std::to_string(k));
    if (ReaderCounts().accepted != before + 1) {
      std::fprintf(stderr, "%s: seed %zu was refused: the harness is broken\n", target.c_str(), k);
      return 1;
    }
    pool.push_back(seeds[k]);
    max_len = std::max(max_len, 4 * seeds[k].size());
  }
  if (pool.empty()) {
    std::fprintf(stderr, "%s: no seeds\n", target.c_str());
    return 1;
  }
  for (const std::string& dir : o.corpus) {
    std::vector<fs::path> files;
    for (const auto& entry : fs::directory_iterator(dir))
      if (entry.is_regular_file()) files.push_back(entry.path());
    std::sort(files.begin(), files.end());
    for (const auto& file : files) {
      pool.push_back(ReadFile(file));
      run_one(pool.back(), "corpus-" + file.filename().string());
    }
  }
  const std::size_t base_pool = pool.size();

  Random rng(o.seed);
  const auto start = std::chrono::steady_clock::now();
  auto seconds = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
  long done = 0;
  std::string input;
  for (; done < o.iterations; ++done) {
    if (seconds() > o.max_seconds) break;
    input = pool[rng.Below(pool.size())];
    const std::size_t stack = 1 + rng.Below(5);
    for (std::size_t k = 0; k < stack; ++k) Mutate(rng, pool, max_len, &input);
    const long before = ReaderCounts().accepted;
    run_one(input, "seed" + std::to_string(o.seed) + "-iteration-" + std::to_string(done));
    // Accepted mutants are valid files of another shape: mutate them further too.
    if (ReaderCounts().accepted > before) {
      if (pool.size() < base_pool + 256)
        pool.push_back(input);
      else
        pool[base_pool + rng.Below(256)] = input;
    }
  }
  const double took = seconds();
  std::printf("%s: %ld mutants in %.1f s (%s); %zu seeds, %zu corpus files; %ld accepted, %ld refused%s\n",
              target.c_str(), done, took, done < o.iterations ? "stopped by --max-seconds" : "all done", seeds.size(),
              base_pool - seeds.size(), ReaderCounts().accepted, ReaderCounts().refused,
              done < o.iterations ? "" : "");
  ::unlink(last_input.c_str());
  if (ReaderCounts().unnamed > 0)
    std::printf("%s: KNOWN DEFECT: %ld refusals do not name the file, e.g. \"%s\"\n", target.c_str(),
                ReaderCounts().unnamed, ReaderCounts().first_unnamed.c_str());
  return 0;
}
