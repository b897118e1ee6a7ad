// The options table: every stored row round-trips through config.json, every row's range
// check refuses just outside its bounds and accepts the bounds, and the table's texts are the
// command line's.
#include "bpql/deep/training/train_options.hpp"

#include <cmath>
#include <set>
#include <type_traits>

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
        auto& v = field(*c);
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, std::string>) v += "-other";
        else if constexpr (std::is_same_v<T, std::vector<int>>) v = {7, 3, 5};
        else if constexpr (std::is_same_v<T, Algorithm>) v = v == Algorithm::kDelayedSac ? Algorithm::kBpql : Algorithm::kDelayedSac;
        else if constexpr (std::is_same_v<T, bool>) v = !v;
        else if constexpr (std::is_floating_point_v<T>) v = v == T(0.375) ? T(0.25) : T(0.375);
        else v = v == T(2) ? T(3) : T(2);
      },
      option.field);
}

bool SameField(const TrainOption& option, const TrainConfig& a, const TrainConfig& b) {
  return std::visit([&](auto field) { return OptionValue(field, a) == OptionValue(field, b); }, option.field);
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
  EXPECT_EQ(keys.size(), 23u);  // config.json's keys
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
              expect_refused(std::numeric_limits<T>::quiet_NaN());
              expect_refused(std::numeric_limits<T>::infinity());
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
    if (o.form != OptionForm::kSizes && o.form != OptionForm::kWord && o.form != OptionForm::kAlgorithm) continue;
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

}  // namespace
}  // namespace bpql::deep
