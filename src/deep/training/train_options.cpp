#include "bpql/deep/training/train_options.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <type_traits>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "bpql/deep/agents/random_delay.hpp"
#include "bpql/deep/envs/environment_names.hpp"
#include "bpql/deep/training/train_memory.hpp"
#include "bpql/support/file_io.hpp"
#include "bpql/support/parallel.hpp"

namespace bpql::deep {

int ObservationDelay(const TrainConfig& config) {
  DelayDistribution dist;
  if (config.obs_delay_dist.empty() || !ParseDelayDistribution(config.obs_delay_dist, &dist).ok()) return config.obs_delay;
  return dist.max_delay();
}

namespace {

// The accessors of the table's rows: Of<&TrainConfig::steps>() and the nested
// InAgent<&AgentConfig::lr>().
template <auto Member>
constexpr auto Of() {
  return +[](TrainConfig& c) -> auto& { return c.*Member; };
}
template <auto Member>
constexpr auto InAgent() {
  return +[](TrainConfig& c) -> auto& { return c.agent.*Member; };
}

constexpr double kInf = std::numeric_limits<double>::infinity();

constexpr OptionWord kStartActionWords[] = {{"noop", 0}, {"random", 1}};
constexpr OptionWord kThreadWords[] = {{"1", 1}, {"2", 2}, {"auto", kAutoThreadsWord}};

using F = OptionForm;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// --env's canonical spelling (environment_names.hpp).
Status CanonicalEnv(std::string* text) { return CanonicalEnvironmentName(text); }

// --model as an absolute path, so that --resume finds it from any folder. A config.json's
// path is kept as written (a resume point recorded it so).
Status AbsolutePath(std::string* text) {
  if (text->empty()) return Status::Ok();
  std::error_code ec;
  const std::filesystem::path absolute = std::filesystem::absolute(*text, ec);
  if (ec) return Status::InvalidArgument(fmt::format("cannot resolve '{}' ({})", *text, ec.message()));
  *text = absolute.lexically_normal().string();
  return Status::Ok();
}

// --obs-delay-dist: a distribution that parses (random_delay.hpp), kept as given; empty: none.
Status CheckDelayDist(std::string* text) {
  if (text->empty()) return Status::Ok();
  DelayDistribution dist;
  return ParseDelayDistribution(*text, &dist);
}

// The rows, in the order of `bpql train --help`. Defaults: TrainConfig's initial values.
const TrainOption kOptions[] = {
    {.name = "env", .key = "env", .form = F::kText, .field = Of<&TrainConfig::env>(),
     .help = "task: pendulum, mountaincar (continuous), cartpole (discrete: discrete SAC agents); MuJoCo: "
             "InvertedPendulum, HalfCheetah, Hopper, Walker2d, Swimmer, Reacher; any case, or the Gymnasium id "
             "(Pendulum-v1, MountainCarContinuous-v0, CartPole-v1, Hopper-v4, ...)",
     .canonical = CanonicalEnv},
    {.name = "model", .key = "model", .form = F::kText, .field = Of<&TrainConfig::model_file>(),
     .help = "MuJoCo tasks: load this MJCF file instead of the built-in model (e.g. Gymnasium's asset)",
     .show_default = false, .optional_in_json = true, .canonical = AbsolutePath, .canonical_in_json = false},
    {.name = "algo", .key = "algo", .form = F::kAlgorithm, .field = InAgent<&AgentConfig::algorithm>(),
     .help = "agent: bpql, augmented-sac, normal-sac, delayed-sac, sac (sac needs zero delay), ad-sac (see "
             "--aux-delay), vdpo (docs/vdpo.md)"},
    {.name = "obs-delay", .key = "obs_delay", .field = Of<&TrainConfig::obs_delay>(),
     .help = "observation (and reward, done) delay in steps", .low = 0},
    {.name = "action-delay", .key = "action_delay", .field = Of<&TrainConfig::action_delay>(),
     .help = "action delay in steps; the agent's delay is the sum of both", .low = 0},
    {.name = "obs-delay-dist", .key = "obs_delay_dist", .form = F::kText, .field = Of<&TrainConfig::obs_delay_dist>(),
     .help = "random observation delay per step instead of a constant one: uniform:LOW:HIGH or probs:p0,p1,...,pD "
             "(P(delay = k) = pk); feedback arrives out of order, the agent waits for the oldest possible packet and "
             "works with the constant delay D (--obs-delay, if given, must be D; docs/random-delays.md)",
     .show_default = false, .value_name = "DIST", .optional_in_json = true, .canonical = CheckDelayDist,
     .canonical_in_json = false},  // config.json's value: ValidateTrainConfig's check, naming the option
    {.name = "aux-delay", .key = "aux_delay", .field = InAgent<&AgentConfig::aux_delay>(),
     .help = "ad-sac: the auxiliary delay n of its critic's state, 0 <= n <= the total delay (0: bpql's critic, "
             "the total delay: augmented-sac's)",
     .low = 0, .optional_in_json = true},
    {.name = "steps", .key = "steps", .field = Of<&TrainConfig::steps>(), .help = "agent steps to train for", .low = 1,
     .fixed_on_resume = false},
    {.name = "seed", .key = "seed", .field = Of<&TrainConfig::seed>(),
     .help = "seed of everything random (same seed, same curve)"},
    {.name = "warmup", .key = "warmup_steps", .field = Of<&TrainConfig::warmup_steps>(),
     .help = "first steps with uniformly random actions", .low = 0},
    {.name = "update-after", .key = "update_after", .field = Of<&TrainConfig::update_after>(),
     .help = "no gradient steps before this step", .low = 0},
    {.name = "update-every", .key = "update_every", .field = Of<&TrainConfig::update_every>(),
     .help = "every k steps do k gradient steps", .low = 1},
    {.name = "eval-every", .key = "eval_every", .field = Of<&TrainConfig::eval_every>(),
     .help = "evaluate every this many steps (0: at the end only)", .low = 0},
    {.name = "eval-episodes", .key = "eval_episodes", .field = Of<&TrainConfig::eval_episodes>(),
     .help = "episodes per evaluation (mean action)", .low = 1},
    {.name = "log-every", .key = "log_every", .field = Of<&TrainConfig::log_every>(),
     .help = "a losses.csv row every this many steps", .low = 1},
    {.name = "actuator-noise", .key = "actuator_noise", .form = F::kReal, .field = Of<&TrainConfig::actuator_noise>(),
     .help = "std of Gaussian noise added to actions", .low = 0},
    {.name = "start-actions", .key = "start_actions", .form = F::kWord, .field = Of<&TrainConfig::random_start_actions>(),
     .help = "the first d actions of an episode: noop or random (Algorithm 1 allows both)", .words = kStartActionWords,
     .optional_in_json = true},
    {.name = "hidden", .key = "hidden", .form = F::kSizes, .field = InAgent<&AgentConfig::hidden>(),
     .help = "hidden layer sizes of actor and critics, comma separated", .min_layers = 1},
    {.name = "model-hidden", .key = "model_hidden", .form = F::kSizes, .field = InAgent<&AgentConfig::model_hidden>(),
     .help = "hidden layer sizes of delayed-sac's forward model"},
    {.name = "batch", .key = "batch_size", .field = InAgent<&AgentConfig::batch_size>(), .help = "minibatch size",
     .low = 1},
    {.name = "lr", .key = "lr", .form = F::kReal, .field = InAgent<&AgentConfig::lr>(),
     .help = "Adam learning rate of actor, critics, temperature (unless --actor-lr, --critic-lr, --alpha-lr)",
     .low = 0, .low_open = true},
    {.name = "actor-lr", .key = "actor_lr", .form = F::kReal, .field = InAgent<&AgentConfig::actor_lr>(),
     .help = "Adam learning rate of the actor (lr: --lr's value)", .low = 0, .low_open = true, .optional_in_json = true,
     .nan_word = "lr", .nan_follows = "lr"},
    {.name = "critic-lr", .key = "critic_lr", .form = F::kReal, .field = InAgent<&AgentConfig::critic_lr>(),
     .help = "Adam learning rate of the twin critics (lr: --lr's value)", .low = 0, .low_open = true,
     .optional_in_json = true, .nan_word = "lr", .nan_follows = "lr"},
    {.name = "alpha-lr", .key = "alpha_lr", .form = F::kReal, .field = InAgent<&AgentConfig::alpha_lr>(),
     .help = "Adam learning rate of the temperature (lr: --lr's value)", .low = 0, .low_open = true,
     .optional_in_json = true, .nan_word = "lr", .nan_follows = "lr"},
    {.name = "gamma", .key = "gamma", .form = F::kReal, .field = InAgent<&AgentConfig::gamma>(),
     .help = "discount factor", .low = 0, .high = 1},
    {.name = "polyak", .key = "polyak", .form = F::kReal, .field = InAgent<&AgentConfig::polyak>(),
     .help = "target smoothing coefficient (target <- p target + (1-p) online; 1 - tau, see --tau); values below "
             "0.5 are refused as a likely tau",
     .low = 0, .high = 1},
    {.name = "replay", .key = "replay_capacity", .field = InAgent<&AgentConfig::replay_capacity>(),
     .help = "replay memory capacity", .low = 1},
    {.name = "alpha", .key = "initial_alpha", .form = F::kReal, .field = InAgent<&AgentConfig::initial_alpha>(),
     .help = "initial temperature (tuned towards --target-entropy)", .low = 0, .low_open = true},
    {.name = "target-entropy", .key = "target_entropy", .form = F::kReal, .field = InAgent<&AgentConfig::target_entropy>(),
     .help = "entropy the temperature is tuned towards (auto: -|A| for continuous actions, 0.5 log K for K discrete "
             "ones)",
     .optional_in_json = true, .nan_word = "auto"},
    {.name = "out", .form = F::kText, .field = Of<&TrainConfig::run_dir>(),
     .help = "run folder to write (required unless --resume)", .show_default = false},
    {.name = "overwrite", .form = F::kSwitch, .field = Of<&TrainConfig::overwrite>(),
     .help = "--out may name a folder holding a run: its run files are removed first"},
    {.name = "threads", .form = F::kWord, .field = InAgent<&AgentConfig::threads>(),
     .help = "threads inside each update: 1, 2 (the twin critics and the products side by side) or auto (2 where "
             "this process may use two CPUs); 1 by default, so that a seed gives the same bits on any machine",
     .low = 1, .high = 2, .words = kThreadWords},
    {.name = "memory-limit", .form = F::kByteSize, .field = Of<&TrainConfig::memory_limit_bytes>(),
     .help = "refuse runs whose memory estimate is above SIZE (e.g. 8G); default: the machine's available memory",
     .show_default = false, .value_name = "SIZE"},
    {.name = "quiet", .form = F::kSwitch, .field = Of<&TrainConfig::progress>(), .help = "no progress line",
     .switch_value = false},
};

// The names of Stable-Baselines3 and CleanRL where they differ from the rows'.
const TrainAlias kAliases[] = {
    {.name = "total-timesteps", .options = {"steps", nullptr}, .help = "the same as --steps (Stable-Baselines3's name)"},
    {.name = "batch-size", .options = {"batch", nullptr}, .help = "the same as --batch"},
    {.name = "buffer-size", .options = {"replay", nullptr}, .help = "the same as --replay (replay memory capacity)"},
    {.name = "learning-starts", .options = {"warmup", "update-after"},
     .help = "--warmup and --update-after both (as in Stable-Baselines3 and CleanRL: random actions and no "
             "gradient steps before this step)"},
    {.name = "tau", .options = {"polyak", nullptr}, .complement = true,
     .help = "target smoothing as Stable-Baselines3 and CleanRL write it: --polyak 1 - tau (--tau 0.005 is --polyak "
             "0.995)"},
};

// "a or b", "a, b or c".
std::string WordList(std::span<const OptionWord> words) {
  std::string list;
  for (std::size_t i = 0; i < words.size(); ++i) {
    if (i > 0) list += i + 1 == words.size() ? " or " : ", ";
    list += words[i].text;
  }
  return list;
}

bool ParseSizes(const std::string& text, std::vector<int>* sizes) {
  sizes->clear();
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    try {
      std::size_t used = 0;
      const int v = std::stoi(item, &used);
      if (used != item.size() || v <= 0) return false;
      sizes->push_back(v);
    } catch (...) {
      return false;
    }
  }
  return !sizes->empty();
}

// The range a row's message states: "positive", ">= 0", "a finite positive number", ...
std::string RangeText(const TrainOption& o, bool real) {
  if (real && o.low == -kInf && o.high == kInf) return "a finite number";
  if (o.high == kInf) {
    if (real)
      return o.low_open ? (o.low == 0 ? std::string("a finite positive number") : fmt::format("a finite number > {}", o.low))
                        : fmt::format("a finite number >= {}", o.low);
    if (o.low == 1 && !o.low_open) return "positive";
    return fmt::format("{} {}", o.low_open ? ">" : ">=", o.low);
  }
  return fmt::format("in {}{}, {}]", o.low_open ? "(" : "[", o.low, o.high);
}

// Typed reads of config.json values: each value is checked for its JSON type and for fitting
// the C++ type before it is converted.
class JsonValue {
 public:
  JsonValue(const nlohmann::json& v, const char* key, const std::string& source) : v_(v), key_(key), source_(source) {}

