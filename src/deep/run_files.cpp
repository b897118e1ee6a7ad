#include "bpql/deep/run_files.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>

#include <fmt/format.h>

#include "bpql/file_io.hpp"

namespace bpql::deep {

nlohmann::json TrainConfigToJson(const TrainConfig& c) {
  nlohmann::json j;
  j["env"] = c.env;
  j["model"] = c.model_file;
  j["algo"] = AlgorithmName(c.agent.algorithm);
  j["obs_delay"] = c.obs_delay;
  j["action_delay"] = c.action_delay;
  j["steps"] = c.steps;
  j["seed"] = c.seed;
  j["warmup_steps"] = c.warmup_steps;
  j["update_after"] = c.update_after;
  j["update_every"] = c.update_every;
  j["eval_every"] = c.eval_every;
  j["eval_episodes"] = c.eval_episodes;
  j["log_every"] = c.log_every;
  j["actuator_noise"] = c.actuator_noise;
  j["start_actions"] = c.random_start_actions ? "random" : "noop";
  j["hidden"] = c.agent.hidden;
  j["model_hidden"] = c.agent.model_hidden;
  j["gamma"] = c.agent.gamma;
  j["lr"] = c.agent.lr;
  j["polyak"] = c.agent.polyak;
  j["batch_size"] = c.agent.batch_size;
  j["replay_capacity"] = c.agent.replay_capacity;
  j["initial_alpha"] = c.agent.initial_alpha;
  return j;
}


Status ParseTrainConfig(const nlohmann::json& j, const std::string& source, TrainConfig* c) {
  if (!j.is_object()) return Status::InvalidArgument(source + ": top level must be a JSON object");
  try {
    c->env = j.at("env").get<std::string>();
    c->model_file = j.value("model", std::string());
    BPQL_RETURN_IF_ERROR(ParseAlgorithm(j.at("algo").get<std::string>(), &c->agent.algorithm));
    c->obs_delay = j.at("obs_delay");
    c->action_delay = j.at("action_delay");
    c->steps = j.at("steps");
    c->seed = j.at("seed");
    c->warmup_steps = j.at("warmup_steps");
    c->update_after = j.at("update_after");
    c->update_every = j.at("update_every");
    c->eval_every = j.at("eval_every");
    c->eval_episodes = j.at("eval_episodes");
    c->log_every = j.at("log_every");
    c->actuator_noise = j.at("actuator_noise");
    c->random_start_actions = j.value("start_actions", std::string("noop")) == "random";
    c->agent.hidden = j.at("hidden").get<std::vector<int>>();
    c->agent.model_hidden = j.at("model_hidden").get<std::vector<int>>();
    c->agent.gamma = j.at("gamma");
    c->agent.lr = j.at("lr");
    c->agent.polyak = j.at("polyak");
    c->agent.batch_size = j.at("batch_size");
    c->agent.replay_capacity = j.at("replay_capacity");
    c->agent.initial_alpha = j.at("initial_alpha");
  } catch (const nlohmann::json::exception& e) {
    return Status::InvalidArgument(source + ": " + e.what());
  }
  const Status valid = ValidateTrainConfig(*c);
  if (!valid.ok()) return Status::InvalidArgument(source + ": " + valid.message());
  return Status::Ok();
}

Status ReadTrainConfigFile(const std::string& path, TrainConfig* config) {
  std::string text;
  const Status read = ReadRegularFile(path, &text);
  if (!read.ok()) return Status::InvalidArgument(read.message() + " (not a run folder?)");
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    return Status::InvalidArgument(path + ": malformed JSON: " + e.what());
  }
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
