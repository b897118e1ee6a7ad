#include "bpql/support/json_stream.hpp"

#include <cmath>
#include <iterator>

namespace bpql {

void AppendJsonNumber(double v, fmt::memory_buffer* out) {
  if (!std::isfinite(v)) {
    out->append(std::string_view("null"));
    return;
  }
  const std::size_t start = out->size();
  fmt::format_to(std::back_inserter(*out), "{}", v);
  // fmt writes 1.0 as "1"; keep the float form, as nlohmann-json and Python's json do.
  for (std::size_t i = start; i < out->size(); ++i) {
    const char c = (*out)[i];
    if (c == '.' || c == 'e') return;
  }
  out->append(std::string_view(".0"));
}

void WriteJsonNumbers(std::ostream& out, const Eigen::Ref<const Eigen::VectorXd>& values) {
  fmt::memory_buffer buf;
  buf.push_back('[');
  for (Eigen::Index i = 0; i < values.size(); ++i) {
    if (i > 0) buf.push_back(',');
    AppendJsonNumber(values[i], &buf);
    if (buf.size() > (1 << 16)) {
      out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
      buf.clear();
    }
  }
  buf.push_back(']');
  out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
}

void WriteJsonObject(std::ostream& out, const nlohmann::json& head, const std::vector<JsonMemberWriter>& tail) {
  // dump(1) of a non-empty object ends in "\n}": reopen it and add the streamed members.
  bool first = head.empty();
  if (first) {
    out << '{';
  } else {
    std::string text = head.dump(1);
    text.resize(text.size() - 2);
    out << text;
  }
  for (const auto& [key, write] : tail) {
    out << (first ? "\n " : ",\n ") << nlohmann::json(key).dump() << ": ";
    first = false;
    write(out);
  }
  out << "\n}\n";
}

}  // namespace bpql