  template <typename Int>
  Status Integer(Int* out) const {
    const bool fits = v_.is_number_unsigned() ? v_.get<std::uint64_t>() <= static_cast<std::uint64_t>(std::numeric_limits<Int>::max())
                      : v_.is_number_integer() ? v_.get<std::int64_t>() >= static_cast<std::int64_t>(std::numeric_limits<Int>::min()) &&
                                                     (std::numeric_limits<Int>::max() >= std::numeric_limits<std::int64_t>::max() ||
                                                      v_.get<std::int64_t>() <= static_cast<std::int64_t>(std::numeric_limits<Int>::max()))
                                               : false;
    if (!fits)
      return Bad(fmt::format("{} is not an integer in [{}, {}]", v_.dump(), std::numeric_limits<Int>::min(),
                             std::numeric_limits<Int>::max()));
    *out = v_.get<Int>();
    return Status::Ok();
  }

  template <typename Real>
  Status Number(Real* out) const {
    if (!v_.is_number()) return Bad(v_.dump() + " is not a number");
    const double d = v_.get<double>();
    if (!std::isfinite(d) || std::abs(d) > static_cast<double>(std::numeric_limits<Real>::max()))
      return Bad(fmt::format("{} is not a finite number that fits a {}", v_.dump(), sizeof(Real) == 4 ? "float" : "double"));
    *out = static_cast<Real>(d);
    return Status::Ok();
  }

