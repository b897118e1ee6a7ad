#include "bpql/deep/agents/delay.hpp"
#include "bpql/deep/nn/parallel.hpp"
#include "bpql/deep/io/run_folder.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>

namespace bpql::deep {

// ---- DelayedEnvironment ----------------------------------------------------------------
DelayedEnvironment::DelayedEnvironment(Environment* inner, int observation_delay, int action_delay)
    : inner_(inner),
      obs_delay_(observation_delay),
      act_delay_(action_delay),
      obs_dim_(inner->observation_dim()),
      act_dim_(inner->action_dim()),
      noop_(inner->NoOpAction()),
      applied_(static_cast<std::size_t>(act_dim_)),
      action_pipe_(static_cast<std::size_t>(action_delay * act_dim_)),
      packet_slots_(observation_delay + 1) {
  packet_obs_.resize(static_cast<std::size_t>(packet_slots_ * obs_dim_));
  packet_reward_.resize(static_cast<std::size_t>(packet_slots_));
  packet_terminated_.resize(static_cast<std::size_t>(packet_slots_));
  packet_truncated_.resize(static_cast<std::size_t>(packet_slots_));
  delivered_obs_.resize(static_cast<std::size_t>(obs_dim_));
}

void DelayedEnvironment::Apply(const double* agent_action) {
  // The action pipe turns the agent's action into the one due now.
  if (act_delay_ == 0) {
    std::copy(agent_action, agent_action + act_dim_, applied_.begin());
  } else {
    double* slot = action_pipe_.data() + action_head_ * act_dim_;
    std::copy(slot, slot + act_dim_, applied_.begin());
    std::copy(agent_action, agent_action + act_dim_, slot);
    action_head_ = (action_head_ + 1) % act_delay_;
  }
  if (inner_done_) return;  // the true episode is over: nothing more to feed back
  const int tail = (packet_head_ + packet_count_) % packet_slots_;
  const StepResult r = inner_->Step(applied_.data(), packet_obs_.data() + tail * obs_dim_);
  packet_reward_[tail] = r.reward;
  packet_terminated_[tail] = r.terminated;
  packet_truncated_[tail] = r.truncated;
  ++packet_count_;
  ++inner_steps_;
  true_return_ += r.reward;
  inner_done_ = r.terminated || r.truncated;
}

const double* DelayedEnvironment::Reset(std::uint64_t seed, const double* start_actions) {
  inner_done_ = false;
  inner_steps_ = 0;
  true_return_ = 0.0;
  action_head_ = 0;
  for (int i = 0; i < act_delay_; ++i) {
    const double* c = start_actions != nullptr ? start_actions + i * act_dim_ : noop_.data();
    std::copy(c, c + act_dim_, action_pipe_.begin() + i * act_dim_);
  }
  packet_head_ = 0;
  packet_count_ = 1;
  inner_->Reset(seed, packet_obs_.data());
  for (int i = 0; i < obs_delay_; ++i)  // blind steps
    Apply(start_actions != nullptr ? start_actions + (act_delay_ + i) * act_dim_ : noop_.data());
  // Deliver y_0.
  std::copy(packet_obs_.begin(), packet_obs_.begin() + obs_dim_, delivered_obs_.begin());
  packet_head_ = (packet_head_ + 1) % packet_slots_;
  --packet_count_;
  return delivered_obs_.data();
}

DelayedFeedback DelayedEnvironment::Step(const double* action) {
  Apply(action);
  DelayedFeedback f;
  // packet_count_ > 0 holds while the agent's episode runs: each step adds one packet until
  // the true episode ends, and that last packet carries the done flag.
  const int h = packet_head_;
  std::copy(packet_obs_.begin() + h * obs_dim_, packet_obs_.begin() + (h + 1) * obs_dim_, delivered_obs_.begin());
  f.observation = delivered_obs_.data();
  f.reward = packet_reward_[h];
  f.terminated = packet_terminated_[h] != 0;
  f.truncated = packet_truncated_[h] != 0;
  packet_head_ = (packet_head_ + 1) % packet_slots_;
  --packet_count_;
  return f;
}

// ---- TemporaryBuffer -------------------------------------------------------------------
TemporaryBuffer::TemporaryBuffer(int obs_dim, int act_dim, int delay)
    : obs_dim_(obs_dim),
      act_dim_(act_dim),
      delay_(delay),
      state_slots_(delay + 2),
      action_slots_(2 * delay + 1),
      states_(static_cast<std::size_t>(state_slots_ * obs_dim)),
      actions_(static_cast<std::size_t>(action_slots_ * act_dim)),
      current_(static_cast<std::size_t>(obs_dim + delay * act_dim)),
      aug_m_(current_.size()),
      aug_next_(current_.size()) {}

void TemporaryBuffer::BuildAugmented(long m, float* out) const {
  std::copy(StateAt(m - delay_), StateAt(m - delay_) + obs_dim_, out);
  for (int i = 0; i < delay_; ++i) {
    const float* a = ActionAt(m - delay_ + i);
    std::copy(a, a + act_dim_, out + obs_dim_ + i * act_dim_);
  }
}

void TemporaryBuffer::Reset(const double* first_observation, const float* noop_action) {
  num_states_ = 0;
  num_actions_ = 0;
  float* y0 = states_.data();
  for (int i = 0; i < obs_dim_; ++i) y0[i] = static_cast<float>(first_observation[i]);
  num_states_ = 1;
  for (int k = 0; k < delay_; ++k)
    std::copy(noop_action, noop_action + act_dim_, actions_.data() + (k % action_slots_) * act_dim_);
  num_actions_ = delay_;
  // s̄_d = (y_0, c_0, ..., c_{d-1}).
  BuildAugmented(delay_, current_.data());
}

void TemporaryBuffer::ResetWithStartActions(const double* first_observation, const float* start_actions) {
  Reset(first_observation, start_actions);  // c_0 for now; the rest below
  for (int k = 0; k < delay_; ++k)
    std::copy(start_actions + k * act_dim_, start_actions + (k + 1) * act_dim_,
              actions_.data() + (k % action_slots_) * act_dim_);
  BuildAugmented(delay_, current_.data());
}

bool TemporaryBuffer::Push(const float* action, const double* observation, double reward, bool terminated) {
  const long j = num_actions_;  // index of the action just chosen
  std::copy(action, action + act_dim_, actions_.data() + (j % action_slots_) * act_dim_);
  ++num_actions_;
  const long m = j - delay_;  // the transition whose feedback arrived: y_{m+1}
  float* y = states_.data() + ((m + 1) % state_slots_) * obs_dim_;
  for (int i = 0; i < obs_dim_; ++i) y[i] = static_cast<float>(observation[i]);
  ++num_states_;
  BuildAugmented(j + 1, current_.data());
  if (m < delay_) return false;  // s̄_m would reach before y_0 (Algorithm 1 stores for t > 2d)
  BuildAugmented(m, aug_m_.data());
  BuildAugmented(m + 1, aug_next_.data());
  transition_.augmented_state = aug_m_.data();
  transition_.state = StateAt(m);
  transition_.action = ActionAt(m);
  transition_.reward = static_cast<float>(reward);
  transition_.next_augmented_state = aug_next_.data();
  transition_.next_state = StateAt(m + 1);
  transition_.terminated = terminated;
  return true;
}

// ---- ReplayMemory ----------------------------------------------------------------------
ReplayMemory::ReplayMemory(int actor_state_dim, int critic_state_dim, int act_dim, long capacity)
    : actor_dim_(actor_state_dim),
      critic_dim_(critic_state_dim),
      act_dim_(act_dim),
      capacity_(capacity),
      actor_(actor_state_dim, capacity),
      critic_(critic_state_dim, capacity),
      action_(act_dim, capacity),
      next_actor_(actor_state_dim, capacity),
      next_critic_(critic_state_dim, capacity),
      reward_(capacity),
      not_terminated_(capacity) {}

void ReplayMemory::Add(const float* actor_state, const float* critic_state, const float* action, float reward,
                       bool terminated, const float* next_actor_state, const float* next_critic_state) {
  const Eigen::Index i = next_;
  if (actor_dim_ > 0) {
    actor_.col(i) = Eigen::Map<const Vector>(actor_state, actor_dim_);
    next_actor_.col(i) = Eigen::Map<const Vector>(next_actor_state, actor_dim_);
  }
  if (critic_dim_ > 0) {
    critic_.col(i) = Eigen::Map<const Vector>(critic_state, critic_dim_);
    next_critic_.col(i) = Eigen::Map<const Vector>(next_critic_state, critic_dim_);
  }
  action_.col(i) = Eigen::Map<const Vector>(action, act_dim_);
  reward_[i] = reward;
  not_terminated_[i] = terminated ? 0.0f : 1.0f;
  next_ = (next_ + 1) % capacity_;
  size_ = std::min(size_ + 1, capacity_);
}

void ReplayMemory::MakeBatch(int n, Batch* batch) const {
  batch->actor_state.resize(actor_dim_, n);
  batch->critic_state.resize(critic_dim_, n);
  batch->action.resize(act_dim_, n);
  batch->next_actor_state.resize(actor_dim_, n);
  batch->next_critic_state.resize(critic_dim_, n);
  batch->reward.resize(n);
  batch->not_terminated.resize(n);
  batch->drawn.resize(static_cast<std::size_t>(n));
}

void ReplayMemory::Sample(Rng& rng, Batch* batch) const {
  const Eigen::Index n = batch->action.cols();
  // The draws come first, serially (the stream is the same on any thread count); the copies
  // are random reads across the whole memory, so two threads take half the columns each and
  // each prefetches a few entries ahead.
  for (Eigen::Index b = 0; b < n; ++b)
    batch->drawn[static_cast<std::size_t>(b)] = static_cast<long>(rng.UniformInt(static_cast<std::uint64_t>(size_)));
  const Eigen::Index half = MlpThreads() >= 2 ? n / 2 : 0;
  auto part = [&](int p) {
    const Eigen::Index begin = p == 0 ? 0 : half, end = p == 0 ? half : n;
    constexpr Eigen::Index kAhead = 12;
    auto prefetch = [this](Eigen::Index i) {
      auto column = [i](const Matrix& m) {
        for (Eigen::Index r = 0; r < m.rows(); r += 16) __builtin_prefetch(m.data() + i * m.rows() + r);
      };
      column(actor_);
      column(next_actor_);
      column(critic_);
      column(next_critic_);
      column(action_);
    };
    for (Eigen::Index b = begin; b < std::min(end, begin + kAhead); ++b) prefetch(batch->drawn[static_cast<std::size_t>(b)]);
    for (Eigen::Index b = begin; b < end; ++b) {
      if (b + kAhead < end) prefetch(batch->drawn[static_cast<std::size_t>(b + kAhead)]);
      const Eigen::Index i = batch->drawn[static_cast<std::size_t>(b)];
      if (actor_dim_ > 0) {
        batch->actor_state.col(b) = actor_.col(i);
        batch->next_actor_state.col(b) = next_actor_.col(i);
      }
      if (critic_dim_ > 0) {
        batch->critic_state.col(b) = critic_.col(i);
        batch->next_critic_state.col(b) = next_critic_.col(i);
      }
      batch->action.col(b) = action_.col(i);
      batch->reward[b] = reward_[i];
      batch->not_terminated[b] = not_terminated_[i];
    }
  };
  RunInTwoParts(part);
}

namespace {
constexpr char kReplayMagic[8] = {'B', 'P', 'Q', 'L', 'R', 'P', 'L', '1'};
}  // namespace

Status ReplayMemory::Save(const std::string& path) const {
  return WriteChecksummedFile(path, [this](std::ostream& out) {
    out.write(kReplayMagic, 8);
    const std::int64_t header[6] = {actor_dim_, critic_dim_, act_dim_, capacity_, size_, next_};
    out.write(reinterpret_cast<const char*>(header), sizeof header);
    auto put = [&](const float* data, Eigen::Index rows) {
      out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(sizeof(float) * rows * size_));
    };
    put(actor_.data(), actor_dim_);
    put(critic_.data(), critic_dim_);
    put(action_.data(), act_dim_);
    put(next_actor_.data(), actor_dim_);
    put(next_critic_.data(), critic_dim_);
    put(reward_.data(), 1);
    put(not_terminated_.data(), 1);
    return out ? Status::Ok() : Status::IoError("write failed");
  });
}

