#include "bpql/deep/training/trainer.hpp"
#include "bpql/deep/io/run_folder.hpp"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <cstring>
#include <functional>
#include <map>
#include <random>

#include <gtest/gtest.h>

#include "resume_check.hpp"
#include "run_folder_files.hpp"
#include "tiny_train_run.hpp"

#include "bpql/deep/training/run_files.hpp"

namespace bpql::deep {
namespace {

// Run folders of these tests go to tmpfs where there is one (resume_check.hpp).
using testing::ScratchRoot;

TrainConfig SmallPendulum(Algorithm algo, int obs_delay, long steps) {
  TrainConfig c;
  c.env = "pendulum";
  c.agent.algorithm = algo;
  c.obs_delay = obs_delay;
  c.steps = steps;
  c.seed = 0;
  c.warmup_steps = 1000;
  c.update_after = 1000;
  c.update_every = 1;
  c.eval_every = 0;
  c.eval_episodes = 10;
  c.agent.hidden = {64, 64};
  c.agent.model_hidden = {64, 64};
  return c;
}

// The CI learning check. BPQL on Pendulum-v1 with an observation delay of 3 steps, seed 0,
// 12,000 agent steps (1,000 random warm-up steps, then one update per step), actor and beta
// critic of 64x64 (Table 3's 256x256 learns as well but 10x slower), evaluated over 10
// episodes with the mean action. A uniformly random policy scores -1380 on the same
// episodes; trained BPQL reaches -179 (seeds 0-4 at 12k steps: -179, -174, -175, -135, -160), so
// the threshold -400 leaves a wide margin. About 10 s on one core.
TEST(TrainerTest, BpqlOnPendulumWithObservationDelay3BeatsRandomClearly) {
  const TrainConfig c = SmallPendulum(Algorithm::kBpql, 3, 12000);
  EvalPoint random;
  ASSERT_TRUE(EvaluateRandomPolicy(c, &random).ok());
  EXPECT_LT(random.mean, -900.0);
  TrainResult result;
  ASSERT_TRUE(Train(c, &result).ok());
  ASSERT_EQ(result.evals.size(), 1u);
  EXPECT_GT(result.evals[0].mean, -400.0) << "random policy: " << random.mean;
  EXPECT_GT(result.evals[0].mean, random.mean + 600.0);
  EXPECT_EQ(result.updates, 12000 - 1000 + 1);
  std::printf("pendulum d=3: random policy %.1f, BPQL after 12k steps %.1f\n", random.mean, result.evals[0].mean);
}

// Same seed, same curve; every agent runs through the whole protocol.
TEST(TrainerTest, EveryAlgorithmRunsAndIsReproducible) {
  for (Algorithm algo : {Algorithm::kBpql, Algorithm::kAugmentedSac, Algorithm::kNormalSac,
                         Algorithm::kDelayedSac, Algorithm::kSac}) {
    TrainConfig c = SmallPendulum(algo, algo == Algorithm::kSac ? 0 : 2, 600);
    c.action_delay = algo == Algorithm::kSac ? 0 : 1;
    c.warmup_steps = 200;
    c.update_after = 200;
    c.eval_every = 300;
    c.eval_episodes = 2;
    c.agent.hidden = {16, 16};
    c.agent.model_hidden = {16, 16};
    c.agent.batch_size = 32;
    TrainResult a, b;
    ASSERT_TRUE(Train(c, &a).ok()) << AlgorithmName(algo);
    ASSERT_TRUE(Train(c, &b).ok());
    ASSERT_EQ(a.evals.size(), 2u);
    for (std::size_t i = 0; i < a.evals.size(); ++i) {
      EXPECT_EQ(a.evals[i].mean, b.evals[i].mean) << AlgorithmName(algo);
      EXPECT_EQ(a.evals[i].min, b.evals[i].min);
    }
    c.seed = 1;
    TrainResult other;
    if (algo == Algorithm::kSac) {
      // The discrete variant through the same protocol.
      TrainConfig d = c;
      d.env = "cartpole";
      d.seed = 0;
      TrainResult x, y;
      ASSERT_TRUE(Train(d, &x).ok());
      ASSERT_TRUE(Train(d, &y).ok());
      EXPECT_EQ(x.evals.back().mean, y.evals.back().mean);
    }
    ASSERT_TRUE(Train(c, &other).ok());
    EXPECT_NE(other.evals.back().mean, a.evals.back().mean) << AlgorithmName(algo);
  }
}

// Discrete BPQL on CartPole-v1 with an observation delay of 3 (seed 0, 64x64, 6,000 steps
// with 1,000 random warm-up steps): random play lasts about 14 steps; the learner keeps the
// pole up for over 100 on average (seeds 0-2 reach 192, 144, 200 at this budget).
TEST(TrainerTest, DiscreteBpqlOnCartPoleWithDelay3LearnsToBalance) {
  TrainConfig c = SmallPendulum(Algorithm::kBpql, 3, 6000);
  c.env = "cartpole";
  EvalPoint random;
  ASSERT_TRUE(EvaluateRandomPolicy(c, &random).ok());
  EXPECT_LT(random.mean, 40.0);
  TrainResult result;
  ASSERT_TRUE(Train(c, &result).ok());
  EXPECT_GT(result.evals.back().mean, 100.0) << "random policy: " << random.mean;
  std::printf("cartpole d=3: random policy %.1f, BPQL after 6k steps %.1f\n", random.mean, result.evals.back().mean);
}

// MountainCarContinuous with an action delay, and Pendulum with actuator noise: the protocol
// runs, and noise changes the outcome reproducibly.
TEST(TrainerTest, MountainCarAndActuatorNoiseRunReproducibly) {
  TrainConfig c = SmallPendulum(Algorithm::kBpql, 0, 1200);
  c.env = "mountaincar";
  c.action_delay = 2;
  c.warmup_steps = 200;
  c.update_after = 200;
  c.eval_episodes = 1;
  c.agent.hidden = {16, 16};
  c.agent.batch_size = 32;
  TrainResult r;
  ASSERT_TRUE(Train(c, &r).ok());
  EXPECT_LE(r.evals.back().max, 100.0);  // at most the goal bonus minus action costs
  TrainConfig n = SmallPendulum(Algorithm::kBpql, 1, 400);
  n.warmup_steps = 100;
  n.update_after = 100;
  n.eval_episodes = 2;
  n.agent.hidden = {16, 16};
  n.agent.batch_size = 32;
  TrainResult clean, noisy1, noisy2;
  ASSERT_TRUE(Train(n, &clean).ok());
  n.actuator_noise = 0.5;
  ASSERT_TRUE(Train(n, &noisy1).ok());
  ASSERT_TRUE(Train(n, &noisy2).ok());
  EXPECT_EQ(noisy1.evals.back().mean, noisy2.evals.back().mean);
  EXPECT_NE(noisy1.evals.back().mean, clean.evals.back().mean);
}

TEST(TrainerTest, RunFolderHoldsConfigCurveLossesAndCheckpoint) {
  TrainConfig c = SmallPendulum(Algorithm::kBpql, 3, 400);
  c.warmup_steps = 100;
  c.update_after = 100;
  c.eval_every = 200;
  c.eval_episodes = 2;
  c.log_every = 100;
  c.agent.hidden = {8};
  c.agent.batch_size = 16;
  const auto dir = std::filesystem::temp_directory_path() / ("bpql_trainer_test_" + std::to_string(getpid()));
  c.run_dir = dir.string();
  TrainResult r;
  ASSERT_TRUE(Train(c, &r).ok());
  std::ifstream eval(dir / "eval.csv");
  std::string line;
  std::getline(eval, line);
  EXPECT_EQ(line, "step,mean,std,min,max");
  int rows = 0;
  while (std::getline(eval, line)) ++rows;
  EXPECT_EQ(rows, 2);
  std::ifstream losses(dir / "losses.csv");
  rows = -1;
  while (std::getline(losses, line)) ++rows;
  EXPECT_EQ(rows, 4);
  EXPECT_TRUE(std::filesystem::exists(dir / "config.json"));
  EXPECT_TRUE(std::filesystem::exists(dir / "checkpoint" / "actor.bin"));
  EXPECT_TRUE(std::filesystem::exists(dir / "checkpoint" / "optimizer.bin"));
  std::filesystem::remove_all(dir);
}

void WriteFile(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}

using bpql::testing::Differences;
using bpql::testing::ReadFile;
using bpql::testing::ComparableTree;
using bpql::testing::Tree;

// A run of a few hundred steps with three evaluations and resume points (about 0.1 s).
TrainConfig TinyRun(const std::filesystem::path& dir) { return bpql::testing::TinyTrainRun(dir); }

// An interrupted run continued with ResumeTraining writes the same files, byte for byte but
// for the wall-time columns, as an uninterrupted run of the same length, for the continuous
// and the discrete agents (resume_check.hpp); a folder that is not a run is refused.
TEST(TrainerTest, ResumeContinuesARunExactly) {
  for (const char* env : {"pendulum", "cartpole"}) {
    const auto base = ScratchRoot() / ("bpql_resume_" + std::to_string(getpid()) + env);
    const TrainConfig c = testing::SmallDelayedRun(env, Algorithm::kBpql, 1200);
    ASSERT_TRUE(testing::ExpectResumeMatchesStraightRun(c, base, 700)) << env;
    EXPECT_EQ(Tree(base / "straight").count("checkpoint/actor.bin"), 1u) << env;
    TrainResult nowhere;
    EXPECT_FALSE(ResumeTraining((base / "nowhere").string(), 0, false, &nowhere).ok());
    std::filesystem::remove_all(base);
  }
}

// A run whose caller asks it to stop (TrainConfig::interrupted: Python's Ctrl-C) stops before
// the step it was asked at, with Cancelled, having asked before every step; the folder resumes
// to the uninterrupted run's files, byte for byte.
TEST(TrainerTest, AnInterruptedRunStopsWithCancelledAndResumesExactly) {
  const auto base = ScratchRoot() / ("bpql_interrupt_" + std::to_string(getpid()));
  std::filesystem::remove_all(base);
  TrainConfig c = TinyRun(base / "straight");
  TrainResult straight, stopped, resumed;
  ASSERT_TRUE(Train(c, &straight).ok());
  c.run_dir = (base / "interrupted").string();
  long asked = 0;
  c.interrupted = [&asked]() { return ++asked == 420; };
  const Status s = Train(c, &stopped);
  EXPECT_EQ(s.code(), StatusCode::kCancelled) << s.message();
  EXPECT_EQ(s.message(), "interrupted before step 420");
  EXPECT_EQ(asked, 420);
  const Status r = ResumeTraining(c.run_dir, 0, false, &resumed);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(Differences(ComparableTree(base / "straight"), ComparableTree(base / "interrupted")), "");
  std::filesystem::remove_all(base);
}

// The actuator-noise generator is part of a resume point: a noisy run resumed equals the
// uninterrupted run byte for byte, and two identical runs write identical resume states.
TEST(TrainerTest, ActuatorNoiseRunResumesExactlyAndStateFilesAreReproducible) {
  const auto base = ScratchRoot() / ("bpql_noise_" + std::to_string(getpid()));
  std::filesystem::remove_all(base);
  TrainConfig c = TinyRun(base / "a");
  c.actuator_noise = 0.3;
  TrainResult a, b, first, resumed;
  ASSERT_TRUE(Train(c, &a).ok());
  c.run_dir = (base / "b").string();
  ASSERT_TRUE(Train(c, &b).ok());
  EXPECT_EQ(Differences(ComparableTree(base / "a"), ComparableTree(base / "b")), "");
  const std::string state = ReadFile(base / "a" / "resume" / "state.json");
  EXPECT_NE(state.find("\"noise_rng\":{"), std::string::npos) << state;
  c.run_dir = (base / "interrupted").string();
  c.steps = 450;
  ASSERT_TRUE(Train(c, &first).ok());
  const Status s = ResumeTraining(c.run_dir, 600, false, &resumed);
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_EQ(Differences(ComparableTree(base / "a"), ComparableTree(base / "interrupted")), "");
  EXPECT_EQ(resumed.evals.back().mean, a.evals.back().mean);
  std::filesystem::remove_all(base);
}

TEST(TrainerTest, AnExistingRunIsRefusedUnlessOverwriteAndOverwriteLeavesNoStaleFile) {
  const auto base = ScratchRoot() / ("bpql_overwrite_" + std::to_string(getpid()));
  std::filesystem::remove_all(base);
  TrainConfig c = TinyRun(base / "run");
  c.agent.algorithm = Algorithm::kDelayedSac;  // writes model.bin, which bpql does not
  c.agent.model_hidden = {16, 16};
  TrainResult r;
  ASSERT_TRUE(Train(c, &r).ok());
  ASSERT_TRUE(std::filesystem::exists(base / "run" / "checkpoint" / "model.bin"));
  const auto before = Tree(base / "run");
  c.agent.algorithm = Algorithm::kBpql;
  Status s = Train(c, &r);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("already holds a run (config.json, eval.csv, losses.csv, checkpoint, resume, episodes.csv, run_info.json, "
                             "run_summary.json, events.out.tfevents.bpql, checkpoints)"),
            std::string::npos) << s.message();
  EXPECT_NE(s.message().find("--overwrite"), std::string::npos);
  EXPECT_EQ(Differences(before, Tree(base / "run")), "");
  c.overwrite = true;
  ASSERT_TRUE(Train(c, &r).ok());
  c.overwrite = false;
  c.run_dir = (base / "fresh").string();
  ASSERT_TRUE(Train(c, &r).ok());
  EXPECT_EQ(Differences(ComparableTree(base / "fresh"), ComparableTree(base / "run")), "");
  EXPECT_FALSE(std::filesystem::exists(base / "run" / "checkpoint" / "model.bin"));
  std::filesystem::remove_all(base);
}

// Issue 29: a single run written into an experiment folder (seeds.json, seed-<n>/ runs) is
// refused without --overwrite, and --overwrite removes the experiment and every file of an
// old run, `bpql eval`'s eval-<step>.json included.
TEST(TrainerTest, ASingleRunNeverMixesWithAnExperimentOrAnOldRunsEvaluations) {
  const auto base = ScratchRoot() / ("bpql_mix_" + std::to_string(getpid()));
  std::filesystem::remove_all(base);
  TrainResult r;
  TrainConfig seed = TinyRun(base / "exp" / "seed-0");
  ASSERT_TRUE(Train(seed, &r).ok());
  std::ofstream(base / "exp" / "seeds.json") << "{}";
  std::ofstream(base / "exp" / "summary.csv") << "seed\n";
  TrainConfig c = TinyRun(base / "exp");
  Status s = Train(c, &r);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("already holds an experiment (seeds.json, summary.csv, seed-0/)"), std::string::npos)
      << s.message();
  EXPECT_FALSE(std::filesystem::exists(base / "exp" / "config.json"));
  c.overwrite = true;
  ASSERT_TRUE(Train(c, &r).ok());
  for (const char* gone : {"seeds.json", "summary.csv", "seed-0"})
    EXPECT_FALSE(std::filesystem::exists(base / "exp" / gone)) << gone;
  // An evaluation document of the old run is the old run's: refused, then removed.
  std::ofstream(base / "exp" / "eval-600.json") << "{}";
  c.overwrite = false;
  s = Train(c, &r);
  EXPECT_NE(s.message().find("eval-600.json"), std::string::npos) << s.message();
  c.overwrite = true;
  ASSERT_TRUE(Train(c, &r).ok());
  EXPECT_FALSE(std::filesystem::exists(base / "exp" / "eval-600.json"));
  std::ofstream(base / "exp" / "eval-notes.json") << "{}";  // not a name bpql writes: kept
  ASSERT_TRUE(Train(c, &r).ok());
  EXPECT_TRUE(std::filesystem::exists(base / "exp" / "eval-notes.json"));
  std::filesystem::remove_all(base);
}

