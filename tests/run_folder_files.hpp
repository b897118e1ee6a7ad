// Comparing run folders byte for byte: the resume and kill tests check that an interrupted run
// ends with exactly the files of an uninterrupted one.
#pragma once

#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <string>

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
