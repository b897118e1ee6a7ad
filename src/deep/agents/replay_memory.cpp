#include "bpql/deep/agents/replay_memory.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <istream>
#include <ostream>

#include "bpql/deep/io/run_folder.hpp"
#include "bpql/deep/nn/parallel.hpp"

namespace bpql::deep {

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
    actor_.col(i) = Eigen::Map<const Eigen::VectorXf>(actor_state, actor_dim_);
    next_actor_.col(i) = Eigen::Map<const Eigen::VectorXf>(next_actor_state, actor_dim_);
  }
  if (critic_dim_ > 0) {
    critic_.col(i) = Eigen::Map<const Eigen::VectorXf>(critic_state, critic_dim_);
    next_critic_.col(i) = Eigen::Map<const Eigen::VectorXf>(next_critic_state, critic_dim_);
  }
  action_.col(i) = Eigen::Map<const Eigen::VectorXf>(action, act_dim_);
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
  const Eigen::Index half = UsableThreads(threads_) >= 2 ? n / 2 : 0;
  auto part = [&](int p) {
    const Eigen::Index begin = p == 0 ? 0 : half, end = p == 0 ? half : n;
    constexpr Eigen::Index kAhead = 12;
    auto prefetch = [this](Eigen::Index i) {
      auto column = [i](const Eigen::MatrixXf& m) {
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
  RunInTwoParts(threads_, part);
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
