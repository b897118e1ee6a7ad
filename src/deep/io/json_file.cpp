#include "io/json_file.hpp"

#include <fmt/format.h>

#include "bpql/support/file_io.hpp"

namespace bpql::deep {

Status ReadJsonFile(const std::string& path, nlohmann::json* doc, std::string_view unreadable_hint) {
  std::string text;
  const Status read = ReadRegularFile(path, &text);
  if (!read.ok()) return Status::InvalidArgument(fmt::format("{}{}", read.message(), unreadable_hint));
  try {
    *doc = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    // The parser quotes the bytes it last read: printable, so the message stays one line.
    return Status::InvalidArgument(fmt::format("{}: malformed JSON: {}", PrintableText(path), PrintableText(e.what())));
  }
  return Status::Ok();
}

}  // namespace bpql::deep