  Status Text(std::string* out) const {
    if (!v_.is_string()) return Bad(v_.dump() + " is not a string");
    *out = v_.get<std::string>();
    return Status::Ok();
  }

  Status Sizes(std::vector<int>* out) const {
    if (!v_.is_array()) return Bad(v_.dump() + " is not a list of layer sizes");
    out->clear();
    for (const nlohmann::json& e : v_) {
      if (!(e.is_number_unsigned() || e.is_number_integer()) || e.get<std::int64_t>() <= 0 ||
          e.get<std::int64_t>() > std::numeric_limits<int>::max())
        return Bad(e.dump() + " is not a positive layer size");
      out->push_back(e.get<int>());
    }
    return Status::Ok();
  }

  Status Bad(const std::string& what) const {
    return Status::InvalidArgument(fmt::format("{}: key '{}': {}", source_, key_, PrintableText(what)));
  }

 private:
  const nlohmann::json& v_;
  const char* key_;
  const std::string& source_;
};

template <typename T>
constexpr bool kIsNumber = std::is_arithmetic_v<T> && !std::is_same_v<T, bool>;

// A float setting as config.json records it: the shortest decimal that reads back as the
// same float (0.99, not the 0.9900000095367432 its double is), so a value given with up to
// 7 significant digits is recorded as it was given and reads back as the float the run used.
double RecordedReal(float f) { return std::strtod(fmt::format("{}", f).c_str(), nullptr); }

// An integer's text: digits with an optional sign, fraction and exponent ("1e6", "2.5e5"),
// whose value must be whole. Exact (no floating point): *negative and the magnitude.
enum class WholeText { kOk, kNotNumber, kNotWhole, kTooLarge };
WholeText ParseWholeText(const std::string& t, bool* negative, std::uint64_t* magnitude) {
  std::size_t i = 0;
  *negative = false;
  if (i < t.size() && (t[i] == '+' || t[i] == '-')) *negative = t[i++] == '-';
  auto digit = [&](std::size_t k) { return k < t.size() && std::isdigit(static_cast<unsigned char>(t[k])); };
  std::string digits;
  long exponent = 0;
  while (digit(i)) digits += t[i++];
  if (i < t.size() && t[i] == '.') {
    ++i;
    while (digit(i)) {
      digits += t[i++];
      --exponent;
    }
  }
  if (digits.empty()) return WholeText::kNotNumber;
  if (i < t.size() && (t[i] == 'e' || t[i] == 'E')) {
    ++i;
    bool minus = false;
    if (i < t.size() && (t[i] == '+' || t[i] == '-')) minus = t[i++] == '-';
    if (!digit(i)) return WholeText::kNotNumber;
    long e = 0;
    while (digit(i)) {
      if (e < 1000000) e = e * 10 + (t[i] - '0');
      ++i;
    }
    exponent += minus ? -e : e;
  }
  if (i != t.size()) return WholeText::kNotNumber;
  const std::size_t first = digits.find_first_not_of('0');
  if (first == std::string::npos) {
    *magnitude = 0;
    return WholeText::kOk;
  }
  digits.erase(0, first);
  while (exponent < 0 && digits.back() == '0') {
    digits.pop_back();
    ++exponent;
  }
  if (exponent < 0) return WholeText::kNotWhole;
  if (static_cast<long>(digits.size()) + exponent > 20) return WholeText::kTooLarge;
  constexpr std::uint64_t kTop = std::numeric_limits<std::uint64_t>::max();
  std::uint64_t v = 0;
  digits.append(static_cast<std::size_t>(exponent), '0');
  for (char c : digits) {
    const auto d = static_cast<std::uint64_t>(c - '0');
    if (v > (kTop - d) / 10) return WholeText::kTooLarge;
    v = v * 10 + d;
  }
  *magnitude = v;
  return WholeText::kOk;
}

// An integer field from its command-line text; `name` is the option as given.
template <typename Int>
Status ParseIntegerText(const char* name, const std::string& text, Int* out) {
  bool negative = false;
  std::uint64_t magnitude = 0;
  const WholeText parsed = ParseWholeText(text, &negative, &magnitude);
  if (parsed == WholeText::kNotNumber || parsed == WholeText::kNotWhole)
    return Status::InvalidArgument(fmt::format("--{}: '{}' is not a whole number", name, PrintableText(text)));
  constexpr auto kLow = std::numeric_limits<Int>::min();
  constexpr auto kHigh = std::numeric_limits<Int>::max();
  bool fits = parsed == WholeText::kOk;
  if (fits && negative) {
    fits = magnitude == 0 || (std::is_signed_v<Int> && magnitude - 1 <= static_cast<std::uint64_t>(kHigh));
  } else if (fits) {
    fits = magnitude <= static_cast<std::uint64_t>(kHigh);
  }
  if (!fits)
    return Status::InvalidArgument(
        fmt::format("--{}: {} is not an integer in [{}, {}]", name, PrintableText(text), kLow, kHigh));
  if (negative && magnitude > 0) {
    // -(magnitude - 1) - 1 stays inside Int for its minimum too.
    *out = static_cast<Int>(-static_cast<Int>(magnitude - 1) - 1);
  } else {
    *out = static_cast<Int>(magnitude);
  }
  return Status::Ok();
}

// A real field from its text, as its own type reads it (strtof for a float), "inf" and "nan"
// included; the whole text must be the number.
template <typename Real>
Status ParseRealText(const char* name, const std::string& text, Real* out) {
  const char* begin = text.c_str();
  char* end = nullptr;
  errno = 0;
  Real v;
  if constexpr (std::is_same_v<Real, float>) v = std::strtof(begin, &end);
  else v = static_cast<Real>(std::strtod(begin, &end));
  const bool blank = text.empty() || std::isspace(static_cast<unsigned char>(text[0]));
  if (blank || end != begin + text.size())
    return Status::InvalidArgument(fmt::format("--{}: '{}' is not a number", name, PrintableText(text)));
  *out = v;  // out of range: +-inf or a denormal, which the range check refuses or accepts
  return Status::Ok();
}

// Sets a kWord row's field to `value`.
template <typename T>
void SetWordValue(T& field, int value) {
  if constexpr (std::is_arithmetic_v<T>) field = static_cast<T>(value);
}

}  // namespace

