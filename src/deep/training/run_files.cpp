#include "bpql/deep/training/run_files.hpp"

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>

#include <fmt/format.h>

#include "bpql/support/file_io.hpp"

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


namespace {

// Typed reads of config.json fields: nlohmann's get<int>() would wrap 3000000000 and
// truncate 2.5 silently, and get<float>() turn 1e300 into inf, so each field is checked for
// its JSON type and for fitting the C++ type before it is converted. The ranges of the values
// are ValidateTrainConfig's business.
class Fields {
 public:
  Fields(const nlohmann::json& j, const std::string& source) : j_(j), source_(source) {}

  template <typename Int>
  Status Integer(const char* key, Int* out) const {
    const nlohmann::json* v;
    BPQL_RETURN_IF_ERROR(Find(key, &v));
    const bool fits = v->is_number_unsigned() ? v->get<std::uint64_t>() <= static_cast<std::uint64_t>(std::numeric_limits<Int>::max())
                      : v->is_number_integer() ? v->get<std::int64_t>() >= static_cast<std::int64_t>(std::numeric_limits<Int>::min()) &&
                                                     (std::numeric_limits<Int>::max() >= std::numeric_limits<std::int64_t>::max() ||
                                                      v->get<std::int64_t>() <= static_cast<std::int64_t>(std::numeric_limits<Int>::max()))
                                               : false;
    if (!fits)
      return Bad(key, fmt::format("{} is not an integer in [{}, {}]", v->dump(), std::numeric_limits<Int>::min(),
                                  std::numeric_limits<Int>::max()));
    *out = v->get<Int>();
    return Status::Ok();
  }

  template <typename Real>
  Status Number(const char* key, Real* out) const {
    const nlohmann::json* v;
    BPQL_RETURN_IF_ERROR(Find(key, &v));
    if (!v->is_number()) return Bad(key, v->dump() + " is not a number");
    const double d = v->get<double>();
    if (!std::isfinite(d) || std::abs(d) > static_cast<double>(std::numeric_limits<Real>::max()))
      return Bad(key, fmt::format("{} is not a finite number that fits a {}", v->dump(), sizeof(Real) == 4 ? "float" : "double"));
    *out = static_cast<Real>(d);
    return Status::Ok();
  }

  Status Text(const char* key, std::string* out, bool optional = false) const {
    if (optional && !j_.contains(key)) return Status::Ok();
    const nlohmann::json* v;
    BPQL_RETURN_IF_ERROR(Find(key, &v));
    if (!v->is_string()) return Bad(key, v->dump() + " is not a string");
    *out = v->get<std::string>();
    return Status::Ok();
  }

  Status Sizes(const char* key, std::vector<int>* out) const {
    const nlohmann::json* v;
    BPQL_RETURN_IF_ERROR(Find(key, &v));
    if (!v->is_array()) return Bad(key, v->dump() + " is not a list of layer sizes");
    out->clear();
    for (const nlohmann::json& e : *v) {
      if (!(e.is_number_unsigned() || e.is_number_integer()) || e.get<std::int64_t>() <= 0 ||
          e.get<std::int64_t>() > std::numeric_limits<int>::max())
        return Bad(key, e.dump() + " is not a positive layer size");
      out->push_back(e.get<int>());
    }
    return Status::Ok();
  }

 private:
  Status Find(const char* key, const nlohmann::json** v) const {
    const auto it = j_.find(key);
    if (it == j_.end()) return Status::InvalidArgument(fmt::format("{}: key '{}' is missing", source_, key));
    *v = &*it;
    return Status::Ok();
  }
  Status Bad(const char* key, const std::string& what) const {
    return Status::InvalidArgument(fmt::format("{}: key '{}': {}", source_, key, PrintableText(what)));
  }

  const nlohmann::json& j_;
  const std::string& source_;
};

}  // namespace

Status ParseTrainConfig(const nlohmann::json& j, const std::string& source, TrainConfig* c) {
  if (!j.is_object()) return Status::InvalidArgument(source + ": top level must be a JSON object");
  const Fields f(j, source);
  BPQL_RETURN_IF_ERROR(f.Text("env", &c->env));
  c->model_file.clear();
  BPQL_RETURN_IF_ERROR(f.Text("model", &c->model_file, /*optional=*/true));
  std::string algo, start_actions = "noop";
  BPQL_RETURN_IF_ERROR(f.Text("algo", &algo));
  if (Status a = ParseAlgorithm(algo, &c->agent.algorithm); !a.ok())
    return Status::InvalidArgument(source + ": key 'algo': " + PrintableText(a.message()));
  BPQL_RETURN_IF_ERROR(f.Integer("obs_delay", &c->obs_delay));
  BPQL_RETURN_IF_ERROR(f.Integer("action_delay", &c->action_delay));
  BPQL_RETURN_IF_ERROR(f.Integer("steps", &c->steps));
  BPQL_RETURN_IF_ERROR(f.Integer("seed", &c->seed));
  BPQL_RETURN_IF_ERROR(f.Integer("warmup_steps", &c->warmup_steps));
  BPQL_RETURN_IF_ERROR(f.Integer("update_after", &c->update_after));
  BPQL_RETURN_IF_ERROR(f.Integer("update_every", &c->update_every));
  BPQL_RETURN_IF_ERROR(f.Integer("eval_every", &c->eval_every));
  BPQL_RETURN_IF_ERROR(f.Integer("eval_episodes", &c->eval_episodes));
  BPQL_RETURN_IF_ERROR(f.Integer("log_every", &c->log_every));
  BPQL_RETURN_IF_ERROR(f.Number("actuator_noise", &c->actuator_noise));
  BPQL_RETURN_IF_ERROR(f.Text("start_actions", &start_actions, /*optional=*/true));
  if (start_actions != "noop" && start_actions != "random")
    return Status::InvalidArgument(source + ": key 'start_actions': '" + PrintableText(start_actions) +
                                   "' is not noop or random");
  c->random_start_actions = start_actions == "random";
  BPQL_RETURN_IF_ERROR(f.Sizes("hidden", &c->agent.hidden));
  BPQL_RETURN_IF_ERROR(f.Sizes("model_hidden", &c->agent.model_hidden));
  BPQL_RETURN_IF_ERROR(f.Number("gamma", &c->agent.gamma));
  BPQL_RETURN_IF_ERROR(f.Number("lr", &c->agent.lr));
  BPQL_RETURN_IF_ERROR(f.Number("polyak", &c->agent.polyak));
  BPQL_RETURN_IF_ERROR(f.Integer("batch_size", &c->agent.batch_size));
  BPQL_RETURN_IF_ERROR(f.Integer("replay_capacity", &c->agent.replay_capacity));
  BPQL_RETURN_IF_ERROR(f.Number("initial_alpha", &c->agent.initial_alpha));
  const Status valid = ValidateTrainConfig(*c);
  if (!valid.ok()) return Status(valid.code(), source + ": " + valid.message());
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
