#include "bpql/deep/agents/random_delay.hpp"

#include <algorithm>
#include <charconv>
#include <cerrno>
#include <cmath>
#include <cstdlib>

#include <fmt/format.h>

#include "bpql/support/file_io.hpp"

namespace bpql::deep {

namespace {

// The channel generator's salt: an episode's delays never share a stream with anything else
// seeded by the episode's seed (its reset, its random start actions).
constexpr std::uint64_t kChannelSalt = 0xde1a70c4a22e1ULL;

std::vector<std::string> Split(const std::string& text, char sep) {
  std::vector<std::string> parts;
  std::size_t at = 0;
  while (true) {
    const std::size_t end = text.find(sep, at);
    parts.push_back(text.substr(at, end == std::string::npos ? std::string::npos : end - at));
    if (end == std::string::npos) return parts;
    at = end + 1;
  }
}

// A delay bound of uniform:LOW:HIGH: digits only, in 0..kMaxRandomDelay.
Status ParseBound(const char* which, const std::string& text, int* out) {
  const bool digits = !text.empty() && text.size() <= 6 &&
                      std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; });
  const long v = digits ? std::strtol(text.c_str(), nullptr, 10) : -1;
  if (!digits || v > kMaxRandomDelay)
    return Status::InvalidArgument(
        fmt::format("uniform: {} '{}' is not a whole number in 0..{}", which, PrintableText(text), kMaxRandomDelay));
  *out = static_cast<int>(v);
  return Status::Ok();
}

}  // namespace

bool DelayDistribution::point_mass() const {
  for (int k = 0; k < max_delay(); ++k)
    if (probs[static_cast<std::size_t>(k)] != 0.0) return false;
  return !probs.empty();
}

Status ParseDelayDistribution(const std::string& text, DelayDistribution* dist) {
  DelayDistribution d;
  const std::size_t colon = text.find(':');
  const std::string kind = text.substr(0, colon);
  const std::string rest = colon == std::string::npos ? std::string() : text.substr(colon + 1);
  if (colon != std::string::npos && kind == "uniform") {
    const std::vector<std::string> bounds = Split(rest, ':');
    if (bounds.size() != 2)
      return Status::InvalidArgument(
          fmt::format("uniform: '{}' is not LOW:HIGH (two whole numbers)", PrintableText(rest)));
    int low = 0, high = 0;
    BPQL_RETURN_IF_ERROR(ParseBound("LOW", bounds[0], &low));
    BPQL_RETURN_IF_ERROR(ParseBound("HIGH", bounds[1], &high));
    if (low > high) return Status::InvalidArgument(fmt::format("uniform: LOW {} is above HIGH {}", low, high));
    d.probs.assign(static_cast<std::size_t>(high) + 1, 0.0);
    for (int k = low; k <= high; ++k) d.probs[static_cast<std::size_t>(k)] = 1.0 / static_cast<double>(high - low + 1);
    d.uniform_low = low;
  } else if (colon != std::string::npos && kind == "probs") {
    const std::vector<std::string> entries = Split(rest, ',');
    if (entries.size() > static_cast<std::size_t>(kMaxRandomDelay) + 1)
      return Status::InvalidArgument(
          fmt::format("probs: {} entries reach a delay above {}", entries.size(), kMaxRandomDelay));
    double sum = 0.0;
    for (std::size_t k = 0; k < entries.size(); ++k) {
      const std::string& e = entries[k];
      // A decimal number as the command line writes one: std::from_chars's general format
      // (strtod also took hex, "0x1", and "inf"/"nan" spellings; the locale does not enter).
      double p = std::nan("");
      const auto [end, ec] = std::from_chars(e.data(), e.data() + e.size(), p, std::chars_format::general);
      if (e.empty() || ec != std::errc() || end != e.data() + e.size() || !std::isfinite(p))
        return Status::InvalidArgument(fmt::format("probs: p{} '{}' is not a finite number", k, PrintableText(e)));
      if (p < 0) return Status::InvalidArgument(fmt::format("probs: p{} '{}' is negative", k, PrintableText(e)));
      d.probs.push_back(p);
      sum += p;
    }
    if (!(std::abs(sum - 1.0) <= 1e-9))
      return Status::InvalidArgument(fmt::format("probs: the entries sum to {:.12g}, not 1 (within 1e-9)", sum));
    if (d.probs.back() == 0.0)
      return Status::InvalidArgument(fmt::format(
          "probs: the last entry p{} is 0: end the list at the largest delay that occurs (it is the reduction's D)",
          d.probs.size() - 1));
  } else {
    return Status::InvalidArgument(
        fmt::format("the distribution must be uniform:LOW:HIGH or probs:p0,...,pD, not '{}'", PrintableText(text)));
  }
  *dist = std::move(d);
  return Status::Ok();
}

