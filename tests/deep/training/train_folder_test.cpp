// A training run's folder: made fresh (refusing a folder that holds a run), its settings that
// a resume must keep, and a run without a folder writing nothing.
#include "deep/training/train_folder.hpp"  // private header (src/deep)

#include <unistd.h>

#include <filesystem>

#include <gtest/gtest.h>

#include "bpql/deep/training/run_files.hpp"

namespace bpql::deep {
namespace {

const RunLaunch kLaunch{.kind = "start", .command_line = {}, .version = "0.1.0", .commit = "unknown",
                        .start_time = "2026-12-17T19:00:00Z", .threads = 1, .from_step = 0, .steps = 100};

TEST(TrainFolderTest, FixedSettingsAreTheStoredOnesButTheLength) {
  TrainConfig c;
  const nlohmann::json fixed = FixedSettings(c), all = TrainConfigToJson(c);
  EXPECT_FALSE(fixed.contains("steps"));
  EXPECT_EQ(fixed.size() + 1, all.size());
  c.steps = 5;
  EXPECT_EQ(FixedSettings(c), fixed);
}

TEST(TrainFolderTest, CreateWritesConfigAndHeadersAndRefusesAnExistingRun) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("bpql_train_folder_" + std::to_string(getpid()));
  std::filesystem::remove_all(dir);
  TrainConfig c;
  c.run_dir = dir.string();
  {
    TrainFolder folder(c);
    ASSERT_TRUE(folder.has_files());
    ASSERT_TRUE(folder.Create(kLaunch).ok());
    ASSERT_TRUE(folder.OpenCsvs().ok());
  }
  TrainConfig read;
  ASSERT_TRUE(ReadTrainConfigFile((dir / "config.json").string(), &read).ok());
  EXPECT_EQ(TrainConfigToJson(read), TrainConfigToJson(c));
  EXPECT_TRUE(std::filesystem::exists(dir / "eval.csv"));
  EXPECT_TRUE(std::filesystem::exists(dir / "losses.csv"));
  EXPECT_TRUE(std::filesystem::exists(dir / "episodes.csv"));
  std::vector<RunLaunch> launches;
  ASSERT_TRUE(ReadRunInfo((dir / "run_info.json").string(), &launches).ok());
  ASSERT_EQ(launches.size(), 1u);
  EXPECT_EQ(launches[0].start_time, kLaunch.start_time);
  {
    TrainFolder again(c);
    const Status s = again.Create(kLaunch);
    EXPECT_NE(s.message().find("already holds a run"), std::string::npos) << s.message();
  }
  c.overwrite = true;
  {
    TrainFolder over(c);
    EXPECT_TRUE(over.Create(kLaunch).ok());
  }
  std::filesystem::remove_all(dir);
  TrainConfig none;
  TrainFolder nothing(none);
  EXPECT_FALSE(nothing.has_files());
  EXPECT_TRUE(nothing.Create(kLaunch).ok());
  EXPECT_TRUE(nothing.AppendLosses(LoopState(), 0.0).ok());
}

}  // namespace
}  // namespace bpql::deep
