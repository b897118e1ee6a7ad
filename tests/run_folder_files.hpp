// Comparing run folders byte for byte: the resume and kill tests check that an interrupted run
// ends with exactly the files of an uninterrupted one (ComparableTree: but for the times and
// command lines of run_info.json, run_summary.json and the wall-time columns, whose form is
// checked instead).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <regex>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "bpql/deep/io/event_file.hpp"

namespace bpql::testing {

/// The bytes of a file ("" if it cannot be read).
inline std::string ReadFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

/// Every file of a run folder (but its lock) by relative path, with its bytes.
inline std::map<std::string, std::string> Tree(const std::filesystem::path& dir) {
  std::map<std::string, std::string> files;
  std::error_code ec;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir, ec))
    if (e.is_regular_file() && e.path().filename() != ".lock")
      files[std::filesystem::relative(e.path(), dir).string()] = ReadFile(e.path());
  return files;
}

/// A CSV of a run folder with its wall-time columns (`columns`, by name) checked and removed:
/// every row's entries there must be finite numbers >= 0, and a column named wall_time_s must
/// not decrease; a violation is a test failure naming the file and the line. Everything else
/// is kept byte for byte.
inline std::string WithoutTimeColumns(const std::string& name, const std::string& text,
                                      const std::vector<std::string>& columns) {
  std::vector<std::string> lines;
  for (std::size_t at = 0; at < text.size();) {
    const std::size_t end = text.find('\n', at);
    lines.push_back(text.substr(at, end == std::string::npos ? std::string::npos : end - at));
    at = end == std::string::npos ? text.size() : end + 1;
  }
  auto split = [](const std::string& line) {
    std::vector<std::string> fields;
    std::size_t at = 0;
    for (std::size_t comma; (comma = line.find(',', at)) != std::string::npos; at = comma + 1)
      fields.push_back(line.substr(at, comma - at));
    fields.push_back(line.substr(at));
    return fields;
  };
  if (lines.empty()) return text;
  const std::vector<std::string> header = split(lines[0]);
  std::vector<bool> drop(header.size(), false);
  std::size_t wall = header.size();
  for (std::size_t i = 0; i < header.size(); ++i) {
    drop[i] = std::find(columns.begin(), columns.end(), header[i]) != columns.end();
    if (header[i] == "wall_time_s") wall = i;
  }
  std::string out;
  double previous_wall = 0;
  for (std::size_t n = 0; n < lines.size(); ++n) {
    const std::vector<std::string> fields = split(lines[n]);
    std::string kept;
    bool first = true;
    for (std::size_t i = 0; i < fields.size(); ++i) {
      if (i < drop.size() && drop[i]) {
        if (n == 0) continue;
        char* end = nullptr;
        const double v = std::strtod(fields[i].c_str(), &end);
        if (fields[i].empty() || *end != '\0' || !std::isfinite(v) || v < 0)
          ADD_FAILURE() << name << ": line " << n + 1 << ": " << header[i] << " '" << fields[i] << "' is not a number >= 0";
        if (i == wall && v < previous_wall)
          ADD_FAILURE() << name << ": line " << n + 1 << ": wall_time_s " << v << " is below the row before's " << previous_wall;
        if (i == wall) previous_wall = v;
        continue;
      }
      kept += (first ? "" : ",") + fields[i];
      first = false;
    }
    out += kept + (n + 1 < lines.size() || text.back() == '\n' ? "\n" : "");
  }
  return out;
}

/// Whether run_info.json has its form: format "bpql-run-info 1", at least one launch, each
/// with a kind "start" or "resume" (only the first may be a start), a command line (a list of
/// words, or null), the build's version and commit as strings, an ISO 8601 UTC start time, and
/// threads, from_step and steps as integers. A violation is a test failure naming the entry.
inline void CheckRunInfoForm(const std::string& name, const std::string& text) {
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, false);
  if (!doc.is_object() || doc.value("format", "") != "bpql-run-info 1" || !doc.contains("launches") ||
      !doc.at("launches").is_array() || doc.at("launches").empty()) {
    ADD_FAILURE() << name << ": not a run_info.json with launches: " << text;
    return;
  }
  const std::regex iso(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ)");
  std::size_t i = 0;
  for (const auto& l : doc.at("launches")) {
    const bool form = l.is_object() && l.contains("kind") && (l.at("kind") == "resume" || (i == 0 && l.at("kind") == "start")) &&
                      l.contains("command_line") && (l.at("command_line").is_null() || l.at("command_line").is_array()) &&
                      l.contains("version") && l.at("version").is_string() && l.contains("git_commit") &&
                      l.at("git_commit").is_string() && l.contains("start_time") && l.at("start_time").is_string() &&
                      std::regex_match(l.at("start_time").get<std::string>(), iso) && l.contains("threads") &&
                      l.at("threads").is_number_integer() && l.contains("from_step") && l.at("from_step").is_number_integer() &&
                      l.contains("steps") && l.at("steps").is_number_integer();
    if (!form) ADD_FAILURE() << name << ": launch " << i << " lacks its form: " << l.dump();
    ++i;
  }
}

