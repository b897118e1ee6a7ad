// `bpql train` refuses bad settings, oversized requests and stray words up front: exit status
// 2, one line naming the option, and no run folder. The other commands refuse stray words too.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <set>
#include <sstream>

#include "bpql/deep/training/train_options.hpp"
#include "cli_run.hpp"
#include "train_refusal.hpp"

namespace {

using bpql::testing::Cli;
using bpql::testing::CliRun;

std::filesystem::path TempPath(const std::string& name) {
  return bpql::testing::SuiteTempPath("bpql_train_input", name);
}

void ExpectRefused(const std::string& args, const std::string& expected) {
  bpql::testing::ExpectTrainRefused(args + " --quiet", expected, TempPath("refused"));
}

// All tests of the suite share this fixture; the --resume tests make a small finished run
// first (CartPole: short episodes, so a resume point comes soon after the first evaluation).
class TrainInputCommandTest : public ::testing::Test {
 protected:
  void MakeRun() {
    dir_ = TempPath("run");
    std::filesystem::remove_all(dir_);
    const CliRun r = Cli("train --env cartpole --obs-delay 1 --steps 100 --warmup 20 --update-after 20 --update-every 10 "
                         "--eval-every 50 --eval-episodes 1 --hidden 8 --batch 8 --replay 200 --quiet --out " +
                         dir_.string());
    ASSERT_EQ(r.status, 0) << r.output;
    std::ifstream in(dir_ / "config.json");
    in >> config_;
  }
  void TearDown() override {
    if (!dir_.empty()) std::filesystem::remove_all(dir_);
  }
  CliRun Resume(const std::string& args) { return Cli("train --resume " + dir_.string() + " --quiet " + args); }
  void WriteConfig(const nlohmann::json& j) { std::ofstream(dir_ / "config.json") << j.dump(2) << "\n"; }

