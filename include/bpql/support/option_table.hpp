// The settings of a command as one table: a row per setting, with its name on the command line
// (and, with "_" for "-", in Python), its key in the command's JSON record, the field it fills,
// how it is spelled, its help text and its range. Every command of the toolkit (verify, learn,
// sweep, train, eval, plot) declares its options as such a table; the CLI registers them by
// iterating it (src/cli/option_rows.hpp), the Python package reads its keywords, defaults and
// ranges from the same rows (bpql._bpql._options), and the checks below are the only ones a
// single setting gets, with the same message in both doors. docs/train-config.md says how to
// add a setting.
//
// A row's default is its field's value in a freshly made configuration (or the value the
// command put there before registering the table, for commands that share a table with other
// defaults). Everything here is a function template over the configuration type; the
// non-template parts are in src/exact/support/option_table.cpp.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include "bpql/support/file_io.hpp"
#include "bpql/support/parallel.hpp"
#include "bpql/support/status.hpp"

namespace bpql {

/// How a setting is spelled on the command line and in a JSON record.
enum class OptionForm {
  kInteger,    // an int, long, int64 or uint64 field, as a number
  kReal,       // a float or double field, as a number
  kText,       // a string field, as given
  kSizes,      // layer sizes: "256,256" on the command line, [256, 256] in JSON
  kWord,       // one of the row's words (an int or bool field holds the word's value)
  kEnum,       // an enumeration with its own names (the row's codec: e.g. an agent's name)
  kSwitch,     // a flag without a value: given, the bool field is set to switch_value
  kByteSize,   // a size like 512M or 8G (ParseByteSize)
};

/// A word a kWord setting accepts, and the value it stands for.
struct OptionWord {
  const char* text;
  int value;
};

/// The names of a kEnum setting's values: `name` of a value, `parse` of a text (its message
/// is the option's, prefixed with "--NAME: ").
struct OptionCodec {
  std::string (*name)(int value);
  Status (*parse)(const std::string& text, int* value);
};

/// The field a row fills: a function that returns a reference to it in a configuration.
template <typename Config, typename T>
using OptionFieldOf = T& (*)(Config&);

namespace option_detail {
template <typename M>
struct MemberClass;
template <typename C, typename T>
struct MemberClass<T C::*> {
  using type = C;
};
}  // namespace option_detail

/// The accessor of a row's field reached through members of the configuration:
/// OptionMember<&Config::steps>(), OptionMember<&Config::agent, &AgentConfig::lr>().
template <auto First, auto... Rest>
constexpr auto OptionMember() {
  using Config = typename option_detail::MemberClass<decltype(First)>::type;
  return +[](Config& c) -> auto& { return ((c.*First) .* ... .* Rest); };
}

/// A kEnum field, read and written as its int value.
template <typename Config>
struct OptionEnumField {
  int (*get)(const Config&);
  void (*set)(Config&, int);
};

template <typename Config>
using OptionField =
    std::variant<OptionFieldOf<Config, int>, OptionFieldOf<Config, long>, OptionFieldOf<Config, long long>,
                 OptionFieldOf<Config, std::uint64_t>, OptionFieldOf<Config, float>, OptionFieldOf<Config, double>,
                 OptionFieldOf<Config, bool>, OptionFieldOf<Config, std::string>,
                 OptionFieldOf<Config, std::vector<int>>, OptionEnumField<Config>>;

/// Which doors a setting has: both (the command line and Python's keywords), or the command
/// line alone (its outputs, its report, its help: Python returns objects instead).
enum class OptionDoors { kBoth, kCommandLine };

/// One setting of a command.
template <typename Config>
struct OptionRow {
  const char* name;            // the option without "--"; the messages name it so
  const char* key = nullptr;   // the JSON record's key; nullptr: not recorded
  OptionForm form = OptionForm::kInteger;
  OptionField<Config> field;
  const char* help = "";
  /// Range of a kInteger or kReal value: [low, high], or (low, high] when low_open; a real
  /// must also be finite. The message says the range: "is not >= 0", "is not positive",
  /// "is not a finite positive number", "is not a finite number >= 0", "is not in [0, 1]".
  double low = -std::numeric_limits<double>::infinity();
  double high = std::numeric_limits<double>::infinity();
  bool low_open = false;
  int min_layers = 0;                   // kSizes: at least this many layer sizes
  std::span<const OptionWord> words{};  // kWord: the accepted words, in the order messages list them
  const OptionCodec* codec = nullptr;   // kEnum: its names
  bool switch_value = true;             // kSwitch: the value a given switch stores
  bool show_default = true;             // the command line's help shows the default
  const char* value_name = nullptr;     // the help's name of the value (nullptr: "arg")
  bool optional_in_json = false;        // the JSON record may lack it (older files): the default
  bool fixed_on_resume = true;          // recorded settings: a resumed run refuses a different value
  /// kReal: a NaN field stands for this word ("lr": the value of --lr; "auto": the agent's
  /// default), which the command line accepts and the help shows as the default.
  const char* nan_word = nullptr;
  /// kReal with a nan_word: the JSON record stores a NaN field as the value of the row named
  /// so (the learning rates store --lr's value); without it, as the nan_word itself.
  const char* nan_follows = nullptr;
  /// kText: turns the given text into the setting's canonical spelling, or refuses it; the
  /// message is the option's.
  Status (*canonical)(std::string* text) = nullptr;
  bool canonical_in_json = true;  // the JSON record's value goes through `canonical` too
  /// Set to true when the setting is given (by ApplyOptionRows or Python), for settings whose
  /// absence means something other than their default (--aux-delay, --discount).
  OptionFieldOf<Config, bool> given = nullptr;
  OptionDoors doors = OptionDoors::kBoth;
};

/// A name that RL users know for a setting whose name here differs (Stable-Baselines3,
/// CleanRL): accepted as well, and refused given with the setting it stands for. An alias
/// sets every row of `options`; with `complement` it sets the row to 1 - the value (--tau
/// 0.005 is --polyak 0.995).
struct OptionAlias {
  const char* name;
  const char* options[2];  // the rows it sets (the second may be nullptr)
  bool complement = false;
  const char* help = "";
};

/// A kWord value that stands for "as many threads as suit this process": ParseOptionText
/// turns it into min(2, AutoParallelThreads()).
inline constexpr int kAutoThreadsWord = -1;

/// Parses sizes like "8G", "512M", "1.5K", "1000000" (bytes; K, M, G are powers of 1024, either
/// case). InvalidArgument naming `option` for an empty text, a malformed, non-positive or
/// non-finite number, or a size a 64-bit byte count cannot hold.
[[nodiscard]] Status ParseByteSize(const std::string& text, const std::string& option, std::uint64_t* bytes);

namespace option_detail {

/// "a or b", "a, b or c".
std::string WordList(std::span<const OptionWord> words);
/// "256,256" into sizes, each a positive int; false for anything else.
bool ParseSizes(const std::string& text, std::vector<int>* sizes);
/// The range a message states: "positive", ">= 0", "a finite positive number", "in [0, 1]".
std::string RangeText(double low, double high, bool low_open, bool real);
/// A float as a JSON record keeps it: the shortest decimal that reads back as the same float.
double RecordedReal(float f);
/// An integer field's text ("12", "-3", "1e6", "2.5e5": whole values only) into [low, high];
/// `name` is the option as given. InvalidArgument "--NAME: 'x' is not a whole number" or
/// "--NAME: x is not an integer in [low, high]".
Status ParseWholeNumber(const char* name, const std::string& text, std::int64_t low, std::uint64_t high, bool is_signed,
                        bool* negative, std::uint64_t* magnitude);
/// A real's text as strtod (double) or strtof (float) reads it, "inf" and "nan" included.
Status ParseRealNumber(const char* name, const std::string& text, bool single, double* value);

template <typename T>
constexpr bool kIsNumber = std::is_arithmetic_v<T> && !std::is_same_v<T, bool>;

template <typename Int>
Status ParseInteger(const char* name, const std::string& text, Int* out) {
  bool negative = false;
  std::uint64_t magnitude = 0;
  BPQL_RETURN_IF_ERROR(ParseWholeNumber(name, text, static_cast<std::int64_t>(std::numeric_limits<Int>::min()),
                                        static_cast<std::uint64_t>(std::numeric_limits<Int>::max()),
                                        std::is_signed_v<Int>, &negative, &magnitude));
  if (negative && magnitude > 0) {
    // -(magnitude - 1) - 1 stays inside Int for its minimum too.
    if constexpr (std::is_signed_v<Int>) *out = static_cast<Int>(-static_cast<Int>(magnitude - 1) - 1);
  } else {
    *out = static_cast<Int>(magnitude);
  }
  return Status::Ok();
}

template <typename Real>
Status ParseReal(const char* name, const std::string& text, Real* out) {
  double v = 0;
  BPQL_RETURN_IF_ERROR(ParseRealNumber(name, text, std::is_same_v<Real, float>, &v));
  *out = static_cast<Real>(v);
  return Status::Ok();
}

/// Typed reads of JSON values: each value is checked for its JSON type and for fitting the C++
/// type before it is converted (nlohmann's own conversions would wrap 3000000000 into an int
/// or turn 1e300 into a float's inf).
class JsonValue {
 public:
  JsonValue(const nlohmann::json& v, const char* key, const std::string& source) : v_(v), key_(key), source_(source) {}

