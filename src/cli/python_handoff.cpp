#include "python_handoff.hpp"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "bpql/support/file_io.hpp"

namespace bpql::cli {

namespace {

constexpr const char* kGymnasiumPrefix = "python:gymnasium:";

// The interpreter to hand a run to, or empty.
std::string FindPython() {
  if (const char* named = std::getenv("BPQL_PYTHON"); named != nullptr && *named != '\0') return named;
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return "";
  for (const char* name : {"python3", "python"}) {
    const std::filesystem::path candidate = self.parent_path() / name;
    if (std::filesystem::is_regular_file(candidate, ec) && ::access(candidate.c_str(), X_OK) == 0)
      return candidate.string();
  }
  return "";
}

}  // namespace

std::string GymnasiumTaskOfRun(const std::string& run_dir) {
  std::ifstream in(std::filesystem::path(run_dir) / "config.json");
  if (!in) return "";
  const nlohmann::json doc = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (!doc.is_object() || !doc.contains("env") || !doc["env"].is_string()) return "";
  const std::string env = doc["env"].get<std::string>();
  return env.rfind(kGymnasiumPrefix, 0) == 0 ? env.substr(std::strlen(kGymnasiumPrefix)) : "";
}

Status HandRunToPython(const std::string& run_dir, const std::string& task, const std::vector<std::string>& words) {
  const std::string python = FindPython();
  if (python.empty())
    return Status::InvalidArgument(fmt::format(
        "{}: the run is on the Gymnasium task '{}', which only Python makes again, and no python3 lies beside this "
        "bpql: set BPQL_PYTHON to the interpreter that has bpql and gymnasium, or use bpql.load_agent / bpql.resume",
        PrintableText(run_dir), PrintableText(task)));
  std::vector<std::string> argv_text = {python, "-m", "bpql._command_line"};
  argv_text.insert(argv_text.end(), words.begin(), words.end());
  std::vector<char*> argv;
  for (std::string& w : argv_text) argv.push_back(w.data());
  argv.push_back(nullptr);
  std::fflush(stdout);
  std::fflush(stderr);
  ::execv(python.c_str(), argv.data());
  return Status::IoError(fmt::format("{}: the run is on the Gymnasium task '{}', handed to Python, but {} could not "
                                     "be started: {}",
                                     PrintableText(run_dir), PrintableText(task), PrintableText(python),
                                     std::strerror(errno)));
}

}  // namespace bpql::cli
