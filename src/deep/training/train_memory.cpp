#include "bpql/deep/training/train_memory.hpp"

#include <algorithm>
#include <limits>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "agents/agent_algorithm.hpp"
#include "bpql/deep/nn/mlp.hpp"
#include "bpql/support/file_io.hpp"

namespace bpql::deep {

namespace {

constexpr std::uint64_t kMax = std::numeric_limits<std::uint64_t>::max();
constexpr std::int64_t kIntMax = std::numeric_limits<int>::max();

// Saturating 64-bit counts: once a product or sum passes 2^64 it stays at 2^64 - 1 and the
// flag is set, so an absurd request reads as "too large", never as a small wrapped number.
class Counter {
 public:
  std::uint64_t Mul(std::uint64_t a, std::uint64_t b) {
    std::uint64_t r;
    if (__builtin_mul_overflow(a, b, &r)) return Saturate();
    return r;
  }
  std::uint64_t Mul(std::uint64_t a, std::uint64_t b, std::uint64_t c) { return Mul(Mul(a, b), c); }
  std::uint64_t Add(std::uint64_t a, std::uint64_t b) {
    std::uint64_t r;
    if (__builtin_add_overflow(a, b, &r)) return Saturate();
    return r;
  }
  bool overflow() const { return overflow_; }