  template <typename Int>
  Status Integer(Int* out) const {
    const bool fits = v_.is_number_unsigned()
                          ? v_.get<std::uint64_t>() <= static_cast<std::uint64_t>(std::numeric_limits<Int>::max())
                      : v_.is_number_integer()
                          ? v_.get<std::int64_t>() >= static_cast<std::int64_t>(std::numeric_limits<Int>::min()) &&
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

  Status Text(std::string* out) const;
  Status Sizes(std::vector<int>* out) const;
  Status Bad(const std::string& what) const;

 private:
  const nlohmann::json& v_;
  const char* key_;
  const std::string& source_;
};

template <typename Config, typename T>
const T& Value(OptionFieldOf<Config, T> field, const Config& config) {
  return field(const_cast<Config&>(config));  // the accessors never write
}

}  // namespace option_detail

/// The row named `name` (as on the command line) in `rows`, or nullptr.
template <typename Config>
const OptionRow<Config>* FindOption(std::span<const OptionRow<Config>> rows, const std::string& name) {
  for (const OptionRow<Config>& o : rows)
    if (name == o.name) return &o;
  return nullptr;
}

/// The value of `o` in `c` as the command line writes it ("256,256", "noop", "0.0003", "1");
/// a kSwitch row gives "true" or "false".
template <typename Config>
std::string OptionText(const OptionRow<Config>& o, const Config& c) {
  return std::visit(
      [&](auto field) -> std::string {
        if constexpr (std::is_same_v<decltype(field), OptionEnumField<Config>>) {
          return o.codec->name(field.get(c));
        } else {
          const auto& v = option_detail::Value(field, c);
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, std::string>) {
            return v;
          } else if constexpr (std::is_same_v<T, std::vector<int>>) {
            return fmt::format("{}", fmt::join(v, ","));
          } else {
            if (o.form == OptionForm::kWord)
              for (const OptionWord& w : o.words)
                if (w.value == static_cast<int>(v)) return w.text;
            if constexpr (std::is_floating_point_v<T>)
              if (std::isnan(v) && o.nan_word != nullptr) return o.nan_word;
            if constexpr (std::is_same_v<T, bool>) return v ? "true" : "false";
            else return fmt::format("{}", v);
          }
        }
      },
      o.field);
}

/// Checks `c`'s field of `o` against the row's range, e.g. "--lr: inf is not a finite positive
/// number", "--hidden: at least one hidden layer is needed", "--model-hidden: layer size 0 is
/// not positive"; InvalidArgument naming the option.
template <typename Config>
[[nodiscard]] Status CheckOptionRange(const OptionRow<Config>& o, const Config& c) {
  return std::visit(
      [&](auto field) -> Status {
        if constexpr (std::is_same_v<decltype(field), OptionEnumField<Config>>) {
          return Status::Ok();
        } else {
          const auto& v = option_detail::Value(field, c);
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, std::vector<int>>) {
            if (static_cast<int>(v.size()) < o.min_layers)
              return Status::InvalidArgument(fmt::format("--{}: at least {} hidden layer{} needed", o.name,
                                                         o.min_layers == 1 ? "one" : std::to_string(o.min_layers),
                                                         o.min_layers == 1 ? " is" : "s are"));
            for (int h : v)
              if (h <= 0) return Status::InvalidArgument(fmt::format("--{}: layer size {} is not positive", o.name, h));
            return Status::Ok();
          } else if constexpr (option_detail::kIsNumber<T>) {
            constexpr bool real = std::is_floating_point_v<T>;
            constexpr double kInf = std::numeric_limits<double>::infinity();
            if constexpr (real)
              if (std::isnan(v) && o.nan_word != nullptr) return Status::Ok();  // the word's value
            if (o.low == -kInf && o.high == kInf && (!real || std::isfinite(static_cast<double>(v)))) return Status::Ok();
            // The negated comparisons refuse NaN.
            const double x = static_cast<double>(v);
            const bool inside = (o.low_open ? x > o.low : x >= o.low) && x <= o.high && (!real || std::isfinite(x));
            if (inside) return Status::Ok();
            // The value as its own type prints it (a float 1.01, not 1.0099999904632568).
            return Status::InvalidArgument(
                fmt::format("--{}: {} is not {}", o.name, v, option_detail::RangeText(o.low, o.high, o.low_open, real)));
          } else {
            return Status::Ok();
          }
        }
      },
      o.field);
}

