#include "training/loop_state.hpp"

#include <cmath>
#include <cstring>

#include <fmt/format.h>

#include "bpql/deep/io/run_folder.hpp"
#include "bpql/support/file_io.hpp"
#include "io/json_file.hpp"

namespace bpql::deep {

namespace {

constexpr const char* kStateFormat = "bpql-resume/2";

std::string Hex64(std::uint64_t v) { return fmt::format("{:016x}", v); }

bool ParseHex64(const nlohmann::json& j, std::uint64_t* v) {
  if (!j.is_string()) return false;
  const std::string& s = j.get_ref<const std::string&>();
  if (s.size() != 16) return false;
  std::uint64_t x = 0;
  for (char c : s) {
    const int d = c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1;
    if (d < 0) return false;
    x = (x << 4) | static_cast<std::uint64_t>(d);
  }
  *v = x;
  return true;
}

nlohmann::json RngToJson(const Rng::State& s) {
  nlohmann::json words = nlohmann::json::array();
  for (std::uint64_t w : s.words) words.push_back(Hex64(w));
  std::uint64_t bits = 0;
  std::memcpy(&bits, &s.spare_normal, sizeof bits);
  return {{"words", words}, {"spare_normal", s.has_spare_normal ? nlohmann::json(Hex64(bits)) : nlohmann::json(nullptr)}};
}

bool RngFromJson(const nlohmann::json& j, Rng::State* s) {
  if (!j.is_object() || !j.contains("words") || !j.contains("spare_normal")) return false;
  const nlohmann::json& words = j.at("words");
  if (!words.is_array() || words.size() != 4) return false;
  for (int i = 0; i < 4; ++i)
    if (!ParseHex64(words[static_cast<std::size_t>(i)], &s->words[i])) return false;
  if (s->words[0] == 0 && s->words[1] == 0 && s->words[2] == 0 && s->words[3] == 0) return false;  // xoshiro's dead state
  s->has_spare_normal = !j.at("spare_normal").is_null();
  s->spare_normal = 0.0;
  if (s->has_spare_normal) {
    std::uint64_t bits = 0;
    if (!ParseHex64(j.at("spare_normal"), &bits)) return false;
    std::memcpy(&s->spare_normal, &bits, sizeof bits);
    if (!std::isfinite(s->spare_normal)) return false;
  }
  return true;
}

}  // namespace

nlohmann::json LoopStateToJson(const LoopState& s) {
  nlohmann::json st;
  st["step"] = s.step;
  st["episode"] = s.episode;
  st["updates"] = s.updates;
  st["act_rng"] = RngToJson(s.act_rng.state());
  st["update_rng"] = RngToJson(s.update_rng.state());
  st["noise_rng"] = s.noise_rng ? RngToJson(*s.noise_rng) : nlohmann::json(nullptr);
  st["sum"] = {s.sum.critic_loss, s.sum.actor_loss, s.sum.alpha, s.sum.entropy, s.sum.model_loss};
  st["stat_count"] = s.stat_count;
  st["episodes_in_log"] = s.episodes_in_log;
  st["returns_in_log"] = s.returns_in_log;
  st["last_eval"] = std::isnan(s.last_eval) ? nlohmann::json(nullptr) : nlohmann::json(s.last_eval);
  nlohmann::json evals = nlohmann::json::array();
  for (const auto& e : s.evals) evals.push_back({e.step, e.mean, e.std, e.min, e.max});
  st["evals"] = evals;
  if (s.out_of_order) st["out_of_order_arrivals"] = *s.out_of_order;
  return st;
}

Status LoopStateFromJson(const nlohmann::json& st, const std::string& path, LoopState* s) {
  LoopState loaded;
  try {
    loaded.step = st.at("step").get<long>();
    loaded.episode = st.at("episode");
    loaded.updates = st.at("updates");
    Rng::State act_state, update_state;
    if (!RngFromJson(st.at("act_rng"), &act_state) || !RngFromJson(st.at("update_rng"), &update_state))
      return Status::InvalidArgument(path + ": bad generator state");
    loaded.act_rng.set_state(act_state);
    loaded.update_rng.set_state(update_state);
    if (!st.at("noise_rng").is_null()) {
      Rng::State noise_state;
      if (!RngFromJson(st.at("noise_rng"), &noise_state))
        return Status::InvalidArgument(path + ": bad actuator-noise generator state");
      loaded.noise_rng = noise_state;
    }
    const auto sums = st.at("sum").get<std::vector<float>>();
    loaded.sum.critic_loss = sums.at(0);
    loaded.sum.actor_loss = sums.at(1);
    loaded.sum.alpha = sums.at(2);
    loaded.sum.entropy = sums.at(3);
    loaded.sum.model_loss = sums.at(4);
    loaded.stat_count = st.at("stat_count");
    loaded.episodes_in_log = st.at("episodes_in_log");
    loaded.returns_in_log = st.at("returns_in_log");
    loaded.last_eval = st.at("last_eval").is_null() ? std::nan("") : st.at("last_eval").get<double>();
    for (const auto& e : st.at("evals"))
      loaded.evals.push_back({e.at(0).get<long>(), e.at(1), e.at(2), e.at(3), e.at(4)});
    if (st.contains("out_of_order_arrivals")) loaded.out_of_order = st.at("out_of_order_arrivals").get<long>();
  } catch (const std::exception& e) {
    return Status::InvalidArgument(path + ": " + e.what());
  }
  if (loaded.step < 0 || loaded.episode < 0 || loaded.stat_count < 0 || loaded.episodes_in_log < 0 || loaded.updates < 0 ||
      loaded.out_of_order.value_or(0) < 0)
    return Status::InvalidArgument(path + ": a count is negative");
  *s = std::move(loaded);
  return Status::Ok();
}

Status WriteResumeState(const std::string& path, const nlohmann::json& settings, const LoopState& state) {
  nlohmann::json st = LoopStateToJson(state);
  st["settings"] = settings;
  const std::string body = st.dump();
  Checksum checksum;
  checksum.Update(body.data(), body.size());
  const nlohmann::json doc = {{"format", kStateFormat}, {"checksum", Hex64(checksum.Final())}, {"state", st}};
  return WriteFileAtomically(path, doc.dump() + "\n");
}

Status ReadResumeState(const std::string& path, nlohmann::json* body) {
  nlohmann::json doc;
  BPQL_RETURN_IF_ERROR(ReadJsonFile(path, &doc));
  if (!doc.is_object() || !doc.contains("format") || doc.at("format") != kStateFormat)
    return Status::InvalidArgument(fmt::format("{}: not a {} resume state (written by another version?)", path, kStateFormat));
  std::uint64_t expected = 0;
  if (!doc.contains("checksum") || !ParseHex64(doc.at("checksum"), &expected) || !doc.contains("state") ||
      !doc.at("state").is_object())
    return Status::InvalidArgument(path + ": no checksum or no state");
  const std::string body_text = doc.at("state").dump();
  Checksum sum;
  sum.Update(body_text.data(), body_text.size());
  if (sum.Final() != expected) return Status::InvalidArgument(path + ": checksum mismatch (the file is damaged)");
  *body = doc.at("state");
  return Status::Ok();
}

}  // namespace bpql::deep