std::span<const TrainOption> TrainOptions() { return kOptions; }

std::span<const TrainAlias> TrainAliases() { return kAliases; }

const TrainOption* FindTrainOption(const std::string& name) {
  for (const TrainOption& o : kOptions)
    if (name == o.name) return &o;
  return nullptr;
}

std::string OptionText(const TrainOption& o, const TrainConfig& c) {
  return std::visit(
      [&](auto field) -> std::string {
        const auto& v = OptionValue(field, c);
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, std::string>) {
          return v;
        } else if constexpr (std::is_same_v<T, std::vector<int>>) {
          return fmt::format("{}", fmt::join(v, ","));
        } else if constexpr (std::is_same_v<T, Algorithm>) {
          return AlgorithmName(v);
        } else {
          if (o.form == OptionForm::kWord)
            for (const OptionWord& w : o.words)
              if (w.value == static_cast<int>(v)) return w.text;
          if constexpr (std::is_floating_point_v<T>)
            if (std::isnan(v) && o.nan_word != nullptr) return o.nan_word;
          if constexpr (std::is_same_v<T, bool>) return v ? "true" : "false";
          else return fmt::format("{}", v);
        }
      },
      o.field);
}

Status CheckOptionRange(const TrainOption& o, const TrainConfig& c) {
  return std::visit(
      [&](auto field) -> Status {
        const auto& v = OptionValue(field, c);
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, std::vector<int>>) {
          if (static_cast<int>(v.size()) < o.min_layers)
            return Status::InvalidArgument(fmt::format("--{}: at least {} hidden layer{} needed", o.name,
                                                       o.min_layers == 1 ? "one" : std::to_string(o.min_layers),
                                                       o.min_layers == 1 ? " is" : "s are"));
          for (int h : v)
            if (h <= 0) return Status::InvalidArgument(fmt::format("--{}: layer size {} is not positive", o.name, h));
          return Status::Ok();
        } else if constexpr (kIsNumber<T>) {
          constexpr bool real = std::is_floating_point_v<T>;
          if constexpr (real)
            if (std::isnan(v) && o.nan_word != nullptr) return Status::Ok();  // the word's value
          if (o.low == -kInf && o.high == kInf && (!real || std::isfinite(static_cast<double>(v)))) return Status::Ok();
          // The negated comparisons refuse NaN.
          const double x = static_cast<double>(v);
          const bool inside = (o.low_open ? x > o.low : x >= o.low) && x <= o.high && (!real || std::isfinite(x));
          if (inside) return Status::Ok();
          // The value as its own type prints it (a float 1.01, not 1.0099999904632568).
          return Status::InvalidArgument(fmt::format("--{}: {} is not {}", o.name, v, RangeText(o, real)));
        } else {
          return Status::Ok();
        }
      },
      o.field);
}