  std::filesystem::path dir_;
  nlohmann::json config_;
};

TEST_F(TrainInputCommandTest, OversizedNetworksAreRefusedBeforeConstruction) {
  // 46341^2 overflows an int (UBSan reported it in Mlp::Mlp, then SIGSEGV).
  ExpectRefused("--hidden 46341,46341", "--hidden 46341,46341: a network of 2147812670 parameters is more than the 2147483647");
  // bad_alloc before (65536^2 wraps to 0 in an int, and what was allocated from it did not fit).
  ExpectRefused("--hidden 65536,65536", "--hidden 65536,65536: a network of 4295426050 parameters");
  // Fits an int, but not in memory: the estimate (14 copies of 4 10^8 parameters: 22 GiB).
  ExpectRefused("--hidden 20000,20000 --memory-limit 8G", "--memory-limit: the request needs about 2");
  ExpectRefused("--algo delayed-sac --model-hidden 46341,46341", "--model-hidden 46341,46341: ");
  ExpectRefused("--hidden 2000000", "--hidden 2000000: layer size 2000000 is not in [1, 1048576]");
}

TEST_F(TrainInputCommandTest, OversizedBuffersAreRefusedWithTheEstimate) {
  // bad_alloc / length_error (exit 134) before.
  ExpectRefused("--replay 3000000000 --memory-limit 16G", "(networks and optimiser ");
  ExpectRefused("--replay 3000000000 --memory-limit 16G", "replay memory 167.64 GiB");
  ExpectRefused("--obs-delay 1000000 --memory-limit 16G", "--memory-limit: the request needs about");
  ExpectRefused("--obs-delay 2000000000", "--obs-delay 2000000000 and --action-delay 0: a total delay of 2000000000");
  // Hung before (a minibatch of 10^8 columns).
  ExpectRefused("--batch 100000000 --replay 100000000", "--batch 100000000: minibatch matrices of 256 x 100000000");
  ExpectRefused("--batch 512 --replay 100", "--batch 512 is larger than --replay 100");
  ExpectRefused("--memory-limit 1M", "but only 1.0 MiB is available");
  ExpectRefused("--memory-limit lots", "--memory-limit: 'lots' is not a positive size");
}

TEST_F(TrainInputCommandTest, NonFiniteAndOutOfRangeSettingsAreRefusedNamingTheOption) {
  ExpectRefused("--lr inf", "--lr: inf is not a finite positive number");
  ExpectRefused("--lr nan", "--lr: nan is not a finite positive number");
  ExpectRefused("--lr -0.1", "--lr: -0.1 is not a finite positive number");
  ExpectRefused("--alpha 0", "--alpha: 0 is not a finite positive number");
  ExpectRefused("--alpha inf", "--alpha: inf is not a finite positive number");
  ExpectRefused("--gamma 1.01", "--gamma: 1.01 is not in [0, 1]");
  ExpectRefused("--gamma nan", "--gamma: nan is not in [0, 1]");
  ExpectRefused("--polyak -1", "--polyak: -1 is not in [0, 1]");
  ExpectRefused("--actuator-noise nan", "--actuator-noise: nan is not a finite number >= 0");
  ExpectRefused("--actuator-noise inf", "--actuator-noise: inf is not a finite number >= 0");
  ExpectRefused("--actuator-noise -1", "--actuator-noise: -1 is not a finite number >= 0");
  ExpectRefused("--obs-delay -2", "--obs-delay: -2 is not >= 0");
  ExpectRefused("--steps 0", "--steps: 0 is not positive");
  ExpectRefused("--update-every 0", "--update-every: 0 is not positive");
  ExpectRefused("--eval-episodes 0", "--eval-episodes: 0 is not positive");
  ExpectRefused("--log-every -3", "--log-every: -3 is not positive");
  ExpectRefused("--batch 0", "--batch: 0 is not positive");
  ExpectRefused("--replay 0", "--replay: 0 is not positive");
  ExpectRefused("--start-actions sometimes", "--start-actions must be noop or random");
  // Integers: whole values only, in their type; a negative seed is not wrapped to 2^64 - 1.
  ExpectRefused("--seed -1", "--seed: -1 is not an integer in [0, 18446744073709551615]");
  ExpectRefused("--steps 1.5", "--steps: '1.5' is not a whole number");
  ExpectRefused("--obs-delay 3000000000", "--obs-delay: 3000000000 is not an integer in [-2147483648, 2147483647]");
  ExpectRefused("--lr fast", "--lr: 'fast' is not a number");
  // A polyak that is a tau, an alias given with its setting, a task of another version.
  ExpectRefused("--polyak 0.005", "--polyak: 0.005 is below 0.5, which looks like a tau");
  ExpectRefused("--tau 0.9", "--tau: 0.9 is above 0.5: it is the share of the online network mixed into the target");
  ExpectRefused("--tau 2", "--tau: 2 is not in [0, 1]");
  ExpectRefused("--tau 0.005 --polyak 0.995", "--tau and --polyak set the same setting: give one of them");
  ExpectRefused("--total-timesteps 100 --steps 100", "--total-timesteps and --steps set the same setting");
  ExpectRefused("--learning-starts 100 --update-after 100", "--learning-starts and --update-after set the same setting");
  ExpectRefused("--learning-starts 100 --warmup 100", "--learning-starts and --warmup set the same setting");
  ExpectRefused("--batch-size 512 --buffer-size 100", "--batch 512 is larger than --replay 100");
  ExpectRefused("--env Hopper-v5", "--env: 'Hopper-v5' is not the task here");
  ExpectRefused("--actor-lr 0", "--actor-lr: 0 is not a finite positive number");
  ExpectRefused("--target-entropy nan", "--target-entropy: nan is not a finite number (or auto)");
  ExpectRefused("--critic-lr nan", "--critic-lr: nan is not a finite positive number (or lr)");
}

// The names RL users know give the same run as the project's own: the same config.json and
// the same curve, bit for bit (--tau 0.005 is the default --polyak 0.995).
TEST_F(TrainInputCommandTest, AliasesAndGymnasiumIdsGiveTheSameRunAsTheProjectsNames) {
  const std::filesystem::path mine = TempPath("names"), theirs = TempPath("aliases");
  std::filesystem::remove_all(mine);
  std::filesystem::remove_all(theirs);
  const std::string common = " --obs-delay 1 --eval-every 50 --eval-episodes 1 --hidden 8 --update-every 10 --quiet";
  CliRun r = Cli("train --env cartpole --steps 100 --warmup 20 --update-after 20 --batch 8 --replay 200 --polyak 0.995" +
                 common + " --out " + mine.string());
  ASSERT_EQ(r.status, 0) << r.output;
  r = Cli("train --env CartPole-v1 --total-timesteps 1e2 --learning-starts 20 --batch-size 8 --buffer-size 2e2 --tau 0.005"
          " --actor-lr 0.0003 --critic-lr 3e-4 --alpha-lr lr --target-entropy auto" + common + " --out " + theirs.string());
  ASSERT_EQ(r.status, 0) << r.output;
  auto read = [](const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  };
  for (const char* file : {"eval.csv", "losses.csv", "checkpoint/actor.bin", "checkpoint/critic1.bin"})
    EXPECT_EQ(read(mine / file), read(theirs / file)) << file;
  nlohmann::json a = nlohmann::json::parse(read(mine / "config.json")), b = nlohmann::json::parse(read(theirs / "config.json"));
  EXPECT_EQ(b.at("env"), "cartpole");
  EXPECT_EQ(b.at("steps"), 100);
  EXPECT_EQ(b.at("polyak").dump(), "0.995");
  for (const char* key : {"command_line", "start_time"}) {  // what differs between two runs by design
    a.erase(key);
    b.erase(key);
  }
  EXPECT_EQ(a, b);
  // --resume compares the canonical name and the aliases' settings too.
  dir_ = theirs;
  r = Resume("--env cartpole-V1 --total-timesteps 150 --learning-starts 20 --tau 0.005");
  EXPECT_EQ(r.status, 0) << r.output;
  r = Resume("--learning-starts 30");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--warmup 30 differs from the run's 20"), std::string::npos) << r.output;
  std::filesystem::remove_all(mine);
}

TEST_F(TrainInputCommandTest, StrayWordsAreRefusedByEveryCommandWithoutPositionals) {
  ExpectRefused("pendulum", "unexpected argument 'pendulum'");
  ExpectRefused("--steps 10 20", "unexpected argument '20'");
  for (const std::string command : {"verify --delay 2 3", "learn --delay 1 extra", "sweep stray"}) {
    const CliRun r = Cli(command);
    EXPECT_EQ(r.status, 2) << command << ": " << r.output;
    EXPECT_NE(r.output.find("unexpected argument '"), std::string::npos) << command << ": " << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
  }
}

// Issue 29: a run folder whose name is not UTF-8 is refused up front (exit 2, no folder, no
// lock), since the run's records are JSON; before, the run failed with nlohmann's type_error
// 316 after making the folder. Empty values are refused like any bad value.
TEST_F(TrainInputCommandTest, NamesThatJsonCannotHoldAndEmptyValuesAreRefusedUpFront) {
  bpql::testing::ExpectTrainRefused("--steps 100 --quiet", "is not valid UTF-8", TempPath("latin1-\xe9t\xe9"));
  ExpectRefused("--model bad\xff.xml --env Hopper", "bad\\xff.xml: the name is not valid UTF-8");
  for (const std::string option : {"--obs-delay-dist", "--threads", "--memory-limit", "--env", "--seeds"})
    ExpectRefused(option + " ''", option + ": the value is empty");
}

TEST_F(TrainInputCommandTest, ResumeRefusesSettingsThatDifferFromTheRunsNamingBothValues) {
  MakeRun();
  CliRun r = Resume("--env HalfCheetah");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--env \"HalfCheetah\" differs from the run's \"cartpole\""), std::string::npos) << r.output;
  EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
  r = Resume("--out /tmp/elsewhere");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--out /tmp/elsewhere is not the run folder"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists("/tmp/elsewhere"));
  r = Resume("--lr 0.001");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--lr 0.001 differs from the run's 0.0003 ("), std::string::npos) << r.output;
  r = Resume("--hidden 16");
  EXPECT_NE(r.output.find("--hidden [16] differs from the run's [8]"), std::string::npos) << r.output;
  r = Resume("extra");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("unexpected argument 'extra'"), std::string::npos) << r.output;
  // Equal values, and the options that are not settings of the run, are accepted.
  r = Resume("--env cartpole --obs-delay 1 --hidden 8 --lr 0.0003 --out " + dir_.string() +
             " --steps 150 --threads 2 --memory-limit 4G");
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("at step 150"), std::string::npos) << r.output;
  r = Resume("--steps 200 --memory-limit 1K");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("but only 1.0 KiB is available"), std::string::npos) << r.output;
}