/// Every row's CheckOptionRange, in the table's order: the first failure.
template <typename Config>
[[nodiscard]] Status CheckOptionRanges(std::span<const OptionRow<Config>> rows, const Config& c) {
  for (const OptionRow<Config>& o : rows) BPQL_RETURN_IF_ERROR(CheckOptionRange(o, c));
  return Status::Ok();
}

/// Sets `o`'s field of `c` from its text, with `name` (the row's name, or an alias) in the
/// messages: "--hidden '64,x' is not a list of positive sizes", "--start-actions must be noop
/// or random, not 'x'", "--steps: '1.5' is not a whole number". An integer may be written with
/// an exponent when its value is whole (1e6, 2.5e5) and must fit its field ("--seed: -1 is not
/// an integer in [0, ...]"); a real is read as its field's type reads it (strtof for a float),
/// "inf" and "nan" included (the range check refuses them); a kText row with `canonical` is
/// turned into its canonical spelling; a kSwitch row takes "true" or "false". Marks the row
/// given. Ranges are CheckOptionRange's business. InvalidArgument otherwise.
template <typename Config>
[[nodiscard]] Status ParseOptionTextAs(const OptionRow<Config>& o, const char* name, const std::string& text, Config* c) {
  Status s = std::visit(
      [&](auto field) -> Status {
        if constexpr (std::is_same_v<decltype(field), OptionEnumField<Config>>) {
          int value = 0;
          if (Status p = o.codec->parse(text, &value); !p.ok())
            return Status::InvalidArgument(fmt::format("--{}: {}", o.name, PrintableText(p.message())));
          field.set(*c, value);
          return Status::Ok();
        } else {
          auto& v = field(*c);
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, std::vector<int>>) {
            if (!option_detail::ParseSizes(text, &v))
              return Status::InvalidArgument(
                  fmt::format("--{} '{}' is not a list of positive sizes", o.name, PrintableText(text)));
            return Status::Ok();
          } else if constexpr (std::is_same_v<T, std::string>) {
            std::string given = text;
            if (o.canonical != nullptr)
              if (Status k = o.canonical(&given); !k.ok())
                return Status::InvalidArgument(fmt::format("--{}: {}", name, PrintableText(k.message())));
            v = given;
            return Status::Ok();
          } else if constexpr (std::is_same_v<T, bool>) {
            if (o.form == OptionForm::kSwitch) {
              if (text != "true" && text != "false")
                return Status::InvalidArgument(fmt::format("--{}: '{}' is not true or false", name, PrintableText(text)));
              v = (text == "true") == o.switch_value;
              return Status::Ok();
            }
          } else if constexpr (std::is_same_v<T, std::uint64_t>) {
            if (o.form == OptionForm::kByteSize) return ParseByteSize(text, std::string("--") + name, &v);
          }
          if constexpr (option_detail::kIsNumber<T>) {
            if (o.form != OptionForm::kWord) {
              if constexpr (std::is_floating_point_v<T>) {
                if (o.nan_word != nullptr && text == o.nan_word) {
                  v = std::numeric_limits<T>::quiet_NaN();
                  return Status::Ok();
                }
                BPQL_RETURN_IF_ERROR(option_detail::ParseReal(name, text, &v));
                // NaN is the word's value: "nan" itself is not a value of the setting.
                if (o.nan_word != nullptr && std::isnan(v))
                  return Status::InvalidArgument(fmt::format("--{}: {} is not {} (or {})", name, PrintableText(text),
                                                             option_detail::RangeText(o.low, o.high, o.low_open, true),
                                                             o.nan_word));
                return Status::Ok();
              } else {
                return option_detail::ParseInteger(name, text, &v);
              }
            }
          }
          for (const OptionWord& w : o.words)
            if (text == w.text) {
              if constexpr (std::is_arithmetic_v<T>)
                v = static_cast<T>(w.value == kAutoThreadsWord ? std::min(2, AutoParallelThreads()) : w.value);
              return Status::Ok();
            }
          return Status::InvalidArgument(
              fmt::format("--{} must be {}, not '{}'", o.name, option_detail::WordList(o.words), PrintableText(text)));
        }
      },
      o.field);
  if (s.ok() && o.given != nullptr) o.given(*c) = true;
  return s;
}