void WriteOptionJson(const TrainOption& o, const TrainConfig& c, nlohmann::json* doc) {
  nlohmann::json& j = (*doc)[o.key];
  std::visit(
      [&](auto field) {
        const auto& v = OptionValue(field, c);
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, Algorithm>) {
          j = AlgorithmName(v);
        } else if constexpr (std::is_same_v<T, float>) {
          // NaN: the followed row's value, or the word.
          float f = v;
          if (std::isnan(f) && o.nan_word != nullptr) {
            const TrainOption* follows = o.nan_follows != nullptr ? FindTrainOption(o.nan_follows) : nullptr;
            const auto* followed = follows != nullptr ? std::get_if<OptionFieldOf<float>>(&follows->field) : nullptr;
            if (followed == nullptr) {
              j = o.nan_word;
              return;
            }
            f = OptionValue(*followed, c);
          }
          j = RecordedReal(f);
        } else if (o.form == OptionForm::kWord) {
          j = OptionText(o, c);
        } else {
          j = v;
        }
      },
      o.field);
}

Status ReadOptionJson(const TrainOption& o, const nlohmann::json& doc, const std::string& source, TrainConfig* c) {
  const auto it = doc.find(o.key);
  if (it == doc.end()) {
    if (!o.optional_in_json) return Status::InvalidArgument(fmt::format("{}: key '{}' is missing", source, o.key));
    const TrainConfig defaults;
    std::visit([&](auto field) { field(*c) = OptionValue(field, defaults); }, o.field);
    return Status::Ok();
  }
  const JsonValue value(*it, o.key, source);
  return std::visit(
      [&](auto field) -> Status {
        auto& v = field(*c);
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, std::string>) {
          BPQL_RETURN_IF_ERROR(value.Text(&v));
          if (o.canonical != nullptr && o.canonical_in_json)
            if (Status s = o.canonical(&v); !s.ok()) return value.Bad(s.message());
          return Status::Ok();
        } else if constexpr (std::is_same_v<T, std::vector<int>>) {
          return value.Sizes(&v);
        } else if constexpr (std::is_same_v<T, Algorithm>) {
          std::string name;
          BPQL_RETURN_IF_ERROR(value.Text(&name));
          if (Status a = ParseAlgorithm(name, &v); !a.ok()) return value.Bad(a.message());
          return Status::Ok();
        } else {
          if (o.form == OptionForm::kWord) {
            std::string word;
            BPQL_RETURN_IF_ERROR(value.Text(&word));
            for (const OptionWord& w : o.words)
              if (word == w.text) {
                SetWordValue(v, w.value);
                return Status::Ok();
              }
            return value.Bad(fmt::format("'{}' is not {}", word, WordList(o.words)));
          }
          if constexpr (std::is_floating_point_v<T>) {
            if (o.nan_word != nullptr && it->is_string() && it->get<std::string>() == o.nan_word) {
              v = std::numeric_limits<T>::quiet_NaN();
              return Status::Ok();
            }
            return value.Number(&v);
          } else if constexpr (kIsNumber<T>) {
            return value.Integer(&v);
          }
          else return value.Bad("is not stored in config.json");
        }
      },
      o.field);
}

