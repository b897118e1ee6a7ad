#include "deep/io/json_file.hpp"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

namespace bpql::deep {
namespace {

namespace fs = std::filesystem;

fs::path TempDir() {
  const fs::path dir = fs::temp_directory_path() / ("bpql_json_file_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

void Write(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
}

TEST(JsonFileTest, ReadsADocumentWhole) {
  const fs::path dir = TempDir();
  Write(dir / "a.json", "{\"format\": \"x\", \"list\": [1, 2.5, null]}\n");
  nlohmann::json doc;
  ASSERT_TRUE(ReadJsonFile((dir / "a.json").string(), &doc).ok());
  EXPECT_EQ(doc.at("format"), "x");
  EXPECT_EQ(doc.at("list").size(), 3u);
  EXPECT_EQ(doc.at("list").at(1).get<double>(), 2.5);
  fs::remove_all(dir);
}

// Every refusal is one line naming the file, and leaves *doc as it was.
TEST(JsonFileTest, RefusalsAreOneLineNamingTheFile) {
  const fs::path dir = TempDir();
  const std::string cut = (dir / "cut.json").string(), trailing = (dir / "trailing.json").string(),
                    binary = (dir / "binary.json").string(), missing = (dir / "missing.json").string();
  Write(cut, "{\"format\": \"x\", \"list\": [1, 2");
  Write(trailing, "{} {}");
  Write(binary, std::string("{\"a\": \"\x01\n\x02\xff\"}", 12));
  const nlohmann::json before = {{"kept", true}};
  for (const std::string& path : {cut, trailing, binary}) {
    nlohmann::json doc = before;
    const Status s = ReadJsonFile(path, &doc);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << path;
    EXPECT_EQ(s.message().rfind(path + ": malformed JSON: ", 0), 0u) << s.message();
    EXPECT_EQ(s.message().find('\n'), std::string::npos) << s.message();
    EXPECT_EQ(doc, before);
  }
  nlohmann::json doc = before;
  const Status absent = ReadJsonFile(missing, &doc, " (not a run folder?)");
  EXPECT_EQ(absent.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(absent.message().find(missing), std::string::npos) << absent.message();
  EXPECT_EQ(absent.message().size() - absent.message().rfind(" (not a run folder?)"), 20u) << absent.message();
  EXPECT_EQ(doc, before);
  const Status folder = ReadJsonFile(dir.string(), &doc);  // a folder is not a file
  EXPECT_EQ(folder.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(folder.message().find(dir.string()), std::string::npos) << folder.message();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace bpql::deep