/// Every file of a run folder as Tree() gives it, with the parts that differ from one launch
/// to the next replaced by a check of their form (docs/train-config.md, "Provenance and wall
/// time"): run_info.json (its presence stays compared), the wall-time columns of losses.csv
/// (wall_time_s, steps_per_second) and episodes.csv (wall_time_s), the TensorBoard events'
/// wall times and time/ scalars (the others compared as step, tag and value), and run_summary.json's
/// wall_time_s and steps_per_second (numbers >= 0, removed; the rest compared). What two
/// runs must share byte for byte is compared so; nothing else is left out.
inline std::map<std::string, std::string> ComparableTree(const std::filesystem::path& dir) {
  std::map<std::string, std::string> files = Tree(dir);
  for (auto& [path, text] : files) {
    const std::string name = std::filesystem::path(path).filename().string();
    const std::string where = (dir / path).string();
    if (name == "run_info.json") {
      CheckRunInfoForm(where, text);
      text = "(run_info.json: its form checked)";
    } else if (name == "losses.csv") {
      text = WithoutTimeColumns(where, text, {"wall_time_s", "steps_per_second"});
    } else if (name == "episodes.csv") {
      text = WithoutTimeColumns(where, text, {"wall_time_s"});
    } else if (name == bpql::deep::kEventFileName) {
      // The events as (step, tag, value) lines, the wall times checked to go forward; the
      // records' framing and checksums are checked by reading them.
      std::vector<bpql::deep::EventScalar> scalars;
      std::string kept;
      const bpql::Status read = bpql::deep::ReadEventFile(where, text, std::numeric_limits<long>::max(), &scalars, &kept);
      if (!read.ok()) ADD_FAILURE() << read.message();
      if (kept.size() != text.size()) ADD_FAILURE() << where << ": " << text.size() - kept.size() << " bytes after its records";
      std::string lines;
      double previous = 0;
      for (const auto& e : scalars) {
        if (!(e.wall_time >= previous)) ADD_FAILURE() << where << ": wall time " << e.wall_time << " before " << previous;
        previous = e.wall_time;
        if (e.tag.rfind("time/", 0) == 0) {  // the times and rates of this launch: their form only
          if (!(std::isfinite(e.value) && e.value >= 0)) ADD_FAILURE() << where << ": " << e.tag << " is " << e.value;
          continue;
        }
        char value[32];
        std::snprintf(value, sizeof value, "%.9g", static_cast<double>(e.value));
        lines += std::to_string(e.step) + " " + e.tag + " " + value + "\n";
      }
      text = lines;
    } else if (name == "run_summary.json") {
      nlohmann::json doc = nlohmann::json::parse(text, nullptr, false);
      for (const char* key : {"wall_time_s", "steps_per_second"}) {
        if (!doc.is_object() || !doc.contains(key) || !doc.at(key).is_number() || doc.at(key).get<double>() < 0) {
          ADD_FAILURE() << where << ": " << key << " is not a number >= 0: " << text;
          continue;
        }
        doc.erase(key);
      }
      text = doc.dump(2);
    }
  }
  return files;
}

/// Names of the files in which two trees differ (empty: byte-identical).
inline std::string Differences(const std::map<std::string, std::string>& a, const std::map<std::string, std::string>& b) {
  std::string out;
  for (const auto& [name, text] : a)
    if (!b.count(name) || b.at(name) != text) out += name + " ";
  for (const auto& [name, text] : b)
    if (!a.count(name)) out += name + "(extra) ";
  return out;
}

}  // namespace bpql::testing
