// The options table: every stored row round-trips through config.json, every row's range
// check refuses just outside its bounds and accepts the bounds, and the table's texts are the
// command line's.
#include "bpql/deep/training/train_options.hpp"

#include <cmath>
#include <limits>
#include <set>
#include <stdexcept>
#include <type_traits>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "bpql/deep/training/run_files.hpp"

namespace bpql::deep {
namespace {

// A valid small configuration (ValidateTrainConfig passes).
TrainConfig Small() {
  TrainConfig c;
  c.steps = 100;
  c.agent.hidden = {8};
  c.agent.model_hidden = {8};
  c.agent.batch_size = 8;
  c.agent.replay_capacity = 100;
  return c;
}

// Sets `option`'s field of `c` to a value other than its default (and within its range).
void SetOtherValue(const TrainOption& option, TrainConfig* c) {
  std::visit(
      [&](auto field) {
        if constexpr (std::is_same_v<decltype(field), OptionEnumField<TrainConfig>>) {
          const auto a = static_cast<Algorithm>(field.get(*c));
          field.set(*c, static_cast<int>(a == Algorithm::kDelayedSac ? Algorithm::kBpql : Algorithm::kDelayedSac));
          return;
        } else {
        auto& v = field(*c);
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, std::string>) v += "-other";
        else if constexpr (std::is_same_v<T, std::vector<int>>) v = {7, 3, 5};
        else if constexpr (std::is_same_v<T, bool>) v = !v;
        else if constexpr (std::is_floating_point_v<T>) v = v == T(0.375) ? T(0.25) : T(0.375);
        else v = v == T(2) ? T(3) : T(2);
        }
      },
      option.field);
}

bool SameField(const TrainOption& option, const TrainConfig& a, const TrainConfig& b) {
  return std::visit(
      [&](auto field) {
        if constexpr (std::is_same_v<decltype(field), OptionEnumField<TrainConfig>>) return field.get(a) == field.get(b);
        else return OptionValue(field, a) == OptionValue(field, b);
      },
      option.field);
}

TEST(TrainOptionsTest, NamesAndKeysAreUniqueAndEveryRowHasHelp) {
  std::set<std::string> names, keys;
  for (const TrainOption& o : TrainOptions()) {
    EXPECT_TRUE(names.insert(o.name).second) << o.name;
    if (o.key != nullptr) {
      EXPECT_TRUE(keys.insert(o.key).second) << o.key;
    }
    EXPECT_GT(std::string(o.help).size(), 5u) << o.name;
    EXPECT_EQ(FindTrainOption(o.name), &o);
  }
  EXPECT_EQ(FindTrainOption("no-such-option"), nullptr);
  EXPECT_EQ(keys.size(), 32u);  // config.json's keys
  EXPECT_EQ(TrainConfigToJson(TrainConfig()).size(), keys.size());
}

TEST(TrainOptionsTest, EveryStoredRowRoundTripsThroughConfigJson) {
  for (const TrainOption& o : TrainOptions()) {
    if (o.key == nullptr) continue;
    SCOPED_TRACE(o.name);
    TrainConfig written;
    SetOtherValue(o, &written);
    ASSERT_FALSE(SameField(o, written, TrainConfig())) << "the test value is the default";
    // Through the text, as a run folder holds it.
    const nlohmann::json doc = nlohmann::json::parse(TrainConfigToJson(written).dump(2));
    TrainConfig read;
    for (const TrainOption& r : TrainOptions())
      if (r.key != nullptr) {
        ASSERT_TRUE(ReadOptionJson(r, doc, "config.json", &read).ok()) << r.name;
      }
    EXPECT_TRUE(SameField(o, read, written));
    EXPECT_EQ(TrainConfigToJson(read), TrainConfigToJson(written));
  }
}

TEST(TrainOptionsTest, SettingsConfigJsonDoesNotStoreAreAbsentAndOldFilesLoadWithDefaults) {
  TrainConfig c = Small();
  c.agent.threads = 2;
  c.memory_limit_bytes = 1 << 30;
  c.run_dir = "somewhere";
  nlohmann::json doc = TrainConfigToJson(c);
  for (const char* absent : {"threads", "memory_limit", "memory-limit", "out", "run_dir", "overwrite", "quiet", "progress"})
    EXPECT_FALSE(doc.contains(absent)) << absent;
  // Files from before model and start_actions were stored.
  doc.erase("model");
  doc.erase("start_actions");
  TrainConfig read;
  read.model_file = "stale";
  read.random_start_actions = true;
  ASSERT_TRUE(ParseTrainConfig(doc, "old.json", &read).ok());
  EXPECT_EQ(read.model_file, "");
  EXPECT_FALSE(read.random_start_actions);
  EXPECT_EQ(read.agent.threads, 1);
  EXPECT_EQ(TrainConfigToJson(read), TrainConfigToJson(Small()));
}

// The value just below (or above) `x` in the field's own type.
template <typename T>
T Beside(double x, bool above) {
  if constexpr (std::is_floating_point_v<T>)
    return std::nextafter(static_cast<T>(x), above ? std::numeric_limits<T>::infinity() : -std::numeric_limits<T>::infinity());
  else return static_cast<T>(x) + (above ? 1 : -1);
}

TEST(TrainOptionsTest, EveryRangeRefusesJustOutsideAndAcceptsItsBounds) {
  int ranged = 0;
  for (const TrainOption& o : TrainOptions()) {
    SCOPED_TRACE(o.name);
    auto check = [&](auto edit) {
      TrainConfig c = Small();
      edit(c);
      return CheckOptionRange(o, c);
    };
    ASSERT_TRUE(check([](TrainConfig&) {}).ok());
    std::visit(
        [&](auto field) {
          if constexpr (!std::is_same_v<decltype(field), OptionEnumField<TrainConfig>>) {
          using T = std::decay_t<decltype(field(std::declval<TrainConfig&>()))>;
          if constexpr (std::is_same_v<T, std::vector<int>>) {
            ++ranged;
            if (o.min_layers > 0) {
              const Status s = check([&](TrainConfig& c) { field(c).assign(static_cast<std::size_t>(o.min_layers) - 1, 8); });
              EXPECT_FALSE(s.ok());
              EXPECT_EQ(s.message().rfind(std::string("--") + o.name + ": ", 0), 0u) << s.message();
            }
            EXPECT_TRUE(check([&](TrainConfig& c) { field(c).assign(static_cast<std::size_t>(o.min_layers), 8); }).ok());
            EXPECT_TRUE(check([&](TrainConfig& c) { field(c) = {1, 1}; }).ok());
            const Status s = check([&](TrainConfig& c) { field(c) = {8, 0}; });
            EXPECT_EQ(s.message(), std::string("--") + o.name + ": layer size 0 is not positive");
          } else if constexpr (std::is_arithmetic_v<T> && !std::is_same_v<T, bool>) {
            const bool has_low = std::isfinite(o.low), has_high = std::isfinite(o.high);
            if (!has_low && !has_high) return;
            ++ranged;
            auto expect_refused = [&](T v) {
              const Status s = check([&](TrainConfig& c) { field(c) = v; });
              EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << v;
              EXPECT_EQ(s.message().rfind(std::string("--") + o.name + ": ", 0), 0u) << s.message();
            };
            auto expect_accepted = [&](T v) { EXPECT_TRUE(check([&](TrainConfig& c) { field(c) = v; }).ok()) << v; };
            if (has_low) {
              if (o.low_open) {
                expect_refused(static_cast<T>(o.low));
                expect_accepted(Beside<T>(o.low, true));
              } else {
                expect_accepted(static_cast<T>(o.low));
                expect_refused(Beside<T>(o.low, false));
              }
            }
            if (has_high) {
              expect_accepted(static_cast<T>(o.high));
              expect_refused(Beside<T>(o.high, true));
            }
            if constexpr (std::is_floating_point_v<T>) {
              // NaN is the nan_word's value ("lr", "auto") in the rows that have one.
              if (o.nan_word == nullptr) expect_refused(std::numeric_limits<T>::quiet_NaN());
              else expect_accepted(std::numeric_limits<T>::quiet_NaN());
              expect_refused(std::numeric_limits<T>::infinity());
            }
          }
          }
        },
        o.field);
  }
  EXPECT_GE(ranged, 18);  // every number but the seed and the memory limit, and both layer lists
}

TEST(TrainOptionsTest, RangeMessagesAreTheCommandLinesAndValidationRunsEveryRow) {
  auto message = [](const char* name, void (*edit)(TrainConfig&)) {
    TrainConfig c = Small();
    edit(c);
    return CheckOptionRange(*FindTrainOption(name), c).message();
  };
  EXPECT_EQ(message("lr", [](TrainConfig& c) { c.agent.lr = -0.1f; }), "--lr: -0.1 is not a finite positive number");
  EXPECT_EQ(message("gamma", [](TrainConfig& c) { c.agent.gamma = 1.01f; }), "--gamma: 1.01 is not in [0, 1]");
  EXPECT_EQ(message("actuator-noise", [](TrainConfig& c) { c.actuator_noise = -1; }),
            "--actuator-noise: -1 is not a finite number >= 0");
  EXPECT_EQ(message("obs-delay", [](TrainConfig& c) { c.obs_delay = -2; }), "--obs-delay: -2 is not >= 0");
  EXPECT_EQ(message("steps", [](TrainConfig& c) { c.steps = 0; }), "--steps: 0 is not positive");
  EXPECT_EQ(message("threads", [](TrainConfig& c) { c.agent.threads = 3; }), "--threads: 3 is not in [1, 2]");
  EXPECT_EQ(message("hidden", [](TrainConfig& c) { c.agent.hidden = {}; }), "--hidden: at least one hidden layer is needed");
  TrainConfig c = Small();
  c.agent.threads = 0;
  EXPECT_EQ(ValidateTrainConfig(c).message(), "--threads: 0 is not in [1, 2]");
}

TEST(TrainOptionsTest, CommandLineTextsParseBackAndBadOnesAreRefusedNamingTheOption) {
  TrainConfig c;
  for (const TrainOption& o : TrainOptions()) {
    if (o.form != OptionForm::kSizes && o.form != OptionForm::kWord && o.form != OptionForm::kEnum) continue;
    SCOPED_TRACE(o.name);
    TrainConfig other;
    SetOtherValue(o, &other);
    ASSERT_TRUE(ParseOptionText(o, OptionText(o, other), &c).ok());
    EXPECT_TRUE(SameField(o, c, other));
  }
  EXPECT_EQ(OptionText(*FindTrainOption("lr"), c), "0.0003");
  EXPECT_EQ(OptionText(*FindTrainOption("hidden"), TrainConfig()), "256,256");
  EXPECT_EQ(ParseOptionText(*FindTrainOption("hidden"), "64,x", &c).message(), "--hidden '64,x' is not a list of positive sizes");
  EXPECT_EQ(ParseOptionText(*FindTrainOption("start-actions"), "sometimes", &c).message(),
            "--start-actions must be noop or random, not 'sometimes'");
  EXPECT_EQ(ParseOptionText(*FindTrainOption("threads"), "3", &c).message(), "--threads must be 1, 2 or auto, not '3'");
  EXPECT_EQ(ParseOptionText(*FindTrainOption("algo"), "ppo", &c).message().rfind("--algo: unknown algorithm 'ppo'", 0), 0u);
  ASSERT_TRUE(ParseOptionText(*FindTrainOption("threads"), "auto", &c).ok());
  EXPECT_GE(c.agent.threads, 1);
  EXPECT_LE(c.agent.threads, 2);
}

TEST(TrainOptionsTest, ConfigJsonValuesAreCheckedForTypeAndFit) {
  nlohmann::json doc = TrainConfigToJson(Small());
  TrainConfig c;
  doc["batch_size"] = 2.5;
  EXPECT_EQ(ReadOptionJson(*FindTrainOption("batch"), doc, "f.json", &c).message(),
            "f.json: key 'batch_size': 2.5 is not an integer in [-2147483648, 2147483647]");
  doc["lr"] = 1e300;
  EXPECT_EQ(ReadOptionJson(*FindTrainOption("lr"), doc, "f.json", &c).message(),
            "f.json: key 'lr': 1e+300 is not a finite number that fits a float");
  doc["start_actions"] = "sometimes";
  EXPECT_EQ(ReadOptionJson(*FindTrainOption("start-actions"), doc, "f.json", &c).message(),
            "f.json: key 'start_actions': 'sometimes' is not noop or random");
  doc["hidden"] = nlohmann::json::array({8, 0});
  EXPECT_EQ(ReadOptionJson(*FindTrainOption("hidden"), doc, "f.json", &c).message(),
            "f.json: key 'hidden': 0 is not a positive layer size");
  doc.erase("seed");
  EXPECT_EQ(ReadOptionJson(*FindTrainOption("seed"), doc, "f.json", &c).message(), "f.json: key 'seed' is missing");
}

// Integers on the command line: whole values, exponents included, exactly; anything else or
// anything outside the field's type is refused naming the option (a uint64 seed of -1 used to
// wrap to 2^64 - 1).
TEST(TrainOptionsTest, IntegerTextsAcceptExponentsOfWholeValuesAndRefuseTheRest) {
  auto parsed = [](const char* name, const std::string& text, long* value) {
    TrainConfig c;
    const TrainOption& o = *FindTrainOption(name);
    const Status s = ParseOptionText(o, text, &c);
    if (s.ok()) *value = static_cast<long>(std::visit([&](auto field) -> double {
                  if constexpr (std::is_same_v<decltype(field), OptionEnumField<TrainConfig>>) {
                    return -1;
                  } else {
                    const auto& v = OptionValue(field, c);
                    if constexpr (std::is_arithmetic_v<std::decay_t<decltype(v)>>) return static_cast<double>(v);
                    else return -1;
                  }
                }, o.field));
    return s;
  };
  long v = 0;
  for (const auto& [text, expected] : std::vector<std::pair<std::string, long>>{
           {"1e6", 1000000}, {"1E5", 100000}, {"2.5e5", 250000}, {"100", 100}, {"+7", 7}, {"1.50e1", 15},
           {"3.0", 3}, {"0", 0}, {"1000e-3", 1}, {"12e+2", 1200}}) {
    ASSERT_TRUE(parsed("steps", text, &v).ok()) << text;
    EXPECT_EQ(v, expected) << text;
  }
  ASSERT_TRUE(parsed("obs-delay", "-2", &v).ok());
  EXPECT_EQ(v, -2);  // the range check refuses it, with its own message
  EXPECT_EQ(parsed("steps", "1.5", &v).message(), "--steps: '1.5' is not a whole number");
  EXPECT_EQ(parsed("steps", "1e-1", &v).message(), "--steps: '1e-1' is not a whole number");
  EXPECT_EQ(parsed("steps", "x12", &v).message(), "--steps: 'x12' is not a whole number");
  EXPECT_EQ(parsed("steps", "12 ", &v).message(), "--steps: '12 ' is not a whole number");
  EXPECT_EQ(parsed("steps", "", &v).message(), "--steps: '' is not a whole number");
  EXPECT_EQ(parsed("seed", "-1", &v).message(), "--seed: -1 is not an integer in [0, 18446744073709551615]");
  EXPECT_EQ(parsed("seed", "1e20", &v).message(), "--seed: 1e20 is not an integer in [0, 18446744073709551615]");
  EXPECT_EQ(parsed("obs-delay", "3e9", &v).message(), "--obs-delay: 3e9 is not an integer in [-2147483648, 2147483647]");
  TrainConfig c;
  ASSERT_TRUE(ParseOptionText(*FindTrainOption("seed"), "18446744073709551615", &c).ok());
  EXPECT_EQ(c.seed, std::numeric_limits<std::uint64_t>::max());
  ASSERT_TRUE(ParseOptionText(*FindTrainOption("seed"), "-0", &c).ok());
  EXPECT_EQ(c.seed, 0u);
  ASSERT_TRUE(ParseOptionText(*FindTrainOption("obs-delay"), "-2147483648", &c).ok());
  EXPECT_EQ(c.obs_delay, std::numeric_limits<int>::min());
}

// Reals are read as their field's type reads them: the float the command line gives is the
// float strtof gives, so that a run's numbers do not depend on how the option was parsed.
TEST(TrainOptionsTest, RealTextsAreReadAsTheirTypeAndWordsStandForNaN) {
  TrainConfig c;
  ASSERT_TRUE(ParseOptionText(*FindTrainOption("gamma"), "0.99", &c).ok());
  EXPECT_EQ(c.agent.gamma, 0.99f);
  ASSERT_TRUE(ParseOptionText(*FindTrainOption("lr"), "3e-4", &c).ok());
  EXPECT_EQ(c.agent.lr, 3e-4f);
  ASSERT_TRUE(ParseOptionText(*FindTrainOption("actuator-noise"), "0.1", &c).ok());
  EXPECT_EQ(c.actuator_noise, 0.1);
  ASSERT_TRUE(ParseOptionText(*FindTrainOption("lr"), "inf", &c).ok());
  EXPECT_EQ(CheckOptionRange(*FindTrainOption("lr"), c).message(), "--lr: inf is not a finite positive number");
  EXPECT_EQ(ParseOptionText(*FindTrainOption("lr"), "fast", &c).message(), "--lr: 'fast' is not a number");
  EXPECT_EQ(ParseOptionText(*FindTrainOption("lr"), "0.1x", &c).message(), "--lr: '0.1x' is not a number");
  // The learning rates follow --lr unless given; the target entropy is the agent's own.
  const TrainConfig defaults;
  for (const char* name : {"actor-lr", "critic-lr", "alpha-lr"}) {
    EXPECT_EQ(OptionText(*FindTrainOption(name), defaults), "lr") << name;
    ASSERT_TRUE(ParseOptionText(*FindTrainOption(name), "0.001", &c).ok());
    ASSERT_TRUE(ParseOptionText(*FindTrainOption(name), "lr", &c).ok());
  }
  EXPECT_TRUE(std::isnan(c.agent.actor_lr));
  EXPECT_EQ(OptionText(*FindTrainOption("target-entropy"), defaults), "auto");
  ASSERT_TRUE(ParseOptionText(*FindTrainOption("target-entropy"), "-3", &c).ok());
  EXPECT_EQ(c.agent.target_entropy, -3.0f);
  ASSERT_TRUE(ParseOptionText(*FindTrainOption("target-entropy"), "inf", &c).ok());
  EXPECT_EQ(CheckOptionRange(*FindTrainOption("target-entropy"), c).message(), "--target-entropy: inf is not a finite number");
  ASSERT_TRUE(ParseOptionText(*FindTrainOption("target-entropy"), "auto", &c).ok());
  EXPECT_TRUE(std::isnan(c.agent.target_entropy));
  EXPECT_EQ(LearningRate(c.agent.critic_lr, 0.25f), 0.25f);
  EXPECT_EQ(LearningRate(0.5f, 0.25f), 0.5f);
}

// config.json holds the learning rates the run used (--lr's where not given) and "auto" for
// the agent's target entropy; files from before these keys load as --lr and auto.
TEST(TrainOptionsTest, LearningRatesAndTargetEntropyInConfigJson) {
  TrainConfig c = Small();
  c.agent.lr = 0.001f;
  c.agent.critic_lr = 0.002f;
  nlohmann::json doc = nlohmann::json::parse(TrainConfigToJson(c).dump());
  EXPECT_EQ(doc.at("actor_lr").dump(), "0.001");
  EXPECT_EQ(doc.at("critic_lr").dump(), "0.002");
  EXPECT_EQ(doc.at("alpha_lr").dump(), "0.001");
  EXPECT_EQ(doc.at("target_entropy"), "auto");
  TrainConfig read;
  ASSERT_TRUE(ParseTrainConfig(doc, "c.json", &read).ok());
  EXPECT_EQ(read.agent.actor_lr, 0.001f);
  EXPECT_EQ(read.agent.critic_lr, 0.002f);
  EXPECT_TRUE(std::isnan(read.agent.target_entropy));
  EXPECT_EQ(TrainConfigToJson(read), doc);
  for (const char* key : {"actor_lr", "critic_lr", "alpha_lr", "target_entropy"}) doc.erase(key);
  ASSERT_TRUE(ParseTrainConfig(doc, "old.json", &read).ok());
  EXPECT_TRUE(std::isnan(read.agent.actor_lr) && std::isnan(read.agent.critic_lr) && std::isnan(read.agent.alpha_lr));
  EXPECT_EQ(LearningRate(read.agent.actor_lr, read.agent.lr), 0.001f);
  doc["target_entropy"] = -2.5;
  ASSERT_TRUE(ParseTrainConfig(doc, "c.json", &read).ok());
  EXPECT_EQ(read.agent.target_entropy, -2.5f);
  doc["target_entropy"] = "lr";
  EXPECT_EQ(ParseTrainConfig(doc, "c.json", &read).message(), "c.json: key 'target_entropy': \"lr\" is not a number");
}

// The aliases set what they stand for, with their own name in messages; --tau is 1 - polyak.
TEST(TrainOptionsTest, AliasesSetTheirSettingsAndTauIsOneMinusPolyak) {
  auto alias = [](const std::string& name) -> const TrainAlias& {
    for (const TrainAlias& a : TrainAliases())
      if (name == a.name) return a;
    throw std::runtime_error("no alias " + name);
  };
  std::set<std::string> names;
  for (const TrainOption& o : TrainOptions()) names.insert(o.name);
  for (const TrainAlias& a : TrainAliases()) {
    EXPECT_TRUE(names.insert(a.name).second) << a.name;  // no alias is a row's name
    EXPECT_NE(FindTrainOption(a.options[0]), nullptr) << a.name;
    EXPECT_TRUE(a.options[1] == nullptr || FindTrainOption(a.options[1]) != nullptr) << a.name;
  }
  TrainConfig c;
  ASSERT_TRUE(ParseAliasText(alias("total-timesteps"), "1e6", &c).ok());
  EXPECT_EQ(c.steps, 1000000);
  ASSERT_TRUE(ParseAliasText(alias("batch-size"), "64", &c).ok());
  EXPECT_EQ(c.agent.batch_size, 64);
  ASSERT_TRUE(ParseAliasText(alias("buffer-size"), "2e5", &c).ok());
  EXPECT_EQ(c.agent.replay_capacity, 200000);
  ASSERT_TRUE(ParseAliasText(alias("learning-starts"), "5000", &c).ok());
  EXPECT_EQ(c.warmup_steps, 5000);
  EXPECT_EQ(c.update_after, 5000);
  ASSERT_TRUE(ParseAliasText(alias("tau"), "0.005", &c).ok());
  EXPECT_EQ(c.agent.polyak, 0.995f);  // the default's float: --tau 0.005 is the default run
  ASSERT_TRUE(ParseAliasText(alias("tau"), "0.02", &c).ok());
  EXPECT_EQ(c.agent.polyak, 0.98f);
  EXPECT_EQ(ParseAliasText(alias("tau"), "2", &c).message(), "--tau: 2 is not in [0, 1]");
  EXPECT_EQ(ParseAliasText(alias("tau"), "nan", &c).message(), "--tau: nan is not in [0, 1]");
  EXPECT_EQ(ParseAliasText(alias("total-timesteps"), "1.5", &c).message(), "--total-timesteps: '1.5' is not a whole number");
}

// A polyak that looks like a tau is refused with the --tau it probably meant.
TEST(TrainOptionsTest, APolyakBelowOneHalfIsRefusedPointingAtTau) {
  TrainConfig c = Small();
  c.agent.polyak = 0.005f;
  const Status s = ValidateTrainConfig(c);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message().rfind("--polyak: 0.005 is below 0.5, which looks like a tau", 0), 0u) << s.message();
  EXPECT_NE(s.message().find("--tau 0.005 gives --polyak 0.995"), std::string::npos) << s.message();
  c.agent.polyak = 0.5f;
  EXPECT_TRUE(ValidateTrainConfig(c).ok());
}

