// The training loop's state is saved and loaded as a whole: every field survives a resume
// state file bit for bit, and damaged or impossible files are refused naming the file.
#include "deep/training/loop_state.hpp"  // private header (src/deep)

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>

#include <gtest/gtest.h>

namespace bpql::deep {
namespace {

std::filesystem::path Scratch(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("bpql_loop_state_" + std::to_string(getpid()) + "_" + name);
}

LoopState Busy() {
  LoopState s;
  s.step = 1234;
  s.episode = 7;
  s.updates = 900;
  s.act_rng = Rng(11);
  s.update_rng = Rng(12);
  s.update_rng.Normal();  // leaves a spare normal draw
  Rng noise(13);
  noise.Normal();
  s.noise_rng = noise.state();
  s.sum.critic_loss = 0.1f;
  s.sum.actor_loss = -2.5f;
  s.sum.alpha = 0.3f;
  s.sum.entropy = 1.0f / 3.0f;
  s.sum.model_loss = 0;
  s.stat_count = 34;
  s.episodes_in_log = 2;
  s.returns_in_log = -1234.5678901234;
  s.last_eval = -150.25;
  s.evals = {{500, -1000.5, 20.25, -1100, -900}, {1000, -150.25, 1.0 / 3.0, -160, -140}};
  return s;
}

TEST(LoopStateTest, SavedAndLoadedAsAWhole) {
  const std::filesystem::path path = Scratch("state.json");
  const nlohmann::json settings = {{"env", "pendulum"}};
  const LoopState saved = Busy();
  ASSERT_TRUE(WriteResumeState(path.string(), settings, saved).ok());
  nlohmann::json body;
  ASSERT_TRUE(ReadResumeState(path.string(), &body).ok());
  EXPECT_EQ(body.at("settings"), settings);
  LoopState loaded;
  ASSERT_TRUE(LoopStateFromJson(body, path.string(), &loaded).ok());
  EXPECT_EQ(LoopStateToJson(loaded), LoopStateToJson(saved));
  EXPECT_EQ(loaded.step, saved.step);
  EXPECT_EQ(loaded.episode, saved.episode);
  EXPECT_EQ(loaded.updates, saved.updates);
  EXPECT_EQ(loaded.sum.entropy, saved.sum.entropy);
  EXPECT_EQ(loaded.returns_in_log, saved.returns_in_log);
  ASSERT_EQ(loaded.evals.size(), 2u);
  EXPECT_EQ(loaded.evals[1].std, 1.0 / 3.0);
  // The generators continue exactly where they were, the spare normal draw included.
  LoopState copy = saved;
  EXPECT_EQ(loaded.act_rng.Next(), copy.act_rng.Next());
  EXPECT_EQ(loaded.update_rng.Normal(), copy.update_rng.Normal());
  ASSERT_TRUE(loaded.noise_rng.has_value());
  Rng a, b;
  a.set_state(*loaded.noise_rng);
  b.set_state(*saved.noise_rng);
  EXPECT_EQ(a.Normal(), b.Normal());
  // A fresh state: no evaluation yet, no noise generator.
  ASSERT_TRUE(WriteResumeState(path.string(), settings, LoopState()).ok());
  ASSERT_TRUE(ReadResumeState(path.string(), &body).ok());
  ASSERT_TRUE(LoopStateFromJson(body, path.string(), &loaded).ok());
  EXPECT_TRUE(std::isnan(loaded.last_eval));
  EXPECT_FALSE(loaded.noise_rng.has_value());
  EXPECT_TRUE(loaded.evals.empty());
  std::filesystem::remove(path);
}

TEST(LoopStateTest, DamagedOrImpossibleStatesAreRefusedNamingTheFile) {
  const std::filesystem::path path = Scratch("state.json");
  ASSERT_TRUE(WriteResumeState(path.string(), nlohmann::json::object(), Busy()).ok());
  std::string text;
  {
    std::ifstream in(path);
    text.assign(std::istreambuf_iterator<char>(in), {});
  }
  std::string damaged = text;
  damaged[damaged.find("1234")] = '5';
  std::ofstream(path, std::ios::trunc) << damaged;
  nlohmann::json body;
  EXPECT_EQ(ReadResumeState(path.string(), &body).message(), path.string() + ": checksum mismatch (the file is damaged)");
  std::ofstream(path, std::ios::trunc) << text.substr(0, text.size() / 2);
  const Status cut = ReadResumeState(path.string(), &body);
  EXPECT_EQ(cut.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(cut.message().rfind(path.string() + ": malformed JSON: ", 0), 0u) << cut.message();
  std::ofstream(path, std::ios::trunc) << "{\"format\": \"bpql-resume/1\"}";
  EXPECT_NE(ReadResumeState(path.string(), &body).message().find("not a bpql-resume/2 resume state"), std::string::npos);
  LoopState s;
  nlohmann::json j = LoopStateToJson(Busy());
  j["episode"] = -1;
  EXPECT_EQ(LoopStateFromJson(j, "p", &s).message(), "p: a count is negative");
  j = LoopStateToJson(Busy());
  j["act_rng"]["words"] = {"0000000000000000", "0000000000000000", "0000000000000000", "0000000000000000"};
  EXPECT_EQ(LoopStateFromJson(j, "p", &s).message(), "p: bad generator state");
  j = LoopStateToJson(Busy());
  j["noise_rng"] = "x";
  EXPECT_EQ(LoopStateFromJson(j, "p", &s).message(), "p: bad actuator-noise generator state");
  j = LoopStateToJson(Busy());
  j.erase("stat_count");
  EXPECT_EQ(LoopStateFromJson(j, "p", &s).message().rfind("p: ", 0), 0u);
  EXPECT_FALSE(LoopStateFromJson(j, "p", &s).ok());
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace bpql::deep