namespace {

// ParseOptionText with the option named `name` in its messages (a row's name or an alias).
Status ParseOptionTextAs(const TrainOption& o, const char* name, const std::string& text, TrainConfig* c) {
  return std::visit(
      [&](auto field) -> Status {
        auto& v = field(*c);
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, std::vector<int>>) {
          if (!ParseSizes(text, &v))
            return Status::InvalidArgument(fmt::format("--{} '{}' is not a list of positive sizes", o.name, PrintableText(text)));
          return Status::Ok();
        } else if constexpr (std::is_same_v<T, Algorithm>) {
          if (Status s = ParseAlgorithm(text, &v); !s.ok())
            return Status::InvalidArgument(fmt::format("--{}: {}", o.name, PrintableText(s.message())));
          return Status::Ok();
        } else if constexpr (std::is_same_v<T, std::string>) {
          std::string given = text;
          if (o.canonical != nullptr)
            if (Status s = o.canonical(&given); !s.ok())
              return Status::InvalidArgument(fmt::format("--{}: {}", name, PrintableText(s.message())));
          v = given;
          return Status::Ok();
        } else {
          if constexpr (kIsNumber<T>) {
            if (o.form != OptionForm::kWord) {
              if constexpr (std::is_floating_point_v<T>) {
                if (o.nan_word != nullptr && text == o.nan_word) {
                  v = std::numeric_limits<T>::quiet_NaN();
                  return Status::Ok();
                }
                BPQL_RETURN_IF_ERROR(ParseRealText(name, text, &v));
                // NaN is the word's value: "nan" itself is not a value of the setting.
                if (o.nan_word != nullptr && std::isnan(v))
                  return Status::InvalidArgument(fmt::format("--{}: {} is not {} (or {})", name, PrintableText(text),
                                                             RangeText(o, true), o.nan_word));
                return Status::Ok();
              } else {
                return ParseIntegerText(name, text, &v);
              }
            }
          }
          for (const OptionWord& w : o.words)
            if (text == w.text) {
              SetWordValue(v, w.value == kAutoThreadsWord ? std::min(2, AutoParallelThreads()) : w.value);
              return Status::Ok();
            }
          return Status::InvalidArgument(
              fmt::format("--{} must be {}, not '{}'", o.name, WordList(o.words), PrintableText(text)));
        }
      },
      o.field);
}

}  // namespace