TEST_F(TrainInputCommandTest, ResumeChecksConfigJsonFieldsForTypeRangeAndFiniteness) {
  MakeRun();
  struct Case {
    const char* key;
    nlohmann::json value;
    const char* expected;
  };
  const Case cases[] = {
      {"obs_delay", 3000000000LL, "key 'obs_delay': 3000000000 is not an integer in [-2147483648, 2147483647]"},
      {"batch_size", 2.5, "key 'batch_size': 2.5 is not an integer"},
      {"lr", 1e300, "key 'lr': 1e+300 is not a finite number that fits a float"},
      {"lr", -1.0, "--lr: -1 is not a finite positive number"},
      {"gamma", "high", "key 'gamma': \"high\" is not a number"},
      {"hidden", nlohmann::json::array({8, 0}), "key 'hidden': 0 is not a positive layer size"},
      {"hidden", nlohmann::json::array({46341, 46341}), "--hidden 46341,46341: "},
      {"replay_capacity", 3000000000000LL, "needs about"},
      {"start_actions", "sometimes", "key 'start_actions': 'sometimes' is not noop or random"},
      {"seed", -1, "key 'seed': -1 is not an integer in [0, 18446744073709551615]"},
  };
  for (const Case& k : cases) {
    nlohmann::json j = config_;
    j[k.key] = k.value;
    WriteConfig(j);
    const CliRun r = Resume("");
    EXPECT_EQ(r.status, 2) << k.key << ": " << r.output;
    EXPECT_NE(r.output.find(k.expected), std::string::npos) << k.key << ": " << r.output;
    EXPECT_NE(r.output.find("config.json"), std::string::npos) << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
  }
  nlohmann::json j = config_;
  j.erase("lr");
  WriteConfig(j);
  EXPECT_NE(Resume("").output.find("key 'lr' is missing"), std::string::npos);
}

