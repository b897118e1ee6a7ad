#include "bpql/support/option_table.hpp"

#include <cctype>
#include <cerrno>
#include <charconv>
#include <cstdlib>
#include <sstream>

namespace bpql {

Status ParseByteSize(const std::string& text, const std::string& option, std::uint64_t* bytes) {
  if (text.empty()) return Status::InvalidArgument(option + ": empty size");
  std::uint64_t scale = 1;
  std::string digits = text;
  switch (text.back()) {
    case 'K': case 'k': scale = 1ULL << 10; digits.pop_back(); break;
    case 'M': case 'm': scale = 1ULL << 20; digits.pop_back(); break;
    case 'G': case 'g': scale = 1ULL << 30; digits.pop_back(); break;
    default: break;
  }
  double value = 0;
  const char* end = digits.data() + digits.size();
  const auto [ptr, ec] = std::from_chars(digits.data(), end, value);
  // from_chars accepts "nan" and "inf"; a size must be a finite number of bytes that a
  // 64-bit count holds (the cast of anything else is undefined).
  if (digits.empty() || ec != std::errc() || ptr != end || !(value > 0) ||
      !(value * static_cast<double>(scale) < 1.8e19))
    return Status::InvalidArgument(fmt::format("{}: '{}' is not a positive size like 512M or 8G", option, PrintableText(text)));
  *bytes = static_cast<std::uint64_t>(value * static_cast<double>(scale));
  return Status::Ok();
}

const char* OptionFormName(OptionForm form) {
  switch (form) {
    case OptionForm::kInteger: return "integer";
    case OptionForm::kReal: return "real";
    case OptionForm::kText: return "text";
    case OptionForm::kSizes: return "sizes";
    case OptionForm::kWord: return "word";
    case OptionForm::kEnum: return "enum";
    case OptionForm::kSwitch: return "switch";
    case OptionForm::kByteSize: return "bytes";
  }
  return "?";
}

namespace option_detail {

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

std::string RangeText(double low, double high, bool low_open, bool real) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  if (real && low == -kInf && high == kInf) return "a finite number";
  if (high == kInf) {
    if (real)
      return low_open ? (low == 0 ? std::string("a finite positive number") : fmt::format("a finite number > {}", low))
                      : fmt::format("a finite number >= {}", low);
    if (low == 1 && !low_open) return "positive";
    return fmt::format("{} {}", low_open ? ">" : ">=", low);
  }
  return fmt::format("in {}{}, {}]", low_open ? "(" : "[", low, high);
}

double RecordedReal(float f) { return std::strtod(fmt::format("{}", f).c_str(), nullptr); }

namespace {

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

}  // namespace

Status ParseWholeNumber(const char* name, const std::string& text, std::int64_t low, std::uint64_t high, bool is_signed,
                        bool* negative, std::uint64_t* magnitude) {
  const WholeText parsed = ParseWholeText(text, negative, magnitude);
  if (parsed == WholeText::kNotNumber || parsed == WholeText::kNotWhole)
    return Status::InvalidArgument(fmt::format("--{}: '{}' is not a whole number", name, PrintableText(text)));
  bool fits = parsed == WholeText::kOk;
  if (fits && *negative) fits = *magnitude == 0 || (is_signed && *magnitude - 1 <= high);
  else if (fits) fits = *magnitude <= high;
  if (!fits)
    return Status::InvalidArgument(fmt::format("--{}: {} is not an integer in [{}, {}]", name, PrintableText(text), low, high));
  return Status::Ok();
}

Status ParseRealNumber(const char* name, const std::string& text, bool single, double* value) {
  const char* begin = text.c_str();
  char* end = nullptr;
  errno = 0;
  *value = single ? static_cast<double>(std::strtof(begin, &end)) : std::strtod(begin, &end);
  const bool blank = text.empty() || std::isspace(static_cast<unsigned char>(text[0]));
  if (blank || end != begin + text.size())
    return Status::InvalidArgument(fmt::format("--{}: '{}' is not a number", name, PrintableText(text)));
  return Status::Ok();  // out of range: +-inf or a denormal, which the range check refuses or accepts
}

Status JsonValue::Text(std::string* out) const {
  if (!v_.is_string()) return Bad(v_.dump() + " is not a string");
  *out = v_.get<std::string>();
  return Status::Ok();
}

Status JsonValue::Sizes(std::vector<int>* out) const {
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

Status JsonValue::Bad(const std::string& what) const {
  return Status::InvalidArgument(fmt::format("{}: key '{}': {}", source_, key_, PrintableText(what)));
}

}  // namespace option_detail

}  // namespace bpql
