#include "gnuplot.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "bpql/support/file_io.hpp"

extern char** environ;

namespace bpql::cli {

namespace {

constexpr char kLabelSeparator = '\x1f';  // ASCII unit separator: escaped by PrintableText

// A private folder under TMPDIR (or /tmp), removed with everything in it on destruction.
class TemporaryFolder {
 public:
  TemporaryFolder() {
    const char* base = std::getenv("TMPDIR");
    std::string pattern = std::string(base != nullptr && *base != '\0' ? base : "/tmp") + "/bpql-plot-XXXXXX";
    if (::mkdtemp(pattern.data()) != nullptr) path_ = pattern;
  }
  ~TemporaryFolder() {
    if (path_.empty()) return;
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TemporaryFolder(const TemporaryFolder&) = delete;
  TemporaryFolder& operator=(const TemporaryFolder&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

std::string FirstLine(const std::string& text) {
  std::size_t start = text.find_first_not_of(" \n");
  if (start == std::string::npos) return "no message";
  const std::size_t end = text.find('\n', start);
  return PrintableText(text.substr(start, end == std::string::npos ? std::string::npos : end - start));
}

}  // namespace

Status GnuplotTerminalFor(const std::string& path, const std::string& option, std::string* terminal) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".png") *terminal = "pngcairo size 1000,600 noenhanced";
  else if (ext == ".svg") *terminal = "svg size 1000,600 noenhanced";
  else if (ext == ".pdf") *terminal = "pdfcairo size 10in,6in noenhanced";
  else
    return Status::InvalidArgument(fmt::format("{} {}: the extension must be .png, .svg or .pdf (it chooses the format)",
                                               option, PrintableText(path)));
  return Status::Ok();
}

std::string JoinGnuplotLabels(const std::vector<std::string>& labels) {
  std::string joined;
  for (const std::string& label : labels) {
    joined += PrintableText(label);
    joined += kLabelSeparator;
  }
  return joined;
}

std::string GnuplotSplitLabels(std::size_t count) {
  return fmt::format(
      "array LABEL[{}]\n"
      "rest = ARG3\n"
      "do for [i=1:{}] {{\n"
      "  cut = strstrt(rest, \"\\037\")\n"
      "  LABEL[i] = cut > 1 ? rest[1:cut-1] : \"\"\n"
      "  rest = rest[cut+1:]\n"
      "}}\n",
      count, count);
}

Status RunGnuplot(const std::string& script, const std::vector<std::string>& args, const std::string& out_path,
                  std::string* picture_bytes, const std::string& data) {
  if (args.size() + (data.empty() ? 0 : 1) > 8)
    return Status::InvalidArgument("gnuplot takes at most 8 string arguments besides the output");
  TemporaryFolder tmp;
  if (tmp.path().empty()) return Status::IoError(fmt::format("cannot create a temporary folder ({})", std::strerror(errno)));
  const std::string script_path = tmp.path() + "/plot.gp", picture = tmp.path() + "/picture",
                    log_path = tmp.path() + "/gnuplot.log";
  const std::string data_path = tmp.path() + "/data.txt";
  std::vector<std::string> argv_text = {"gnuplot", "-c", script_path, picture};
  argv_text.insert(argv_text.end(), args.begin(), args.end());
  std::string head = "OUTPUT = ARG1\n";
  if (!data.empty()) {
    BPQL_RETURN_IF_ERROR(WriteFileAtomically(data_path, data));
    argv_text.push_back(data_path);  // ARG(2 + args.size()): a number this code writes
    head += fmt::format("DATA = ARG{}\n", 2 + args.size());
  }
  BPQL_RETURN_IF_ERROR(WriteFileAtomically(script_path, head + script));
  std::vector<char*> argv;
  for (std::string& a : argv_text) argv.push_back(a.data());
  argv.push_back(nullptr);
  // posix_spawnp, not a shell and not fork(): safe in a process that has started threads.
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 1, log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  pid_t pid = -1;
  const int spawned = ::posix_spawnp(&pid, "gnuplot", &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0)
    return Status::IoError(fmt::format("gnuplot could not be started ({}; is gnuplot installed? Debian: gnuplot-nox)",
                                       std::strerror(spawned)));
  int raw = 0;
  while (::waitpid(pid, &raw, 0) < 0 && errno == EINTR) {
  }
  std::string log;
  (void)ReadRegularFile(log_path, std::uint64_t{1} << 20, &log);
  if (WIFEXITED(raw) && WEXITSTATUS(raw) == 127)
    return Status::IoError("gnuplot could not be started (is gnuplot installed? Debian: gnuplot-nox)");
  if (!WIFEXITED(raw) || WEXITSTATUS(raw) != 0)
    return Status::IoError(fmt::format("gnuplot failed on {}: {}", PrintableText(out_path), FirstLine(log)));
  if (Status st = ReadRegularFile(picture, picture_bytes); !st.ok() || picture_bytes->empty())
    return Status::IoError(fmt::format("gnuplot wrote no picture for {}: {}", PrintableText(out_path), FirstLine(log)));
  return Status::Ok();
}

std::vector<std::string> StepTicLabels(long max_step, long* spacing) {
  max_step = std::max(1L, max_step);
  // The smallest round spacing (1, 2 or 5 times a power of ten) with at most 10 ticks past 0.
  long step = 0;
  for (long power = 1; step == 0; power *= 10)
    for (long m : {1L, 2L, 5L})
      if (step == 0 && max_step / (m * power) <= 10) step = m * power;
  *spacing = step;
  // One unit for the whole axis, from its largest tick, and as many decimals as the spacing
  // needs in it (so that no two labels are the same), trailing zeros dropped.
  const long last = max_step / step * step;
  const char* suffix = last >= 1000000 ? "M" : last >= 1000 ? "k" : "";
  const long unit = last >= 1000000 ? 1000000 : last >= 1000 ? 1000 : 1;
  int decimals = 0;
  for (long u = unit; step % u != 0; u /= 10) ++decimals;
  std::vector<std::string> labels;
  for (long v = 0; v <= max_step; v += step) {
    std::string text = fmt::format("{:.{}f}", static_cast<double>(v) / static_cast<double>(unit), decimals);
    if (text.find('.') != std::string::npos) {
      text.erase(text.find_last_not_of('0') + 1);
      if (text.back() == '.') text.pop_back();
    }
    labels.push_back(v == 0 ? "0" : text + suffix);
  }
  return labels;
}

std::string StepTics(long max_step) {
  long spacing = 1;
  const std::vector<std::string> labels = StepTicLabels(max_step, &spacing);
  std::string fragment = "set xtics (";
  for (std::size_t i = 0; i < labels.size(); ++i)
    fragment += fmt::format("{}'{}' {}", i == 0 ? "" : ", ", labels[i], static_cast<long>(i) * spacing);
  return fragment + ")\n";
}

}  // namespace bpql::cli