// A non-finite loss or evaluation stops the run (NonFinite naming the step and the quantity)
// before anything of it is written; the last resume point is a good one: resuming from it
// gives the uninterrupted run.
TEST(TrainerTest, NonFiniteTrainingStopsAndKeepsTheLastGoodFiles) {
  const auto base = ScratchRoot() / ("bpql_nonfinite_" + std::to_string(getpid()));
  std::filesystem::remove_all(base);
  TrainResult r;
  ASSERT_TRUE(Train(TinyRun(base / "straight"), &r).ok());
  struct Case {
    const char* fault;
    std::string says;
  };
  for (const Case& k : {Case{"nan-loss:300", "the critic loss of update 300 is nan"},
                        Case{"nan-eval:2", "step 400: the evaluation's mean return is nan"},
                        // Agent save 5 is the checkpoint at step 400 (after resume point 0, checkpoint 200, the
                        // best checkpoint 200, resume point 398).
                        Case{"nan-params:5", "step 400: " + (base / "poisoned" / "checkpoint.tmp" / "actor.bin").string() +
                                                 ": network: parameter 0 is nan"}}) {
    const auto dir = base / "poisoned";
    std::filesystem::remove_all(dir);
    SetFaultPointForTesting(k.fault);
    const Status s = Train(TinyRun(dir), &r);
    SetFaultPointForTesting("");
    EXPECT_EQ(s.code(), StatusCode::kNonFinite) << k.fault;
    EXPECT_NE(s.message().find(k.says), std::string::npos) << s.message();
    EXPECT_EQ(s.message().rfind("step ", 0), 0u) << s.message();
    // Nothing of the diverged part was written: eval.csv holds the evaluations before it.
    std::vector<EvalPoint> rows;
    ASSERT_TRUE(ReadEvalCsv((dir / "eval.csv").string(), &rows).ok());
    EXPECT_EQ(rows.size(), 1u) << k.fault;
    TrainResult resumed;
    const Status again = ResumeTraining(dir.string(), 0, false, &resumed);
    ASSERT_TRUE(again.ok()) << again.message();
    EXPECT_EQ(Differences(ComparableTree(base / "straight"), ComparableTree(dir)), "") << k.fault;
  }
  std::filesystem::remove_all(base);
}

