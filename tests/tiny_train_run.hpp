// The smallest training run the deep tests use: BPQL on Pendulum-v1 with an observation delay
// of 1, 600 agent steps, three evaluations of one episode (resume points after them), 16x16
// networks (about 0.1 s). Tests change what they are about on the copy they get.
#pragma once

#include <filesystem>

#include "bpql/deep/training/trainer.hpp"

namespace bpql::testing {

inline deep::TrainConfig TinyTrainRun(const std::filesystem::path& dir) {
  deep::TrainConfig c;
  c.env = "pendulum";
  c.agent.algorithm = deep::Algorithm::kBpql;
  c.obs_delay = 1;
  c.steps = 600;
  c.seed = 0;
  c.warmup_steps = 100;
  c.update_after = 100;
  c.update_every = 50;
  c.eval_every = 200;
  c.eval_episodes = 1;
  c.log_every = 100;
  c.agent.hidden = {16, 16};
  c.agent.model_hidden = {64, 64};
  c.agent.batch_size = 32;
  c.agent.replay_capacity = 10000;
  c.run_dir = dir.string();
  return c;
}

}  // namespace bpql::testing
