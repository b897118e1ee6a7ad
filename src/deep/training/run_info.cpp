#include "bpql/deep/training/run_info.hpp"

#include <algorithm>
#include <cmath>
#include <ctime>
#include <filesystem>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "bpql/support/file_io.hpp"
#include "io/json_file.hpp"

namespace bpql::deep {

namespace {

constexpr const char* kRunInfoFormat = "bpql-run-info 1";
constexpr const char* kRunSummaryFormat = "bpql-run-summary 1";

nlohmann::json LaunchJson(const RunLaunch& l) {
  nlohmann::json j;
  j["kind"] = l.kind;
  // Words that are not UTF-8 (a file name in another encoding) are recorded escaped, as
  // PrintableText shows them: JSON holds UTF-8 only.
  nlohmann::json words = nlohmann::json::array();
  for (const std::string& w : l.command_line) words.push_back(IsValidUtf8(w) ? w : PrintableText(w));
  j["command_line"] = l.command_line.empty() ? nlohmann::json(nullptr) : words;
  j["version"] = l.version;
  j["git_commit"] = l.commit;
  j["start_time"] = l.start_time;
  j["threads"] = l.threads;
  j["from_step"] = l.from_step;
  j["steps"] = l.steps;
  return j;
}

Status LaunchFromJson(const nlohmann::json& j, const std::string& where, RunLaunch* l) {
  auto bad = [&](const char* what) { return Status::InvalidArgument(fmt::format("{}: {}", where, what)); };
  if (!j.is_object()) return bad("not an object");
  for (const char* key : {"kind", "version", "git_commit", "start_time"})
    if (!j.contains(key) || !j.at(key).is_string()) return bad(fmt::format("\"{}\" is not a string", key).c_str());
  l->kind = j.at("kind").get<std::string>();
  if (l->kind != "start" && l->kind != "resume") return bad("\"kind\" is neither \"start\" nor \"resume\"");
  l->version = j.at("version").get<std::string>();
  l->commit = j.at("git_commit").get<std::string>();
  l->start_time = j.at("start_time").get<std::string>();
  l->command_line.clear();
  if (!j.contains("command_line")) return bad("no \"command_line\"");
  if (!j.at("command_line").is_null()) {
    if (!j.at("command_line").is_array()) return bad("\"command_line\" is neither a list of words nor null");
    for (const auto& w : j.at("command_line")) {
      if (!w.is_string()) return bad("\"command_line\" holds a word that is not a string");
      l->command_line.push_back(w.get<std::string>());
    }
  }
  for (const char* key : {"threads", "from_step", "steps"})
    if (!j.contains(key) || !j.at(key).is_number_integer() || j.at(key).get<long long>() < 0)
      return bad(fmt::format("\"{}\" is not an integer >= 0", key).c_str());
  l->threads = static_cast<int>(std::min<long long>(j.at("threads").get<long long>(), 1 << 20));
  l->from_step = j.at("from_step").get<long>();
  l->steps = j.at("steps").get<long>();
  return Status::Ok();
}

}  // namespace

std::string UtcTimestamp(std::chrono::system_clock::time_point time) {
  const std::time_t t = std::chrono::system_clock::to_time_t(time);
  std::tm utc{};
  gmtime_r(&t, &utc);
  return fmt::format("{:04}-{:02}-{:02}T{:02}:{:02}:{:02}Z", utc.tm_year + 1900, utc.tm_mon + 1, utc.tm_mday, utc.tm_hour,
                     utc.tm_min, utc.tm_sec);
}

Status ReadRunInfo(const std::string& path, std::vector<RunLaunch>* launches) {
  launches->clear();
  nlohmann::json doc;
  BPQL_RETURN_IF_ERROR(ReadJsonFile(path, &doc));
  if (!doc.is_object() || !doc.contains("format") || doc.at("format") != kRunInfoFormat)
    return Status::InvalidArgument(fmt::format("{}: not a {} file", path, kRunInfoFormat));
  if (!doc.contains("launches") || !doc.at("launches").is_array() || doc.at("launches").empty())
    return Status::InvalidArgument(path + ": \"launches\" is not a list of at least one launch");
  std::size_t i = 0;
  for (const auto& j : doc.at("launches")) {
    RunLaunch l;
    BPQL_RETURN_IF_ERROR(LaunchFromJson(j, fmt::format("{}: launch {}", path, i++), &l));
    launches->push_back(std::move(l));
  }
  return Status::Ok();
}

Status AppendRunLaunch(const std::string& path, const RunLaunch& launch, bool fresh) {
  std::vector<RunLaunch> launches;
  std::error_code ec;
  if (!fresh && std::filesystem::exists(path, ec)) BPQL_RETURN_IF_ERROR(ReadRunInfo(path, &launches));
  launches.push_back(launch);
  nlohmann::json list = nlohmann::json::array();
  for (const RunLaunch& l : launches) list.push_back(LaunchJson(l));
  const nlohmann::json doc = {{"format", kRunInfoFormat}, {"launches", list}};
  return WriteFileAtomically(path, doc.dump(2) + "\n");
}

RunSummary SummarizeRun(const std::vector<EvalPoint>& evals, long steps, long updates, long episodes, double wall_time_s,
                        long wall_time_from_step) {
  RunSummary s;
  s.steps = steps;
  s.updates = updates;
  s.episodes = episodes;
  if (!evals.empty()) {
    s.final_eval = evals.back();
    s.last3_count = static_cast<int>(std::min<std::size_t>(3, evals.size()));
    double sum = 0;
    for (std::size_t i = evals.size() - static_cast<std::size_t>(s.last3_count); i < evals.size(); ++i) sum += evals[i].mean;
    s.last3_mean = sum / s.last3_count;
  }
  s.wall_time_s = wall_time_s;
  s.wall_time_from_step = wall_time_from_step;
  s.steps_per_second = static_cast<double>(steps - wall_time_from_step) / std::max(wall_time_s, 1e-9);
  return s;
}

Status WriteRunSummary(const std::string& path, const RunSummary& s) {
  const EvalPoint& e = s.final_eval;
  nlohmann::json doc = {{"format", kRunSummaryFormat},
                        {"steps", s.steps},
                        {"updates", s.updates},
                        {"episodes", s.episodes},
                        {"final_eval", {{"step", e.step}, {"mean", e.mean}, {"std", e.std}, {"min", e.min}, {"max", e.max}}},
                        {"last3_mean", s.last3_mean},
                        {"last3_count", s.last3_count},
                        {"wall_time_s", std::round(s.wall_time_s * 1000.0) / 1000.0},
                        {"steps_per_second", std::round(s.steps_per_second * 10.0) / 10.0}};
  if (s.wall_time_from_step != 0) doc["wall_time_from_step"] = s.wall_time_from_step;
  if (s.out_of_order_arrivals >= 0) doc["out_of_order_arrivals"] = s.out_of_order_arrivals;
  return WriteFileAtomically(path, doc.dump(2) + "\n");
}

}  // namespace bpql::deep