// The options of `bpql train --help` are the table's (bpql/deep/training/train_options.hpp),
// plus --help, --resume and the experiment's --seeds and --jobs (train_command_seeds.cpp), each
// with the table's default where it shows one.
TEST(TrainOptionsCommandTest, HelpListsExactlyTheTablesOptionsWithTheirDefaults) {
  const CliRun r = Cli("train --help");
  ASSERT_EQ(r.status, 0) << r.output;
  std::set<std::string> listed;
  std::istringstream lines(r.output);
  for (std::string line; std::getline(lines, line);) {
    const std::size_t at = line.find("--");
    if (line.rfind("  -", 0) != 0 || at == std::string::npos) continue;
    const std::size_t end = line.find_first_of(" ]", at);
    listed.insert(line.substr(at + 2, end - at - 2));
  }
  std::set<std::string> table = {"help", "resume", "seeds", "jobs"};
  for (const bpql::deep::TrainAlias& a : bpql::deep::TrainAliases()) table.insert(a.name);
  const bpql::deep::TrainConfig defaults;
  for (const bpql::deep::TrainOption& o : bpql::deep::TrainOptions()) {
    table.insert(o.name);
    if (o.show_default && o.form != bpql::deep::OptionForm::kSwitch) {
      EXPECT_NE(r.output.find(std::string("--") + o.name + " arg (=" + bpql::deep::OptionText(o, defaults) + ")"),
                std::string::npos)
          << o.name;
    }
  }
  EXPECT_EQ(listed, table);
  EXPECT_NE(r.output.find("--lr arg (=0.0003)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--threads arg (=1)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--actor-lr arg (=lr)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--target-entropy arg (=auto)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--tau arg "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--memory-limit SIZE"), std::string::npos) << r.output;
}

// An exception that escapes a command (here std::bad_alloc: the estimate is let through with
// --memory-limit, the address space is not) ends the run with one line and status 1, not
// std::terminate's abort (134). Not a ...CommandTest: a sanitizer build cannot run under a
// small address-space limit.
TEST(TrainMainTest, AnAllocationThatFailsEndsWithOutOfMemoryAndStatus1) {
  const std::filesystem::path out = TempPath("oom");
  std::filesystem::remove_all(out);
  const std::string command = "ulimit -v 1000000 && " + std::string(BPQL_CLI_PATH) +
                              " train --replay 40000000 --memory-limit 100G --quiet --out " + out.string() + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string output;
  char buffer[4096];
  while (std::fgets(buffer, sizeof buffer, pipe) != nullptr) output += buffer;
  const int raw = pclose(pipe);
  ASSERT_TRUE(WIFEXITED(raw)) << output;
  EXPECT_EQ(WEXITSTATUS(raw), 1) << output;
  EXPECT_EQ(output, "bpql train: out of memory\n");
  EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace
