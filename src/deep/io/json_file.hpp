// Private (bpql_deep): reading a run folder's JSON files (config.json, run_info.json,
// seeds.json, resume/state.json) the same way: a regular file of bounded size, parsed whole.
#pragma once

#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "bpql/support/status.hpp"

namespace bpql::deep {

/// Reads `path` with ReadRegularFile and parses it as one JSON document into *doc.
/// A file that does not read is InvalidArgument with ReadRegularFile's message, followed by
/// `unreadable_hint` when one is given (" (not a run folder?)"); one that does not parse is
/// InvalidArgument "PATH: malformed JSON: PARSER'S MESSAGE", on one line with the path and
/// the parser's message passed through PrintableText. *doc is untouched on failure.
[[nodiscard]] Status ReadJsonFile(const std::string& path, nlohmann::json* doc, std::string_view unreadable_hint = {});

}  // namespace bpql::deep
