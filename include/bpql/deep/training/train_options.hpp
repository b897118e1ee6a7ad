// The settings of a training run as one table: a row per setting, with its name on the
// command line and in config.json, the TrainConfig field it fills, how it is spelled, its
// help text and its range. `bpql train` registers its options by iterating the table,
// config.json is written and read by iterating it (run_files.hpp), and ValidateTrainConfig
// checks each field against its row before the checks that involve several fields.
// docs/train-config.md says how to add a setting.
#pragma once

#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "bpql/deep/training/train_config.hpp"
#include "bpql/support/status.hpp"

namespace bpql::deep {

/// How a setting is spelled on the command line and in config.json.
enum class OptionForm {
  kInteger,    // an int, long or uint64 field, as a number
  kReal,       // a float or double field, as a number
  kText,       // a string field, as given
  kSizes,      // layer sizes: "256,256" on the command line, [256, 256] in config.json
  kWord,       // one of the row's words (an int or bool field holds the word's value)
  kAlgorithm,  // an agent's name (ParseAlgorithm, AlgorithmName)
  kSwitch,     // a flag without a value: given, the bool field is set to switch_value
  kByteSize,   // a size like 512M or 8G (command line only; parsed by the CLI)
};

/// A word a kWord setting accepts, and the value it stands for.
struct OptionWord {
  const char* text;
  int value;
};

/// The field a row fills: a function that returns a reference to it in a TrainConfig.
template <typename T>
using OptionFieldOf = T& (*)(TrainConfig&);
using OptionField =
    std::variant<OptionFieldOf<int>, OptionFieldOf<long>, OptionFieldOf<std::uint64_t>, OptionFieldOf<float>,
                 OptionFieldOf<double>, OptionFieldOf<bool>, OptionFieldOf<std::string>, OptionFieldOf<std::vector<int>>,
                 OptionFieldOf<Algorithm>>;

/// One setting. The default is the TrainConfig field's initial value (trainer.hpp).
struct TrainOption {
  const char* name;            // the option without "--"; the settings' messages name it so
  const char* key = nullptr;   // config.json key; nullptr: not a setting config.json stores
  OptionForm form = OptionForm::kInteger;
  OptionField field;
  const char* help = "";
  /// Range of a kInteger or kReal value: [low, high], or (low, high] when low_open; a real
  /// must also be finite. The message says the range: "is not >= 0", "is not positive",
  /// "is not a finite positive number", "is not a finite number >= 0", "is not in [0, 1]".
  double low = -std::numeric_limits<double>::infinity();
  double high = std::numeric_limits<double>::infinity();
  bool low_open = false;
  int min_layers = 0;                   // kSizes: at least this many layer sizes
  std::span<const OptionWord> words{};  // kWord: the accepted words, in the order messages list them
  bool switch_value = true;             // kSwitch: the value a given switch stores
  bool show_default = true;             // the command line's help shows the default
  const char* value_name = nullptr;     // the help's name of the value (nullptr: "arg")
  bool optional_in_json = false;        // config.json may lack it (older files): the default
  bool fixed_on_resume = true;          // stored settings: --resume refuses a different value
  /// kReal: a NaN field stands for this word ("lr": the value of --lr; "auto": the agent's
  /// default), which the command line accepts and the help shows as the default.
  const char* nan_word = nullptr;
  /// kReal with a nan_word: config.json stores a NaN field as the value of the row named so
  /// (the learning rates store --lr's value: config.json always holds the numbers the run
  /// used); without it, as the nan_word itself.
  const char* nan_follows = nullptr;
  /// kText: turns the given text into the setting's canonical spelling (the environment's
  /// Gymnasium ids and any case; the model file's absolute path), or refuses it; the
  /// message is the option's.
  Status (*canonical)(std::string* text) = nullptr;
  bool canonical_in_json = true;  // config.json's value goes through `canonical` too
};

/// A name that RL users know for a setting whose name here differs (Stable-Baselines3,
/// CleanRL): `bpql train` accepts it as well, and refuses it given with the setting it
/// stands for. An alias sets every row of `options`; with `complement` it sets the row to
/// 1 - the value (--tau 0.005 is --polyak 0.995).
struct TrainAlias {
  const char* name;
  const char* options[2];  // the rows it sets (the second may be nullptr)
  bool complement = false;
  const char* help = "";
};

/// The aliases, in the order of `bpql train --help`.
std::span<const TrainAlias> TrainAliases();

/// The table, in the order of `bpql train --help`.
std::span<const TrainOption> TrainOptions();

/// The row named `name` (as on the command line), or nullptr.
const TrainOption* FindTrainOption(const std::string& name);

/// Reads a row's field of a const configuration (the accessors never write).
template <typename T>
const T& OptionValue(OptionFieldOf<T> field, const TrainConfig& config) {
  return field(const_cast<TrainConfig&>(config));
}

/// The value of `option` in `config` as the command line writes it ("256,256", "noop",
/// "0.0003", "1"); a kSwitch row gives "true" or "false".
std::string OptionText(const TrainOption& option, const TrainConfig& config);

/// Checks `config`'s field of `option` against the row's range, e.g. "--lr: inf is not a
/// finite positive number", "--hidden: at least one hidden layer is needed",
/// "--model-hidden: layer size 0 is not positive"; InvalidArgument naming the option.
[[nodiscard]] Status CheckOptionRange(const TrainOption& option, const TrainConfig& config);

/// Writes `option`'s field of `config` into `doc` under the row's key. Precondition: the
/// row has a key.
void WriteOptionJson(const TrainOption& option, const TrainConfig& config, nlohmann::json* doc);

/// Reads `option`'s key from the config.json object `doc` (`source` names it in messages)
/// into `config`, checking its JSON type and that it fits the C++ type (nlohmann's own
/// conversions would wrap 3000000000 into an int or turn 1e300 into a float's inf), e.g.
/// "SOURCE: key 'batch_size': 2.5 is not an integer in [...]", "SOURCE: key 'lr' is
/// missing" (unless optional_in_json: then the default). Ranges are CheckOptionRange's
/// business. Precondition: the row has a key. InvalidArgument otherwise.
[[nodiscard]] Status ReadOptionJson(const TrainOption& option, const nlohmann::json& doc, const std::string& source,
                                    TrainConfig* config);

/// Sets `option`'s field of `config` from its command-line text, with the command line's
/// messages: "--hidden '64,x' is not a list of positive sizes", "--start-actions must be
/// noop or random, not 'x'", "--algo: unknown algorithm ...", "--steps: '1.5' is not a
/// whole number". An integer may be written with an exponent when its value is whole (1e6,
/// 1E5, 2.5e5) and must fit its field ("--seed: -1 is not an integer in [0, ...]"); a real
/// is read as its field's type reads it (strtof for a float), "inf" and "nan" included (the
/// range check refuses them); a kText row with `canonical` is turned into its canonical
/// spelling. Ranges are CheckOptionRange's business. InvalidArgument otherwise.
[[nodiscard]] Status ParseOptionText(const TrainOption& option, const std::string& text, TrainConfig* config);

/// Sets the rows `alias` stands for from its command-line text, with its name in the
/// messages ("--total-timesteps: '1.5' is not a whole number"); a complement alias stores
/// 1 - the value ("--tau: 2 is not in [0, 1]"). InvalidArgument otherwise.
[[nodiscard]] Status ParseAliasText(const TrainAlias& alias, const std::string& text, TrainConfig* config);

/// A kWord value that stands for "as many threads as suit this process": ParseOptionText
/// turns it into min(2, AutoParallelThreads()).
inline constexpr int kAutoThreadsWord = -1;

}  // namespace bpql::deep
