// ad-sac through the trainer: its auxiliary delay is recorded in config.json (and read as 0 from
// files written before it existed), and an interrupted run resumed with ResumeTraining ends
// with the same files, byte for byte, as an uninterrupted one (checkpoint and resume point,
// networks and the replay memory of n-delayed states included), continuous and discrete.
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "resume_check.hpp"
#include "run_folder_files.hpp"

#include "bpql/deep/training/run_files.hpp"
#include "bpql/deep/training/trainer.hpp"

namespace bpql::deep {
namespace {

using testing::ExpectResumeMatchesStraightRun;
using testing::ReadText;
using testing::ScratchRoot;
using testing::SmallDelayedRun;

TrainConfig AdSacRun(const std::string& env, long steps) {
  TrainConfig c = SmallDelayedRun(env, Algorithm::kAdSac, steps);
  c.agent.aux_delay = 1;
  return c;
}

TEST(TrainerAdSacTest, ResumeContinuesAnAdSacRunExactly) {
  for (const char* env : {"pendulum", "cartpole"}) {
    SCOPED_TRACE(env);
    TrainConfig c = AdSacRun(env, 1200);
    const auto base = ScratchRoot() / ("bpql_ad_sac_resume_" + std::to_string(getpid()) + env);
    ASSERT_TRUE(ExpectResumeMatchesStraightRun(c, base, 700));
    const nlohmann::json doc = nlohmann::json::parse(ReadText(base / "straight" / "config.json"));
    EXPECT_EQ(doc.at("algo"), "ad-sac");
    EXPECT_EQ(doc.at("aux_delay"), 1);
    std::filesystem::remove_all(base);
  }
}

TEST(TrainerAdSacTest, ConfigJsonRecordsTheAuxiliaryDelayAndOldFilesReadZero) {
  TrainConfig c = AdSacRun("pendulum", 100);
  c.agent.aux_delay = 3;
  nlohmann::json doc = TrainConfigToJson(c);
  EXPECT_EQ(doc.at("aux_delay"), 3);
  TrainConfig read;
  ASSERT_TRUE(ParseTrainConfig(doc, "config.json", &read).ok());
  EXPECT_EQ(read.agent.aux_delay, 3);
  // A file from before the option (a bpql run) reads as auxiliary delay 0.
  c.agent.algorithm = Algorithm::kBpql;
  c.agent.aux_delay = 0;
  doc = TrainConfigToJson(c);
  doc.erase("aux_delay");
  read.agent.aux_delay = 5;
  const Status s = ParseTrainConfig(doc, "old.json", &read);
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_EQ(read.agent.aux_delay, 0);
  EXPECT_EQ(TrainConfigToJson(read), TrainConfigToJson(c));
  // A config.json whose auxiliary delay exceeds the total delay is refused, naming the option.
  doc = TrainConfigToJson(AdSacRun("pendulum", 100));
  doc["aux_delay"] = 4;
  const Status bad = ParseTrainConfig(doc, "config.json", &read);
  EXPECT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("--aux-delay"), std::string::npos) << bad.message();
}

}  // namespace
}  // namespace bpql::deep
