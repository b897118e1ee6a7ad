#include "bpql/deep/training/run_files.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>

#include <fmt/format.h>

#include "bpql/deep/training/train_options.hpp"
#include "bpql/support/file_io.hpp"
#include "io/json_file.hpp"

namespace bpql::deep {

nlohmann::json TrainConfigToJson(const TrainConfig& config) {
  nlohmann::json j = nlohmann::json::object();
  for (const TrainOption& o : TrainOptions())
    if (o.key != nullptr) WriteOptionJson(o, config, &j);
  return j;
}

Status ParseTrainConfig(const nlohmann::json& j, const std::string& source, TrainConfig* config) {
  if (!j.is_object()) return Status::InvalidArgument(source + ": top level must be a JSON object");
  for (const TrainOption& o : TrainOptions())
    if (o.key != nullptr) BPQL_RETURN_IF_ERROR(ReadOptionJson(o, j, source, config));
  const Status valid = ValidateTrainConfig(*config);
  if (!valid.ok()) return Status(valid.code(), source + ": " + valid.message());
  return Status::Ok();
}

Status ReadTrainConfigFile(const std::string& path, TrainConfig* config) {
  nlohmann::json doc;
  BPQL_RETURN_IF_ERROR(ReadJsonFile(path, &doc, " (not a run folder?)"));
  return ParseTrainConfig(doc, path, config);
}

Status ReadEvalCsv(const std::string& path, std::vector<EvalPoint>* rows) {
  rows->clear();
  std::string text;
  BPQL_RETURN_IF_ERROR(ReadRegularFile(path, &text));
  std::size_t at = 0;
  long number = 0;
  auto next_line = [&](std::string* line, bool* terminated) {
    if (at >= text.size()) return false;
    const std::size_t end = text.find('\n', at);
    *terminated = end != std::string::npos;
    *line = text.substr(at, *terminated ? end - at : std::string::npos);
    at = *terminated ? end + 1 : text.size();
    ++number;
    return true;
  };
  std::string line;
  bool terminated = false;
  if (!next_line(&line, &terminated) || line.rfind("step,mean,std,min,max", 0) != 0)
    return Status::InvalidArgument(path + ": not an evaluation CSV (header step,mean,std,min,max expected)");
  while (next_line(&line, &terminated)) {
    if (line.empty()) continue;
    if (!terminated)
      return Status::InvalidArgument(fmt::format("{}: line {}: incomplete (no end of line: cut while written)", path, number));
    double field[5];
    const char* p = line.c_str();
    for (int k = 0; k < 5; ++k) {
      char* end = nullptr;
      errno = 0;
      field[k] = std::strtod(p, &end);
      const bool last = k == 4;
      if (end == p || errno == ERANGE || !std::isfinite(field[k]) || (last ? *end != '\0' : *end != ','))
        return Status::InvalidArgument(
            fmt::format("{}: line {}: field {} is not a finite number (5 comma-separated numbers expected)", path, number, k + 1));
      p = end + 1;
    }
    EvalPoint e;
    if (field[0] != std::floor(field[0]) || field[0] < 0 || field[0] > 9e18)
      return Status::InvalidArgument(fmt::format("{}: line {}: step {} is not a whole number", path, number, field[0]));
    e.step = static_cast<long>(field[0]);
    if (!rows->empty() && e.step <= rows->back().step)
      return Status::InvalidArgument(fmt::format("{}: line {}: step {} does not follow step {}", path, number, e.step, rows->back().step));
    e.mean = field[1];
    e.std = field[2];
    e.min = field[3];
    e.max = field[4];
    rows->push_back(e);
  }
  if (rows->empty()) return Status::InvalidArgument(path + ": no evaluations yet");
  return Status::Ok();
}

}  // namespace bpql::deep