Status ParseOptionText(const TrainOption& o, const std::string& text, TrainConfig* c) {
  return ParseOptionTextAs(o, o.name, text, c);
}

Status ParseAliasText(const TrainAlias& alias, const std::string& text, TrainConfig* c) {
  for (const char* name : alias.options) {
    if (name == nullptr) continue;
    const TrainOption* o = FindTrainOption(name);
    if (o == nullptr) return Status::InvalidArgument(fmt::format("--{}: no setting --{}", alias.name, name));
    if (!alias.complement) {
      BPQL_RETURN_IF_ERROR(ParseOptionTextAs(*o, alias.name, text, c));
      continue;
    }
    // 1 - the value, computed in double from the text, then stored as the field's type.
    double x = 0;
    BPQL_RETURN_IF_ERROR(ParseRealText(alias.name, text, &x));
    if (!(x >= 0 && x <= 1)) return Status::InvalidArgument(fmt::format("--{}: {} is not in [0, 1]", alias.name, PrintableText(text)));
    // Refused here, in the words the user typed: the row's own check would speak of the row.
    if (1.0 - x < 0.5)
      return Status::InvalidArgument(fmt::format(
          "--{}: {} is above 0.5: it is the share of the online network mixed into the target per update "
          "(1 - --{}; Stable-Baselines3's and CleanRL's default is 0.005)",
          alias.name, PrintableText(text), name));
    std::visit(
        [&](auto field) {
          auto& v = field(*c);
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_floating_point_v<T>) v = static_cast<T>(1.0 - x);
        },
        o->field);
  }
  return Status::Ok();
}