 private:
  std::uint64_t Saturate() {
    overflow_ = true;
    return kMax;
  }
  bool overflow_ = false;
};


// Floats of one MlpCache for `batch` columns: the input copy and every layer's output
// (acts_), every layer's delta (deltas_), and the ones vector.
std::uint64_t CacheFloats(Counter& n, const std::vector<int>& sizes, std::uint64_t batch) {
  std::uint64_t rows = 1;  // ones_
  for (std::size_t i = 0; i < sizes.size(); ++i)
    rows = n.Add(rows, static_cast<std::uint64_t>(sizes[i]) * (i == 0 ? 1 : 2));
  return n.Mul(rows, batch);
}

std::uint64_t RoundUp(std::uint64_t v, std::uint64_t to) { return (v + to - 1) / to * to; }

std::string DelayOptions(const TrainConfig& c) {
  if (!c.obs_delay_dist.empty())
    return fmt::format("--obs-delay-dist {} (D = {}) and --action-delay {}", PrintableText(c.obs_delay_dist),
                       ObservationDelay(c), c.action_delay);
  return fmt::format("--obs-delay {} and --action-delay {}", c.obs_delay, c.action_delay);
}

// The floats of the minibatch and one-sample caches and the update's buffers: the SAC agent's
// (sac_core.cpp, continuous_sac.cpp, discrete_sac.cpp) and what the algorithm adds.
std::uint64_t ActivationFloats(Counter& cnt, bool discrete, const std::vector<int>& actor, const std::vector<int>& critic,
                               const AgentAlgorithm::AddedMemory& added, int a_in, std::uint64_t a, std::uint64_t ub) {
  std::uint64_t floats = 0;
  const std::uint64_t actor_caches = discrete ? 1 : 2;  // the discrete agent needs no next-actor pass
  floats = cnt.Add(floats, cnt.Mul(actor_caches, CacheFloats(cnt, actor, ub)));
  floats = cnt.Add(floats, cnt.Mul(4, CacheFloats(cnt, critic, ub)));
  floats = cnt.Add(floats, CacheFloats(cnt, actor, 1));
  const std::uint64_t ci = static_cast<std::uint64_t>(critic[0]);
  if (discrete) {
    // p, log_p, g, d_q1, d_q2, d_logits (K x batch), target, taken (ints); one-sample p, log_p.
    floats = cnt.Add(floats, cnt.Mul(6 * a + 2, ub));
    floats = cnt.Add(floats, 2 * a + static_cast<std::uint64_t>(a_in));
  } else {
    // critic_in, d_in1, d_in2 ((critic input) x batch); noise, next_noise, t, d_t (A x batch);
    // d_actor_out (2A x batch); log_prob, target, d_q1, d_q2, d_log_prob (batch).
    floats = cnt.Add(floats, cnt.Mul(3 * ci + 6 * a + 5, ub));
    floats = cnt.Add(floats, 2 * a + 1 + static_cast<std::uint64_t>(a_in));
  }
  // What the algorithm adds (its own file says: AgentAlgorithm::Added).
  for (const auto& sizes : added.batch_caches) floats = cnt.Add(floats, CacheFloats(cnt, sizes, ub));
  for (const auto& sizes : added.single_caches) floats = cnt.Add(floats, CacheFloats(cnt, sizes, 1));
  floats = cnt.Add(floats, cnt.Add(cnt.Mul(added.floats_per_column, ub), added.floats));
  return floats;
}

// The delay buffers, twice: the training environment and the one each evaluation builds
// (a: the agent's action width).
std::uint64_t DelayBufferBytes(Counter& cnt, const TrainConfig& c, int obs_delay, std::int64_t d, std::int64_t obs,
                               std::int64_t env_a, std::int64_t aug, std::uint64_t a) {
  constexpr std::uint64_t kFloat = sizeof(float), kDouble = sizeof(double);
  const std::uint64_t ud = static_cast<std::uint64_t>(d), uo = static_cast<std::uint64_t>(obs),
                      ue = static_cast<std::uint64_t>(env_a), uaug = static_cast<std::uint64_t>(aug);
  const std::uint64_t slots = static_cast<std::uint64_t>(obs_delay) + 1;
  std::uint64_t one = 0;
  // DelayedEnvironment: no-op and applied action, action pipe, packets (observation, reward,
  // two flags), delivered observation.
  one = cnt.Add(one, kDouble * (2 * ue + static_cast<std::uint64_t>(c.action_delay) * ue + slots * (uo + 1) + uo) +
                         2 * slots);
  // TemporaryBuffer: state ring, action ring, current / m / m+1 augmented states.
  one = cnt.Add(one, kFloat * ((ud + 2) * uo + (2 * ud + 1) * a + 3 * uaug));
  // EpisodeStarter's start actions in agent and environment units; the trainer's action and
  // observation vectors.
  one = cnt.Add(one, kFloat * std::max<std::uint64_t>(1, ud * a) + kDouble * std::max<std::uint64_t>(1, ud * ue) +
                         kFloat * (2 * a + 2 * uo) + kDouble * ue);
  std::uint64_t bytes = cnt.Mul(2, one);
  // RandomDelayEnvironment (training only; evaluations use the constant delay D): packets in
  // flight and received (observation, reward, delay, index, arrival, flags) and the arrival
  // lists, on top of its sender's buffers counted above.
  if (!c.obs_delay_dist.empty()) bytes = cnt.Add(bytes, cnt.Mul(2 * kDouble, slots, uo + 6));
  return bytes;
}

}  // namespace

std::uint64_t TrainMemory::total() const {
  Counter n;
  return n.Add(n.Add(n.Add(networks, activations), scratch), n.Add(replay, delay));
}

MemoryEstimate TrainMemory::ToEstimate() const {
  MemoryEstimate e;
  e.bytes = total();
  e.breakdown = fmt::format("networks and optimiser {}, minibatch activations {}, per-thread scratch {}, replay memory {}, "
                            "delay buffers {}",
                            FormatBytes(networks), FormatBytes(activations), FormatBytes(scratch), FormatBytes(replay),
                            FormatBytes(delay));
  return e;
}

Status EstimateTrainMemory(const TrainConfig& c, const TrainShape& shape, TrainMemory* memory) {
  *memory = TrainMemory();
  const AgentConfig& ac = c.agent;
  const Algorithm algo = ac.algorithm;
  const std::int64_t obs = shape.obs_dim, width = shape.act_width, env_a = shape.env_action_dim;
  const int obs_delay = ObservationDelay(c);  // --obs-delay, or D of --obs-delay-dist
  const std::int64_t d = static_cast<std::int64_t>(obs_delay) + c.action_delay;  // both in [0, INT_MAX]
  const std::int64_t b = ac.batch_size;

  // Index arithmetic of the delay buffers (delay.cpp, trainer.cpp) is int: the augmented state
  // obs + d * width, the action ring (2d + 1) * width, the starters' d * width, the action pipe
  // d_a * env_a and the packet ring (d_o + 1) * obs must all stay below 2^31.
  // Each product is formed only once its first factor is known to be below 2^31 (so below 2^62).
  const bool fits = 2 * d + 1 <= kIntMax && (2 * d + 1) * std::max(width, env_a) <= kIntMax &&
                    obs + d * width <= kIntMax && (static_cast<std::int64_t>(obs_delay) + 1) * obs <= kIntMax;
  if (!fits)
    return Status::InvalidArgument(fmt::format("{}: a total delay of {} makes buffers of more than {} values (an int index)",
                                               DelayOptions(c), d, kIntMax));
  const std::int64_t aug = obs + d * width;

  // The algorithm states what its networks see and what it adds (agent_algorithm.hpp): the
  // agent's configuration with the run's dimensions (the auxiliary delay n <= d, so within
  // aug's bound).
  const std::unique_ptr<AgentAlgorithm> algorithm = MakeAgentAlgorithm(algo);
  if (algorithm == nullptr) return Status::InvalidArgument("--algo: unknown algorithm");
  AgentConfig dims = ac;
  dims.obs_dim = shape.obs_dim;
  dims.act_dim = shape.act_width;
  dims.discrete = shape.discrete;
  dims.delay = static_cast<int>(d);
  dims.aux_delay = static_cast<int>(std::clamp<std::int64_t>(ac.aux_delay, 0, d));
  const AgentAlgorithm::Slots replay_slots = algorithm->ReplayDims(dims);
  const bool augmented_replay = replay_slots.augmented > 0;
  const std::int64_t actor_in = ViewDim(algorithm->actor_view(), dims);
  const std::int64_t critic_state = ViewDim(algorithm->critic_view(), dims);
  if ((augmented_replay ? aug : actor_in) > Mlp::kMaxLayerSize ||
      critic_state + (shape.discrete ? 0 : width) > Mlp::kMaxLayerSize)
    return Status::InvalidArgument(fmt::format("{}: the augmented state of {} values is wider than the {} a network input may have",
                                               DelayOptions(c), aug, Mlp::kMaxLayerSize));
  const int a_in = static_cast<int>(actor_in), c_in = static_cast<int>(critic_state), k = shape.act_width;
  const std::vector<int> actor = shape.discrete ? Mlp::LayerSizes(a_in, ac.hidden, k) : Mlp::LayerSizes(a_in, ac.hidden, 2 * k);
  const std::vector<int> critic = shape.discrete ? Mlp::LayerSizes(c_in, ac.hidden, k) : Mlp::LayerSizes(c_in + k, ac.hidden, 1);
  const AgentAlgorithm::AddedMemory added = algorithm->Added(dims);  // its inputs are below kMaxLayerSize (above)
  auto hidden_text = [](const std::vector<int>& h) {
    std::string t;
    for (int v : h) {
      if (!t.empty()) t += ',';
      t += std::to_string(v);
    }
    return t;
  };
  for (const auto* net : {&actor, &critic}) {
    const Status s = Mlp::CheckSizes(*net);
    if (!s.ok()) return Status::InvalidArgument(fmt::format("--hidden {}: {}", hidden_text(ac.hidden), s.message()));
  }
  if (!added.network.empty()) {
    const Status s = Mlp::CheckSizes(added.network);
    if (!s.ok())
      return Status::InvalidArgument(fmt::format("{} {}: {}", added.model_hidden ? "--model-hidden" : "--hidden",
                                                 hidden_text(added.model_hidden ? ac.model_hidden : ac.hidden), s.message()));
  }
  // Every matrix of a minibatch is (width x batch); the products index them with int.
  std::int64_t widest = augmented_replay ? aug : obs;  // the replay minibatch's rows
  for (const auto* net : {&actor, &critic, &added.network})
    for (int v : *net) widest = std::max<std::int64_t>(widest, v);
  if (widest * b > kIntMax)  // widest <= 2^31, b < 2^31: no wrap in 64 bits
    return Status::InvalidArgument(fmt::format("--batch {}: minibatch matrices of {} x {} values are more than {} (an int index)",
                                               b, widest, b, kIntMax));

  Counter cnt;
  constexpr std::uint64_t kFloat = sizeof(float);
  const std::uint64_t ub = static_cast<std::uint64_t>(b);
  const std::uint64_t pa = static_cast<std::uint64_t>(Mlp::CountParams(actor));
  const std::uint64_t pq = static_cast<std::uint64_t>(Mlp::CountParams(critic));
  const std::uint64_t pm = added.network.empty() ? 0 : static_cast<std::uint64_t>(Mlp::CountParams(added.network));
  // Actor: parameters, gradient, Adam m and v. Each critic: those and a target copy. The
  // algorithm's network (Delayed-SAC's model, VDPO's delayed actor): as the actor. Plus the
  // temperature and its optimiser.
  memory->networks = cnt.Mul(kFloat, 4 * pa + 10 * pq + 4 * pm + 4);  // each < 2^31: no wrap

  const std::uint64_t a = static_cast<std::uint64_t>(k);
  const std::uint64_t floats = ActivationFloats(cnt, shape.discrete, actor, critic, added, a_in, a, ub);
  // Plus malloc's chunk headers and Eigen's alignment padding, about 64 bytes for each of the
  // hundred or so buffers above, and the agent objects themselves.
  constexpr std::uint64_t kBookkeeping = 16 << 10;
  memory->activations = cnt.Add(cnt.Mul(kFloat, floats), kBookkeeping);

  // Per-thread scratch (two threads at most). Sampling (policy.cpp, continuous agents):
  // SampleSquashedGaussian's 2 A batch and FillNormal's four arrays of A batch / 2. Matrix
  // products: gemm.cpp's packed blocks of A (mc x kc) and B (nc x kc), and as much again for
  // Eigen's own blocking buffers.
  const std::uint64_t w = static_cast<std::uint64_t>(widest), kdim = std::max(w, ub);
  const std::uint64_t kc = std::min<std::uint64_t>(256, kdim), mc = RoundUp(std::min<std::uint64_t>(256, w), 32),
                      nc = RoundUp(std::min<std::uint64_t>(516, kdim), 12);
  const std::uint64_t sampling = shape.discrete ? 0 : cnt.Mul(4 * a + 2, ub);
  memory->scratch = cnt.Mul(kFloat, cnt.Add(cnt.Mul(2, sampling), 2 * 2 * (mc + nc) * kc));

  // Replay memory (delay.cpp): per entry actor state and next actor state (the augmented
  // state, for bpql, augmented-sac, ad-sac and vdpo), critic state and next critic state (the
  // observation; ad-sac's n-delayed augmented state; none for augmented-sac), the action, the
  // reward and the terminal flag; the minibatch
  // holds the same per column plus the drawn index.
  const std::uint64_t ar = static_cast<std::uint64_t>(replay_slots.augmented),
                      cr = static_cast<std::uint64_t>(replay_slots.state);
  const std::uint64_t entry = 2 * ar + 2 * cr + a + 2;
  memory->replay = cnt.Add(cnt.Mul(kFloat, entry, static_cast<std::uint64_t>(ac.replay_capacity)),
                           cnt.Mul(kFloat * entry + sizeof(long), ub));

  memory->delay = DelayBufferBytes(cnt, c, obs_delay, d, obs, env_a, aug, a);
  memory->overflow = cnt.overflow();
  return Status::Ok();
}

}  // namespace bpql::deep
