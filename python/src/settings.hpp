// The Python door's side of the options tables (bpql/support/option_table.hpp): keyword
// arguments go through the rows' own parsers, as the command line's texts do, so that a
// setting has one name ("_" for "-"), default, range and message in both doors; and the rows
// themselves, for the package's signatures and the test that compares both doors.
#pragma once

#include <pybind11/pybind11.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <span>
#include <string>

#include <fmt/format.h>

#include "bpql/support/option_table.hpp"
#include "errors.hpp"

namespace bpql::python {

namespace py = pybind11;

/// A Python integer or an integral float (1e6) as an integer of type T, or TypeError/ValueError.
template <typename T>
T IntegerSetting(const std::string& key, const py::handle& value) {
  if (py::isinstance<py::bool_>(value)) throw py::type_error(fmt::format("{}: expected an integer, got a bool", key));
  long double v = 0;
  if (py::isinstance<py::int_>(value)) {
    try {
      v = static_cast<long double>(value.cast<long long>());
    } catch (py::cast_error&) {
      throw py::value_error(fmt::format("{}: {} does not fit", key, py::str(value).cast<std::string>()));
    }
  } else if (py::isinstance<py::float_>(value)) {
    const double d = value.cast<double>();
    if (!(std::isfinite(d) && d == std::floor(d))) throw py::value_error(fmt::format("{}: {} is not an integer", key, d));
    v = d;
  } else {
    throw py::type_error(
        fmt::format("{}: expected an integer, got {}", key, py::str(value.get_type()).cast<std::string>()));
  }
  if (v < static_cast<long double>(std::numeric_limits<T>::lowest()) ||
      v > static_cast<long double>(std::numeric_limits<T>::max()))
    throw py::value_error(fmt::format("{}: {} is out of range", key, py::str(value).cast<std::string>()));
  return static_cast<T>(v);
}

/// A Python number as the command line's text: an int as its digits, a float as its shortest
/// round-trip decimal (repr), so that the options table reads it as the CLI reads an option.
inline std::string NumberText(const std::string& key, const py::handle& value) {
  if (py::isinstance<py::bool_>(value) || !(py::isinstance<py::int_>(value) || py::isinstance<py::float_>(value)))
    throw py::type_error(
        fmt::format("{}: expected a number, got {}", key, py::str(value.get_type()).cast<std::string>()));
  return py::repr(value).cast<std::string>();
}

/// A row's message as the Python door spells it: every "--NAME" of a row of `rows` as its
/// keyword ("--aux-delay: 3 is not in 0..2 (0 <= n <= --delay)" is "aux_delay: 3 is not in
/// 0..2 (0 <= n <= delay)"); the rest of the message is the command line's, word for word.
template <typename Config>
std::string KeywordMessage(std::span<const OptionRow<Config>> rows, std::string message);

/// A keyword's value as the command line's text for a row of `form`: numbers as NumberText,
/// layer sizes from a list or "256,256", a switch from a bool, a byte size from an integer or
/// text such as "8G", anything else from a str (an empty one is refused, as the command line
/// refuses an empty value).
inline std::string SettingText(const std::string& key, OptionForm form, const py::handle& value) {
  const bool is_bool = py::isinstance<py::bool_>(value);
  switch (form) {
    case OptionForm::kInteger:
      if (is_bool) throw py::type_error(fmt::format("{}: expected an integer, got a bool", key));
      return NumberText(key, value);
    case OptionForm::kReal:  // a number, or a row's word for its default ("auto")
      if (py::isinstance<py::str>(value)) return value.cast<std::string>();
      return NumberText(key, value);
    case OptionForm::kSizes: {
      if (py::isinstance<py::str>(value)) return value.cast<std::string>();
      std::string text;
      for (const auto& size : value) {
        if (!text.empty()) text += ',';
        text += NumberText(key, size);
      }
      return text;
    }
    case OptionForm::kSwitch:  // a bool, or anything with a truth value but text
      if (py::isinstance<py::str>(value)) throw py::type_error(fmt::format("{}: expected a bool, got str", key));
      return py::bool_(py::reinterpret_borrow<py::object>(value)) ? "true" : "false";
    case OptionForm::kByteSize:
      if (py::isinstance<py::str>(value)) break;
      return std::to_string(IntegerSetting<std::uint64_t>(key, value));
    default:
      break;
  }
  if (form != OptionForm::kText) {  // a word: its text, or a number's (threads=2)
    if (py::isinstance<py::str>(value) && value.cast<std::string>().empty())
      throw py::value_error(fmt::format("{}: the value is empty", key));
    return py::str(value).cast<std::string>();
  }
  // A count given as a number to a text setting ("auto" or a count: --threads): an integer.
  if (!is_bool && (py::isinstance<py::int_>(value) || py::isinstance<py::float_>(value)))
    return std::to_string(IntegerSetting<long long>(key, value));
  if (!py::isinstance<py::str>(value))
    throw py::type_error(fmt::format("{}: expected a string, got {}", key, py::str(value.get_type()).cast<std::string>()));
  const std::string text = value.cast<std::string>();
  if (text.empty()) throw py::value_error(fmt::format("{}: the value is empty", key));
  return text;
}

/// A row's Python keyword: its name with "_" for "-".
inline std::string KeywordOf(const char* name) {
  std::string keyword = name;
  std::replace(keyword.begin(), keyword.end(), '-', '_');
  return keyword;
}

/// The row of `rows` whose keyword is `keyword` and that Python has (kBoth), or nullptr.
template <typename Config>
const OptionRow<Config>* FindKeyword(std::span<const OptionRow<Config>> rows, const std::string& keyword) {
  for (const OptionRow<Config>& o : rows)
    if (o.doors == OptionDoors::kBoth && KeywordOf(o.name) == keyword) return &o;
  return nullptr;
}

template <typename Config>
std::string KeywordMessage(std::span<const OptionRow<Config>> rows, std::string message) {
  for (const OptionRow<Config>& o : rows) {
    const std::string option = std::string("--") + o.name;
    for (std::size_t at = message.find(option); at != std::string::npos; at = message.find(option, at)) {
      const std::size_t end = at + option.size();
      const bool whole = end == message.size() || !(std::isalnum(static_cast<unsigned char>(message[end])) || message[end] == '-');
      if (!whole) {
        at = end;
        continue;
      }
      const std::string keyword = KeywordOf(o.name);
      message.replace(at, option.size(), keyword);
      at += keyword.size();
    }
  }
  return message;
}

/// ThrowIfError with the message in the keywords' spelling (KeywordMessage).
template <typename Config>
void ThrowIfSettingError(std::span<const OptionRow<Config>> rows, const Status& status) {
  if (!status.ok()) ThrowIfError(Status(status.code(), KeywordMessage(rows, status.message())));
}

/// Sets the keywords of `keywords` (rows' keywords, see FindKeyword) from their values through
/// the rows' parsers; None leaves a default. TypeError for a keyword that is no row's (the
/// message lists them), ValueError or TypeError with the row's message otherwise.
template <typename Config>
void ApplyKeywords(std::span<const OptionRow<Config>> rows, const py::dict& keywords, const char* function,
                   Config* config) {
  for (const auto& [k, value] : keywords) {
    const std::string keyword = py::str(k).cast<std::string>();
    const OptionRow<Config>* o = FindKeyword(rows, keyword);
    if (o == nullptr) {
      std::string known;
      for (const OptionRow<Config>& row : rows)
        if (row.doors == OptionDoors::kBoth) known += (known.empty() ? "" : ", ") + KeywordOf(row.name);
      throw py::type_error(fmt::format("{}() got an unexpected keyword argument '{}' (its settings: {})", function,
                                       keyword, known));
    }
    if (value.is_none()) continue;
    ThrowIfSettingError(rows, ParseOptionText(*o, SettingText(keyword, o->form, value), config));
  }
}

/// The rows as the Python door sees them, for its signatures and tests: a list of dicts with
/// "name" (the CLI's), "keyword", "key" (the JSON record's, or None), "form"
/// (OptionFormName), "default" (OptionText of `defaults`, or None where the help shows none),
/// "low", "high", "low_open", "words", "python" (whether Python has it) and "help".
template <typename Config>
py::list OptionRowsInfo(std::span<const OptionRow<Config>> rows, const Config& defaults) {
  py::list out;
  for (const OptionRow<Config>& o : rows) {
    py::dict row;
    row["name"] = o.name;
    row["keyword"] = KeywordOf(o.name);
    row["key"] = o.key == nullptr ? py::object(py::none()) : py::object(py::str(o.key));
    row["form"] = OptionFormName(o.form);
    row["default"] = o.show_default ? py::object(py::str(OptionText(o, defaults))) : py::object(py::none());
    row["low"] = o.low;
    row["high"] = o.high;
    row["low_open"] = o.low_open;
    py::list words;
    for (const OptionWord& w : o.words) words.append(w.text);
    row["words"] = words;
    row["python"] = o.doors == OptionDoors::kBoth;
    row["help"] = o.help;
    out.append(row);
  }
  return out;
}

}  // namespace bpql::python