// Damaged resume files are refused on --resume with the file named: random bytes, a cut, a
// NaN parameter (checksum fixed up or not), an edited state, settings or curve.
TEST(TrainerTest, DamagedResumeFilesAreRefusedNamingTheFile) {
  const auto base = ScratchRoot() / ("bpql_damaged_" + std::to_string(getpid()));
  std::filesystem::remove_all(base);
  TrainResult r;
  ASSERT_TRUE(Train(TinyRun(base / "good"), &r).ok());
  std::mt19937 random(7);
  auto fix_checksum = [](std::string* bytes) {
    const std::size_t payload = bytes->size() - kChecksumTrailerBytes;
    Checksum sum;
    sum.Update(bytes->data(), payload);
    const std::uint64_t v = sum.Final();
    for (int i = 0; i < 8; ++i) (*bytes)[payload + 16 + i] = static_cast<char>(v >> (8 * i));
  };
  auto nan_parameter = [](std::string* bytes) {
    // BPQLMLP1, layer count n, n sizes (int32 each), then the parameters (float).
    std::int32_t n = 0;
    std::memcpy(&n, bytes->data() + 8, 4);
    const float nan = std::nanf("");
    std::memcpy(bytes->data() + 12 + 4 * n + 4 * 5, &nan, 4);  // parameter 5
  };
  struct Case {
    const char* file;
    std::function<void(std::string*)> damage;
    const char* says;
  };
  const std::vector<Case> cases = {
      {"resume/agent/actor.bin", [&](std::string* b) { for (int i = 0; i < 16; ++i) (*b)[40 + i] = static_cast<char>(random()); },
       "checksum mismatch"},
      {"resume/replay.bin", [](std::string* b) { b->resize(b->size() - 100); }, "no checksum trailer"},
      {"resume/agent/critic1.bin", [&](std::string* b) { nan_parameter(b); fix_checksum(b); }, "network: parameter 5 is nan"},
      {"resume/agent/critic1.bin", [&](std::string* b) { nan_parameter(b); }, "checksum mismatch"},
      {"resume/agent/optimizer.bin", [](std::string* b) { b->clear(); }, "truncated (0 bytes"},
      {"resume/state.json", [](std::string* b) { b->replace(b->find("\"step\":"), 7, "\"step\":9"); }, "checksum mismatch"},
      {"resume/state.json", [](std::string* b) { b->resize(b->size() / 2); }, "malformed JSON"},
      {"config.json", [](std::string* b) { b->replace(b->find("\"seed\": 0"), 9, "\"seed\": 1"); }, "does not match the settings"},
      {"losses.csv", [](std::string* b) { b->resize(b->find('\n') + 1); }, "rows are missing"},
  };
  for (const Case& k : cases) {
    const auto dir = base / "damaged";
    std::filesystem::remove_all(dir);
    std::filesystem::copy(base / "good", dir, std::filesystem::copy_options::recursive);
    std::string bytes = ReadFile(dir / k.file);
    k.damage(&bytes);
    WriteFile(dir / k.file, bytes);
    const Status s = ResumeTraining(dir.string(), 0, false, &r);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << k.file << ": " << s.message();
    EXPECT_NE(s.message().find(k.file), std::string::npos) << s.message();
    EXPECT_NE(s.message().find(k.says), std::string::npos) << s.message();
  }
  std::filesystem::remove_all(base);
}