int DrawDelay(const DelayDistribution& dist, Rng& rng) {
  if (dist.uniform_low >= 0)
    return dist.uniform_low + static_cast<int>(rng.UniformInt(static_cast<std::uint64_t>(dist.max_delay() - dist.uniform_low + 1)));
  // The entries sum to 1 within 1e-9: the draw is scaled by their sum, and a draw past the
  // last cumulative value (rounding) goes to D, whose probability is positive.
  double total = 0.0;
  for (double p : dist.probs) total += p;
  const double u = rng.Uniform() * total;
  double cumulative = 0.0;
  for (int k = 0; k < dist.max_delay(); ++k) {
    cumulative += dist.probs[static_cast<std::size_t>(k)];
    if (u < cumulative) return k;
  }
  return dist.max_delay();
}

RandomDelayEnvironment::RandomDelayEnvironment(Environment* inner, DelayDistribution dist, int action_delay)
    : sender_(inner, 0, action_delay),
      dist_(std::move(dist)),
      max_delay_(dist_.max_delay()),
      obs_dim_(inner->observation_dim()),
      slots_(max_delay_ + 1),
      in_flight_(static_cast<std::size_t>(slots_)),
      received_(static_cast<std::size_t>(slots_)),
      delivered_obs_(static_cast<std::size_t>(obs_dim_)),
      noop_(inner->NoOpAction()),
      act_dim_(inner->action_dim()),
      due_(static_cast<std::size_t>(slots_)) {
  for (Slot& s : in_flight_) s.obs.resize(static_cast<std::size_t>(obs_dim_));
  for (Slot& s : received_) s.obs.resize(static_cast<std::size_t>(obs_dim_));
}

void RandomDelayEnvironment::Send(const double* observation, double reward, bool terminated, bool truncated) {
  const long k = sent_++;
  Slot& s = in_flight_[static_cast<std::size_t>(k % slots_)];
  std::copy(observation, observation + obs_dim_, s.obs.begin());
  s.reward = reward;
  s.terminated = terminated;
  s.truncated = truncated;
  s.packet = k;
  s.delay = DrawDelay(dist_, rng_);
  s.arrival = k + s.delay;
  // Packets are sent in index order, so each arrival time's list stays sorted by index.
  due_[static_cast<std::size_t>(s.arrival % slots_)].push_back(k);
}

void RandomDelayEnvironment::Advance() {
  std::vector<long>& due = due_[static_cast<std::size_t>(time_ % slots_)];
  for (long k : due) {
    Slot& from = in_flight_[static_cast<std::size_t>(k % slots_)];
    Slot& to = received_[static_cast<std::size_t>(k % slots_)];
    std::swap(from.obs, to.obs);
    to.reward = from.reward;
    to.terminated = from.terminated;
    to.truncated = from.truncated;
    to.packet = from.packet;
    to.delay = from.delay;
    to.arrival = from.arrival;
    from.packet = -1;
    PacketArrival a{k, to.delay, to.arrival, k < highest_arrived_};
    highest_arrived_ = std::max(highest_arrived_, k);
    if (a.out_of_order) ++episode_out_of_order_;
    last_arrivals_.push_back(a);
    if (trace_ != nullptr) trace_->push_back(a);
  }
  due.clear();
}

DelayedFeedback RandomDelayEnvironment::Release(long packet) {
  // The packet was sent at `packet` and arrived at packet + δ <= packet + D = now: its slot
  // of the receive buffer holds it (checked by the tests through the stream's equality with
  // the constant delay's).
  const Slot& s = received_[static_cast<std::size_t>(packet % slots_)];
  std::copy(s.obs.begin(), s.obs.end(), delivered_obs_.begin());
  DelayedFeedback f;
  f.observation = delivered_obs_.data();
  f.reward = s.reward;
  f.terminated = s.terminated;
  f.truncated = s.truncated;
  return f;
}

void RandomDelayEnvironment::SendStep(const double* action) {
  if (sender_done_) return;  // the true episode is over: nothing more is sent
  const DelayedFeedback f = sender_.Step(action);
  Send(f.observation, f.reward, f.terminated, f.truncated);
  sender_done_ = f.done();
}

const double* RandomDelayEnvironment::Reset(std::uint64_t seed, const double* start_actions) {
  rng_ = Rng(seed ^ kChannelSalt);
  for (Slot& s : in_flight_) s.packet = -1;
  for (Slot& s : received_) s.packet = -1;
  for (auto& due : due_) due.clear();
  time_ = 0;
  sent_ = 0;
  highest_arrived_ = -1;
  episode_out_of_order_ = 0;
  sender_done_ = false;
  last_arrivals_.clear();
  // The sender's action pipe takes the first d_a start actions; y_0 is packet 0, sent at 0.
  const double* y0 = sender_.Reset(seed, start_actions);
  Send(y0, 0.0, false, false);
  Advance();
  const int a = sender_.action_delay();
  for (int i = 0; i < max_delay_; ++i) {  // the D blind steps
    ++time_;
    SendStep(start_actions != nullptr ? start_actions + (a + i) * act_dim_ : noop_.data());
    Advance();
  }
  return Release(0).observation;
}

DelayedFeedback RandomDelayEnvironment::Step(const double* action) {
  last_arrivals_.clear();
  ++time_;
  SendStep(action);
  Advance();
  return Release(time_ - max_delay_);
}

}  // namespace bpql::deep