/// ParseOptionTextAs under the row's own name.
template <typename Config>
[[nodiscard]] Status ParseOptionText(const OptionRow<Config>& o, const std::string& text, Config* c) {
  return ParseOptionTextAs(o, o.name, text, c);
}

/// Sets the rows `alias` stands for from its text, with its name in the messages
/// ("--total-timesteps: '1.5' is not a whole number"); a complement alias stores 1 - the value
/// ("--tau: 2 is not in [0, 1]", and above 0.5 refused as the likely mix-up it is).
template <typename Config>
[[nodiscard]] Status ParseAliasText(std::span<const OptionRow<Config>> rows, const OptionAlias& alias,
                                    const std::string& text, Config* c) {
  for (const char* name : alias.options) {
    if (name == nullptr) continue;
    const OptionRow<Config>* o = FindOption(rows, name);
    if (o == nullptr) return Status::InvalidArgument(fmt::format("--{}: no setting --{}", alias.name, name));
    if (!alias.complement) {
      BPQL_RETURN_IF_ERROR(ParseOptionTextAs(*o, alias.name, text, c));
      continue;
    }
    // 1 - the value, computed in double from the text, then stored as the field's type.
    double x = 0;
    BPQL_RETURN_IF_ERROR(option_detail::ParseReal(alias.name, text, &x));
    if (!(x >= 0 && x <= 1))
      return Status::InvalidArgument(fmt::format("--{}: {} is not in [0, 1]", alias.name, PrintableText(text)));
    // Refused here, in the words the user typed: the row's own check would speak of the row.
    if (1.0 - x < 0.5)
      return Status::InvalidArgument(fmt::format(
          "--{}: {} is above 0.5: it is the share of the online network mixed into the target per update "
          "(1 - --{}; Stable-Baselines3's and CleanRL's default is 0.005)",
          alias.name, PrintableText(text), name));
    std::visit(
        [&](auto field) {
          if constexpr (!std::is_same_v<decltype(field), OptionEnumField<Config>>) {
            auto& v = field(*c);
            using T = std::decay_t<decltype(v)>;
            if constexpr (std::is_floating_point_v<T>) v = static_cast<T>(1.0 - x);
          }
        },
        o->field);
  }
  return Status::Ok();
}