Status ReplayMemory::Load(const std::string& path) {
  return ReadChecksummedFile(path, [this](std::istream& in) {
    char magic[8];
    std::int64_t header[6];
    in.read(magic, 8);
    in.read(reinterpret_cast<char*>(header), sizeof header);
    if (!in || std::memcmp(magic, kReplayMagic, 8) != 0) return Status::InvalidArgument("not a replay file");
    if (header[0] != actor_dim_ || header[1] != critic_dim_ || header[2] != act_dim_ || header[3] != capacity_ ||
        header[4] < 0 || header[4] > capacity_ || header[5] < 0 || header[5] >= capacity_ ||
        (header[4] < capacity_ && header[5] != header[4]))
      return Status::InvalidArgument("dimensions, capacity or fill do not match this run");
    const long size = static_cast<long>(header[4]);
    auto get = [&](float* data, Eigen::Index rows) {
      in.read(reinterpret_cast<char*>(data), static_cast<std::streamsize>(sizeof(float) * rows * size));
      for (Eigen::Index i = 0; i < rows * size; ++i)
        if (!std::isfinite(data[i])) return false;
      return static_cast<bool>(in);
    };
    // The columns are read in place (no second copy of a large memory); a refused file
    // leaves the memory empty rather than half overwritten.
    const bool ok = get(actor_.data(), actor_dim_) && get(critic_.data(), critic_dim_) && get(action_.data(), act_dim_) &&
                    get(next_actor_.data(), actor_dim_) && get(next_critic_.data(), critic_dim_) &&
                    get(reward_.data(), 1) && get(not_terminated_.data(), 1);
    if (!ok) {
      size_ = 0;
      next_ = 0;
      return Status::InvalidArgument("truncated, or an entry is not finite");
    }
    size_ = size;
    next_ = static_cast<long>(header[5]);
    return Status::Ok();
  });
}

}  // namespace bpql::deep
