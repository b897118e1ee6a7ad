// config.json and eval.csv of a run folder: written and read back, and damaged files refused
// naming the file and the entry.
#include "bpql/deep/training/run_files.hpp"

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

namespace bpql::deep {
namespace {

std::filesystem::path Scratch(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("bpql_run_files_" + std::to_string(getpid()) + "_" + name);
}

void Write(const std::filesystem::path& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

TEST(RunFilesTest, ConfigJsonRoundTripsAndKeepsFloatsAsTheyAre) {
  TrainConfig c;
  c.env = "cartpole";
  c.obs_delay = 2;
  c.agent.algorithm = Algorithm::kAugmentedSac;
  c.agent.hidden = {8, 4};
  c.agent.batch_size = 8;
  c.agent.replay_capacity = 100;
  c.agent.lr = 0.001f;
  c.random_start_actions = true;
  const nlohmann::json j = TrainConfigToJson(c);
  EXPECT_EQ(j.at("algo"), "augmented-sac");
  EXPECT_EQ(j.at("start_actions"), "random");
  // Recorded as given (0.001, not the 0.0010000000474974513 of the float), read back as the
  // same float.
  EXPECT_EQ(j.at("lr").get<double>(), 0.001);
  EXPECT_EQ(j.at("gamma").dump(), "0.99");
  EXPECT_EQ(j.at("polyak").dump(), "0.995");
  EXPECT_FALSE(j.contains("steps_per_second"));
  const std::filesystem::path path = Scratch("config.json");
  Write(path, j.dump(2) + "\n");
  TrainConfig read;
  ASSERT_TRUE(ReadTrainConfigFile(path.string(), &read).ok());
  EXPECT_EQ(TrainConfigToJson(read), j);
  EXPECT_EQ(read.agent.lr, 0.001f);
  EXPECT_EQ(read.agent.hidden, (std::vector<int>{8, 4}));
  std::filesystem::remove(path);
}

TEST(RunFilesTest, BadConfigFilesAreRefusedNamingTheFile) {
  const std::filesystem::path path = Scratch("bad.json");
  TrainConfig c;
  Write(path, "[1, 2]");
  EXPECT_EQ(ReadTrainConfigFile(path.string(), &c).message(), path.string() + ": top level must be a JSON object");
  Write(path, "{\"env\": ");
  EXPECT_EQ(ReadTrainConfigFile(path.string(), &c).message().rfind(path.string() + ": malformed JSON: ", 0), 0u);
  nlohmann::json j = TrainConfigToJson(TrainConfig());
  j["lr"] = -1.0;
  Write(path, j.dump());
  EXPECT_EQ(ReadTrainConfigFile(path.string(), &c).message(), path.string() + ": --lr: -1 is not a finite positive number");
  std::filesystem::remove(path);
  const Status missing = ReadTrainConfigFile(path.string(), &c);
  EXPECT_NE(missing.message().find("(not a run folder?)"), std::string::npos) << missing.message();
}

TEST(RunFilesTest, EvalCsvIsReadWholeAndCutOrDisorderedRowsAreRefused) {
  const std::filesystem::path path = Scratch("eval.csv");
  std::vector<EvalPoint> rows;
  Write(path, "step,mean,std,min,max\n100,-1.5,0.5,-2,-1\n200,3,0,3,3\n");
  ASSERT_TRUE(ReadEvalCsv(path.string(), &rows).ok());
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[1].step, 200);
  EXPECT_EQ(rows[0].mean, -1.5);
  EXPECT_EQ(rows[0].min, -2);
  Write(path, "step,mean,std,min,max\n100,1,0,1,1\n200,3,0");
  EXPECT_EQ(ReadEvalCsv(path.string(), &rows).message(), path.string() + ": line 3: incomplete (no end of line: cut while written)");
  Write(path, "step,mean,std,min,max\n200,1,0,1,1\n100,1,0,1,1\n");
  EXPECT_EQ(ReadEvalCsv(path.string(), &rows).message(), path.string() + ": line 3: step 100 does not follow step 200");
  Write(path, "step,mean,std,min,max\n100,nan,0,1,1\n");
  EXPECT_NE(ReadEvalCsv(path.string(), &rows).message().find("line 2: field 2 is not a finite number"), std::string::npos);
  Write(path, "step,mean,std,min,max\n");
  EXPECT_EQ(ReadEvalCsv(path.string(), &rows).message(), path.string() + ": no evaluations yet");
  Write(path, "a,b\n1,2\n");
  EXPECT_NE(ReadEvalCsv(path.string(), &rows).message().find("not an evaluation CSV"), std::string::npos);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace bpql::deep