// Gymnasium ids and any case name the same task; config.json holds the canonical name.
TEST(TrainOptionsTest, EnvironmentNamesAcceptGymnasiumIdsInAnyCase) {
  const std::pair<const char*, const char*> names[] = {
      {"Pendulum-v1", "pendulum"}, {"PENDULUM", "pendulum"}, {"MountainCarContinuous-v0", "mountaincar"},
      {"CartPole-v1", "cartpole"}, {"InvertedPendulum-v4", "InvertedPendulum"}, {"halfcheetah", "HalfCheetah"},
      {"HalfCheetah-v4", "HalfCheetah"}, {"HalfCheetah-v5", "HalfCheetah"}, {"Hopper-v4", "Hopper"},
      {"Walker2d-v4", "Walker2d"}, {"Swimmer-v4", "Swimmer"}, {"Swimmer-v5", "Swimmer"}, {"Reacher-v4", "Reacher"},
      {"reacher", "Reacher"}, {"pendulum", "pendulum"}};
  const TrainOption& env = *FindTrainOption("env");
  for (const auto& [given, canonical] : names) {
    TrainConfig c;
    ASSERT_TRUE(ParseOptionText(env, given, &c).ok()) << given;
    EXPECT_EQ(c.env, canonical) << given;
    nlohmann::json doc = TrainConfigToJson(Small());
    doc["env"] = given;
    ASSERT_TRUE(ReadOptionJson(env, doc, "c.json", &c).ok()) << given;
    EXPECT_EQ(c.env, canonical) << given;
  }
  TrainConfig c;
  EXPECT_EQ(ParseOptionText(env, "Walker2d-v5", &c).message(),
            "--env: 'Walker2d-v5' is not the task here: v5 gives both feet friction 0.9 (v4: 1.9 on the left); the "
            "task here is Walker2d-v4");
  EXPECT_EQ(ParseOptionText(env, "CartPole-v0", &c).message().rfind("--env: 'CartPole-v0' is not the task here", 0), 0u);
  for (const char* v5 : {"Hopper-v5", "InvertedPendulum-v5", "Reacher-v5"})
    EXPECT_FALSE(ParseOptionText(env, v5, &c).ok()) << v5;
  // An unknown name is left to MakeEnvironment's message, which lists the tasks.
  ASSERT_TRUE(ParseOptionText(env, "Ant-v4", &c).ok());
  c.steps = 100;
  EXPECT_NE(ValidateTrainConfig(c).message().find("--env: unknown environment 'Ant-v4'"), std::string::npos);
}

}  // namespace
}  // namespace bpql::deep
