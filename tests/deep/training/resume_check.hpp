// The resume property the trainer suites of the later agents check, in one place: a run cut
// short and continued with ResumeTraining ends with the same files, byte for byte but for the
// wall-time columns (checkpoint, resume point, networks, optimiser states and replay memory
// included), as one uninterrupted run of the same length.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <gtest/gtest.h>

#include "run_folder_files.hpp"

#include "bpql/deep/training/trainer.hpp"

namespace bpql::deep::testing {

/// Where the suites' run folders go: tmpfs where there is one (every file of a run folder is
/// fsynced, about 4 ms a file on an ordinary disk, and nothing tested depends on that).
inline std::filesystem::path ScratchRoot() {
  std::error_code ec;
  if (std::filesystem::is_directory("/dev/shm", ec) && access("/dev/shm", W_OK) == 0) return "/dev/shm";
  return std::filesystem::temp_directory_path();
}

/// The whole file at `p` (empty when it cannot be read).
inline std::string ReadText(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// A small delayed run of `algorithm` on `env` (observation delay 2, action delay 1; updates
/// every 2 steps from step 250; two-episode evaluations every 300 steps; 16 x 16 networks).
inline TrainConfig SmallDelayedRun(const std::string& env, Algorithm algorithm, long steps) {
  TrainConfig c;
  c.env = env;
  c.agent.algorithm = algorithm;
  c.obs_delay = 2;
  c.action_delay = 1;
  c.steps = steps;
  c.seed = 0;
  c.warmup_steps = 250;
  c.update_after = 250;
  c.update_every = 2;
  c.eval_every = 300;
  c.eval_episodes = 2;
  c.log_every = 100;
  c.agent.hidden = {16, 16};
  c.agent.batch_size = 32;
  c.agent.replay_capacity = 100000;
  return c;
}

/// Runs `c` for c.steps steps into base/straight, and for `cut` steps into base/interrupted,
/// which ResumeTraining then continues to c.steps; expects a resume point at the cut, the two
/// folders equal file for file (ComparableTree), the same final evaluation and the same number
/// of updates. `base` is removed first and left for the caller to inspect and remove. False
/// when a run failed.
inline bool ExpectResumeMatchesStraightRun(TrainConfig c, const std::filesystem::path& base, long cut) {
  std::filesystem::remove_all(base);
  const long total = c.steps;
  TrainResult straight, first, resumed;
  c.run_dir = (base / "straight").string();
  const Status a = Train(c, &straight);
  EXPECT_TRUE(a.ok()) << a.message();
  c.run_dir = (base / "interrupted").string();
  c.steps = cut;
  const Status b = Train(c, &first);
  EXPECT_TRUE(b.ok()) << b.message();
  if (!a.ok() || !b.ok()) return false;
  EXPECT_TRUE(std::filesystem::exists(base / "interrupted" / "resume" / "state.json"));
  const Status s = ResumeTraining(c.run_dir, total, false, &resumed);
  EXPECT_TRUE(s.ok()) << s.message();
  if (!s.ok()) return false;
  EXPECT_EQ(bpql::testing::Differences(bpql::testing::ComparableTree(base / "straight"),
                                       bpql::testing::ComparableTree(base / "interrupted")),
            "");
  EXPECT_EQ(resumed.evals.size(), straight.evals.size());
  EXPECT_FALSE(straight.evals.empty());
  if (!straight.evals.empty() && resumed.evals.size() == straight.evals.size()) {
    EXPECT_EQ(resumed.evals.back().mean, straight.evals.back().mean);
  }
  EXPECT_EQ(resumed.updates, straight.updates);
  return true;
}

}  // namespace bpql::deep::testing