/// Writes `o`'s field of `c` into `doc` under the row's key; a NaN field of a row that follows
/// another (`nan_follows`) is written as that row's value from `rows`. Precondition: a key.
template <typename Config>
void WriteOptionJson(std::span<const OptionRow<Config>> rows, const OptionRow<Config>& o, const Config& c,
                     nlohmann::json* doc) {
  nlohmann::json& j = (*doc)[o.key];
  std::visit(
      [&](auto field) {
        if constexpr (std::is_same_v<decltype(field), OptionEnumField<Config>>) {
          j = o.codec->name(field.get(c));
        } else {
          const auto& v = option_detail::Value(field, c);
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, float>) {
            float f = v;
            if (std::isnan(f) && o.nan_word != nullptr) {
              const OptionRow<Config>* follows = o.nan_follows != nullptr ? FindOption(rows, o.nan_follows) : nullptr;
              const auto* followed =
                  follows != nullptr ? std::get_if<OptionFieldOf<Config, float>>(&follows->field) : nullptr;
              if (followed == nullptr) {
                j = o.nan_word;
                return;
              }
              f = option_detail::Value(*followed, c);
            }
            j = option_detail::RecordedReal(f);
          } else if (o.form == OptionForm::kWord) {
            j = OptionText(o, c);
          } else {
            j = v;
          }
        }
      },
      o.field);
}