// The half states a kill can leave between the two renames of a folder replacement (where
// the file system has no atomic exchange): resume/ absent beside a complete resume.tmp/ and
// resume.old/, or a half-staged checkpoint.tmp/. --resume repairs them, says so, and ends
// with the uninterrupted run's folder.
TEST(TrainerTest, ResumeRepairsAFolderLeftBetweenTwoRenames) {
  const auto base = ScratchRoot() / ("bpql_halfway_" + std::to_string(getpid()));
  std::filesystem::remove_all(base);
  TrainResult r;
  ASSERT_TRUE(Train(TinyRun(base / "straight"), &r).ok());
  TrainConfig c = TinyRun(base / "run");
  c.steps = 450;
  ASSERT_TRUE(Train(c, &r).ok());
  const auto dir = base / "run";
  std::filesystem::rename(dir / "resume", dir / "resume.tmp");
  std::filesystem::create_directories(dir / "resume.old");
  WriteFile(dir / "resume.old" / "state.json", "the replaced one");
  std::filesystem::create_directories(dir / "checkpoint.tmp");
  WriteFile(dir / "checkpoint.tmp" / "actor.bin", "half");
  const Status s = ResumeTraining(dir.string(), 600, false, &r);
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_NE(r.repairs.find("resume: the interrupted replacement completed"), std::string::npos) << r.repairs;
  EXPECT_NE(r.repairs.find("checkpoint.tmp: removed"), std::string::npos) << r.repairs;
  EXPECT_EQ(Differences(ComparableTree(base / "straight"), ComparableTree(dir)), "");
  std::filesystem::remove_all(base);
}

TEST(TrainerTest, InvalidConfigurationsNameTheOption) {
  TrainConfig c = SmallPendulum(Algorithm::kSac, 3, 100);
  Status s = ValidateTrainConfig(c);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("sac"), std::string::npos);
  c = SmallPendulum(Algorithm::kBpql, -1, 100);
  s = ValidateTrainConfig(c);
  EXPECT_NE(s.message().find("--obs-delay"), std::string::npos);
  c = SmallPendulum(Algorithm::kBpql, 1, 100);
  c.env = "cartpole";
  c.actuator_noise = 0.1;  // a continuous-actuator option on a discrete task
  s = ValidateTrainConfig(c);
  EXPECT_NE(s.message().find("--env"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace bpql::deep