namespace {

// The checks that involve several settings or the task, after every row's own.
Status CheckAcrossOptions(const TrainConfig& c) {
  // A polyak below 0.5 keeps less of the target than it replaces: a tau given as --polyak
  // (--polyak 0.005 for SB3's tau 0.005) would otherwise train with a target that barely lags.
  if (c.agent.polyak < 0.5f)
    return Status::InvalidArgument(fmt::format(
        "--polyak: {} is below 0.5, which looks like a tau: polyak is the share of the target kept per update "
        "(target <- p target + (1-p) online) and is 1 - tau; --tau {} gives --polyak {}",
        c.agent.polyak, c.agent.polyak, RecordedReal(1.0f - c.agent.polyak)));
  if (c.agent.batch_size > c.agent.replay_capacity)
    return Status::InvalidArgument(fmt::format("--batch {} is larger than --replay {} (the minibatch is drawn from the replay memory)",
                                               c.agent.batch_size, c.agent.replay_capacity));
  if (!c.obs_delay_dist.empty()) {
    DelayDistribution dist;
    if (Status s = ParseDelayDistribution(c.obs_delay_dist, &dist); !s.ok())
      return Status::InvalidArgument("--obs-delay-dist: " + s.message());
    if (c.obs_delay != 0 && c.obs_delay != dist.max_delay())
      return Status::InvalidArgument(fmt::format(
          "--obs-delay {} and --obs-delay-dist {} disagree: with random delays the agent works with the constant "
          "delay D = {} (leave --obs-delay out, or give --obs-delay {})",
          c.obs_delay, PrintableText(c.obs_delay_dist), dist.max_delay(), dist.max_delay()));
  }
  if (c.agent.algorithm == Algorithm::kSac && ObservationDelay(c) + static_cast<long>(c.action_delay) != 0)
    return Status::InvalidArgument(c.obs_delay_dist.empty()
                                       ? "--algo sac is the undelayed reference: it needs --obs-delay 0 --action-delay 0"
                                       : "--algo sac is the undelayed reference: it needs --obs-delay-dist probs:1 (D = 0) "
                                         "and --action-delay 0");
  if (c.agent.aux_delay != 0 && c.agent.algorithm != Algorithm::kAdSac)
    return Status::InvalidArgument(fmt::format("--aux-delay: {} is given, but only --algo ad-sac has an auxiliary delay (--algo is {})",
                                               c.agent.aux_delay, AlgorithmName(c.agent.algorithm)));
  if (c.agent.aux_delay > ObservationDelay(c) + static_cast<long>(c.action_delay))
    return Status::InvalidArgument(fmt::format(
        "--aux-delay: {} is more than the total delay {} (--obs-delay + --action-delay); 0 <= n <= the total delay",
        c.agent.aux_delay, ObservationDelay(c) + static_cast<long>(c.action_delay)));
  std::unique_ptr<Environment> env;
  Status s = MakeRunEnvironment(c, c.actuator_noise, 0, &env);
  if (!s.ok()) return Status(s.code() == StatusCode::kResourceExhausted ? s.code() : StatusCode::kInvalidArgument,
                             (c.model_file.empty() ? "--env: " : "--model: ") + s.message());
  // Then the sizes, from the task's dimensions, before anything is allocated from them.
  TrainShape shape;
  shape.obs_dim = env->observation_dim();
  shape.discrete = env->discrete();
  shape.act_width = env->discrete() ? env->num_actions() : env->action_dim();
  shape.env_action_dim = env->action_dim();
  TrainMemory memory;
  BPQL_RETURN_IF_ERROR(EstimateTrainMemory(c, shape, &memory));
  if (memory.overflow)
    return Status::ResourceExhausted("the run would need more than 2^64 bytes of memory (" + memory.ToEstimate().breakdown +
                                     "); --replay, --batch, --hidden or the delays are far too large");
  const Status fits = memory.ToEstimate().Check(c.memory_limit_bytes);
  if (!fits.ok())
    return Status::ResourceExhausted("--memory-limit: the " + fits.message() +
                                     " (--memory-limit SIZE sets the limit; --replay, --batch, --hidden shrink the run)");
  return Status::Ok();
}

}  // namespace

Status ValidateTrainConfig(const TrainConfig& c) {
  // The run's records are JSON, which holds UTF-8 only: a name that is not would stop the run
  // after its folder was made (config.json's "model", run_info.json's command line).
  for (const auto& [what, text] : {std::pair{"--out", &c.run_dir}, std::pair{"--model", &c.model_file}})
    if (!IsValidUtf8(*text))
      return Status::InvalidArgument(fmt::format("{} {}: the name is not valid UTF-8 (a run's records are JSON); "
                                                 "rename it", what, PrintableText(*text)));
  for (const TrainOption& o : kOptions) BPQL_RETURN_IF_ERROR(CheckOptionRange(o, c));
  return CheckAcrossOptions(c);
}

}  // namespace bpql::deep