/// Reads `o`'s key from the JSON object `doc` (`source` names it in messages) into `c`,
/// checking its JSON type and that it fits the C++ type, e.g. "SOURCE: key 'batch_size': 2.5
/// is not an integer in [...]", "SOURCE: key 'lr' is missing" (unless optional_in_json: then
/// the default, a fresh Config's). Ranges are CheckOptionRange's business. Precondition: the
/// row has a key. InvalidArgument otherwise.
template <typename Config>
[[nodiscard]] Status ReadOptionJson(const OptionRow<Config>& o, const nlohmann::json& doc, const std::string& source,
                                    Config* c) {
  const auto it = doc.find(o.key);
  if (it == doc.end()) {
    if (!o.optional_in_json) return Status::InvalidArgument(fmt::format("{}: key '{}' is missing", source, o.key));
    const Config defaults;
    std::visit(
        [&](auto field) {
          if constexpr (std::is_same_v<decltype(field), OptionEnumField<Config>>) field.set(*c, field.get(defaults));
          else field(*c) = option_detail::Value(field, defaults);
        },
        o.field);
    return Status::Ok();
  }
  const option_detail::JsonValue value(*it, o.key, source);
  return std::visit(
      [&](auto field) -> Status {
        if constexpr (std::is_same_v<decltype(field), OptionEnumField<Config>>) {
          std::string name;
          BPQL_RETURN_IF_ERROR(value.Text(&name));
          int v = 0;
          if (Status a = o.codec->parse(name, &v); !a.ok()) return value.Bad(a.message());
          field.set(*c, v);
          return Status::Ok();
        } else {
          auto& v = field(*c);
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, std::string>) {
            BPQL_RETURN_IF_ERROR(value.Text(&v));
            if (o.canonical != nullptr && o.canonical_in_json)
              if (Status s = o.canonical(&v); !s.ok()) return value.Bad(s.message());
            return Status::Ok();
          } else if constexpr (std::is_same_v<T, std::vector<int>>) {
            return value.Sizes(&v);
          } else {
            if (o.form == OptionForm::kWord) {
              std::string word;
              BPQL_RETURN_IF_ERROR(value.Text(&word));
              for (const OptionWord& w : o.words)
                if (word == w.text) {
                  if constexpr (std::is_arithmetic_v<T>) v = static_cast<T>(w.value);
                  return Status::Ok();
                }
              return value.Bad(fmt::format("'{}' is not {}", word, option_detail::WordList(o.words)));
            }
            if constexpr (std::is_floating_point_v<T>) {
              if (o.nan_word != nullptr && it->is_string() && it->template get<std::string>() == o.nan_word) {
                v = std::numeric_limits<T>::quiet_NaN();
                return Status::Ok();
              }
              return value.Number(&v);
            } else if constexpr (option_detail::kIsNumber<T>) {
              return value.Integer(&v);
            } else {
              return value.Bad("is not stored in a JSON record");
            }
          }
        }
      },
      o.field);
}

/// What kind of value a row holds, as the Python door names it: "integer", "real", "text",
/// "sizes", "word", "enum", "switch", "bytes".
const char* OptionFormName(OptionForm form);

}  // namespace bpql
