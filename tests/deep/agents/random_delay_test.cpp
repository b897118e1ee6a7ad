// Random observation delays: the grammar and its refusals, the draws against the requested
// distribution, the channel's arrival order, and the conservative reduction (the wrapper's
// stream is DelayedEnvironment's with the constant delay D, bit for bit).
#include "bpql/deep/agents/random_delay.hpp"

#include <algorithm>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "ledger_env.hpp"

namespace bpql::deep {
namespace {

using testing::LedgerEnv;

DelayDistribution Parsed(const std::string& text) {
  DelayDistribution d;
  const Status s = ParseDelayDistribution(text, &d);
  EXPECT_TRUE(s.ok()) << text << ": " << s.message();
  return d;
}

TEST(RandomDelayTest, TheGrammarGivesTheDistributionAndItsD) {
  const DelayDistribution u = Parsed("uniform:0:9");
  ASSERT_EQ(u.max_delay(), 9);
  for (double p : u.probs) EXPECT_DOUBLE_EQ(p, 0.1);
  EXPECT_FALSE(u.point_mass());
  const DelayDistribution v = Parsed("uniform:3:5");
  ASSERT_EQ(v.max_delay(), 5);
  EXPECT_EQ(v.probs[0] + v.probs[1] + v.probs[2], 0.0);
  EXPECT_DOUBLE_EQ(v.probs[3], 1.0 / 3.0);
  EXPECT_TRUE(Parsed("uniform:4:4").point_mass());
  EXPECT_TRUE(Parsed("probs:0,0,1").point_mass());
  EXPECT_EQ(Parsed("probs:0,0,1").max_delay(), 2);
  EXPECT_TRUE(Parsed("probs:1").point_mass());
  EXPECT_EQ(Parsed("probs:1").max_delay(), 0);
  const DelayDistribution p = Parsed("probs:0.25,0,0.75");
  EXPECT_EQ(p.max_delay(), 2);
  EXPECT_FALSE(p.point_mass());
  EXPECT_EQ(p.probs[2], 0.75);
  // The sum is 1 within 1e-9: 5e-10 off is accepted, 2e-9 off is not.
  EXPECT_EQ(Parsed("probs:0.5,0.5000000005").max_delay(), 1);
  DelayDistribution d;
  EXPECT_FALSE(ParseDelayDistribution("probs:0.5,0.500000002", &d).ok());
  EXPECT_EQ(Parsed("uniform:0:" + std::to_string(kMaxRandomDelay)).max_delay(), kMaxRandomDelay);
}

TEST(RandomDelayTest, BadDistributionsAreRefusedNamingTheEntry) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"", "must be uniform:LOW:HIGH or probs:p0,...,pD, not ''"},
      {"gauss:1:2", "not 'gauss:1:2'"},
      {"uniform", "not 'uniform'"},
      {"uniform:3", "uniform: '3' is not LOW:HIGH"},
      {"uniform:1:2:3", "uniform: '1:2:3' is not LOW:HIGH"},
      {"uniform:-1:3", "uniform: LOW '-1' is not a whole number in 0..10000"},
      {"uniform:0:x", "uniform: HIGH 'x' is not a whole number"},
      {"uniform:0:1.5", "uniform: HIGH '1.5' is not a whole number"},
      {"uniform:0:10001", "uniform: HIGH '10001' is not a whole number in 0..10000"},
      {"uniform:5:3", "uniform: LOW 5 is above HIGH 3"},
      {"probs:", "probs: p0 '' is not a finite number"},
      {"probs:0.5,,0.5", "probs: p1 '' is not a finite number"},
      {"probs:0.5,x", "probs: p1 'x' is not a finite number"},
      {"probs:0.5,nan,0.5", "probs: p1 'nan' is not a finite number"},
      {"probs:inf,0.5", "probs: p0 'inf' is not a finite number"},
      {"probs:0.5, 0.5", "probs: p1 ' 0.5' is not a finite number"},
      // Hexadecimal floats are not the command line's numbers (issue 29: strtod read 0x1 as 1).
      {"probs:0x1", "probs: p0 '0x1' is not a finite number"},
      {"probs:0x0.8,0x0.8", "probs: p0 '0x0.8' is not a finite number"},
      {"probs:0.5,0.5x", "probs: p1 '0.5x' is not a finite number"},
      {"probs:1.2,-0.2", "probs: p1 '-0.2' is negative"},
      {"probs:0.2,0.7", "probs: the entries sum to 0.9, not 1 (within 1e-9)"},
      {"probs:0.5,0.5,0", "probs: the last entry p2 is 0"},
  };
  for (const auto& [text, expected] : cases) {
    DelayDistribution d;
    const Status s = ParseDelayDistribution(text, &d);
    ASSERT_FALSE(s.ok()) << text;
    EXPECT_NE(s.message().find(expected), std::string::npos) << text << " -> " << s.message();
    EXPECT_EQ(s.message().find('\n'), std::string::npos) << s.message();
  }
  DelayDistribution d;
  std::string many = "probs:1";
  for (int k = 0; k < kMaxRandomDelay + 1; ++k) many += ",0";
  EXPECT_NE(ParseDelayDistribution(many, &d).message().find("entries reach a delay above 10000"), std::string::npos);
}

// Pearson's chi-square of `counts` against `dist` over the cells of positive probability;
// a cell of probability 0 must stay empty (checked here).
double ChiSquare(const std::vector<long>& counts, const DelayDistribution& dist, long n, int* cells) {
  double chi = 0.0;
  *cells = 0;
  for (std::size_t k = 0; k < dist.probs.size(); ++k) {
    const double expected = dist.probs[k] * static_cast<double>(n);
    if (dist.probs[k] == 0.0) {
      EXPECT_EQ(counts[k], 0) << "delay " << k << " has probability 0";
      continue;
    }
    ++*cells;
    chi += (static_cast<double>(counts[k]) - expected) * (static_cast<double>(counts[k]) - expected) / expected;
  }
  return chi;
}

// The 0.999 quantile of the chi-square distribution with df = 1..9 degrees of freedom: a
// correct sampler exceeds it with probability 0.001 (the seeds are fixed, so the outcome is too).
constexpr double kChi999[] = {10.83, 13.82, 16.27, 18.47, 20.52, 22.46, 24.32, 26.12, 27.88};

const char* const kSpread[] = {"uniform:0:9", "uniform:2:7", "probs:0.1,0,0.3,0.6", "probs:0.05,0.15,0.2,0.2,0.4"};

TEST(RandomDelayTest, DrawsMatchTheRequestedDistribution) {
  for (const char* text : kSpread) {
    const DelayDistribution dist = Parsed(text);
    Rng rng(12345);
    const long n = 200000;
    std::vector<long> counts(dist.probs.size(), 0);
    for (long i = 0; i < n; ++i) {
      const int k = DrawDelay(dist, rng);
      ASSERT_GE(k, 0);
      ASSERT_LE(k, dist.max_delay());
      ++counts[static_cast<std::size_t>(k)];
    }
    int cells = 0;
    const double chi = ChiSquare(counts, dist, n, &cells);
    ASSERT_GE(cells, 2);
    ASSERT_LE(cells, 10);
    EXPECT_LT(chi, kChi999[cells - 2]) << text;
  }
}

// The channel's own delays, over many episodes of the wrapper: the same test on its trace.
TEST(RandomDelayTest, TheChannelsDelaysMatchTheRequestedDistribution) {
  for (const char* text : kSpread) {
    const DelayDistribution dist = Parsed(text);
    LedgerEnv env(0, 500);
    RandomDelayEnvironment channel(&env, dist, 1);
    std::vector<PacketArrival> trace;
    channel.set_trace(&trace);
    const double action = 0.5;
    for (int e = 0; e < 200; ++e) {
      channel.Reset(static_cast<std::uint64_t>(e));
      while (!channel.Step(&action).done()) {
      }
    }
    std::vector<long> counts(dist.probs.size(), 0);
    for (const PacketArrival& a : trace) ++counts[static_cast<std::size_t>(a.delay)];
    const long n = static_cast<long>(trace.size());
    EXPECT_EQ(n, 200L * 501);  // y_0 and 500 transitions an episode
    int cells = 0;
    const double chi = ChiSquare(counts, dist, n, &cells);
    ASSERT_GE(cells, 2);
    ASSERT_LE(cells, 10);
    EXPECT_LT(chi, kChi999[cells - 2]) << text;
  }
}

// Runs an episode of `channel` with actions 0, 1, 2, ... and checks the arrivals step by step:
// each Step's arrivals are exactly the packets whose arrival time is now, in index order; the
// trace is in arrival order (ties by index); every packet sent arrives exactly once, within D
// steps; a packet is marked out of order exactly when a larger index arrived before it.
// Returns the episode's count of out-of-order packets.
long CheckEpisodeArrivals(RandomDelayEnvironment& channel, std::uint64_t seed) {
  const int D = channel.observation_delay();
  std::vector<PacketArrival> trace;
  channel.set_trace(&trace);
  channel.Reset(seed);
  for (const PacketArrival& a : channel.last_arrivals()) EXPECT_LE(a.arrival, D);
  long time = D, steps = 0;
  for (double action = 0;; ++action) {
    const DelayedFeedback f = channel.Step(&action);
    ++time;
    ++steps;
    long previous = -1;
    for (const PacketArrival& a : channel.last_arrivals()) {
      EXPECT_EQ(a.arrival, time);
      EXPECT_GT(a.packet, previous);
      previous = a.packet;
    }
    if (f.done()) break;
  }
  channel.set_trace(nullptr);
  const long sent = channel.inner_steps() + 1;  // y_0 and one packet per true transition
  std::vector<int> seen(static_cast<std::size_t>(sent), 0);
  long highest = -1, out_of_order = 0;
  for (std::size_t i = 0; i < trace.size(); ++i) {
    const PacketArrival& a = trace[i];
    EXPECT_GE(a.packet, 0);
    EXPECT_LT(a.packet, sent);
    if (a.packet < 0 || a.packet >= sent) continue;
    ++seen[static_cast<std::size_t>(a.packet)];
    EXPECT_GE(a.delay, 0);
    EXPECT_LE(a.delay, D);
    EXPECT_EQ(a.arrival, a.packet + a.delay);
    if (i > 0) {
      const PacketArrival& b = trace[i - 1];
      EXPECT_TRUE(b.arrival < a.arrival || (b.arrival == a.arrival && b.packet < a.packet))
          << "packet " << b.packet << " at " << b.arrival << " before packet " << a.packet << " at " << a.arrival;
    }
    EXPECT_EQ(a.out_of_order, a.packet < highest) << "packet " << a.packet;
    out_of_order += a.out_of_order ? 1 : 0;
    highest = std::max(highest, a.packet);
  }
  for (long k = 0; k < sent; ++k) EXPECT_EQ(seen[static_cast<std::size_t>(k)], 1) << "packet " << k;
  EXPECT_EQ(channel.episode_out_of_order(), out_of_order);
  return out_of_order;
}

TEST(RandomDelayTest, PacketsArriveByArrivalTimeExactlyOnceAndOutOfOrderWhenSpread) {
  for (const char* text : {"uniform:0:9", "probs:0.5,0,0,0.5", "uniform:1:3"}) {
    SCOPED_TRACE(text);
    for (int end : {0, 4, 30}) {  // no termination (a 60-step limit), inside the blind steps, later
      LedgerEnv env(end, 60);
      RandomDelayEnvironment channel(&env, Parsed(text), 2);
      long out_of_order = 0;
      for (std::uint64_t seed = 0; seed < 5; ++seed) out_of_order += CheckEpisodeArrivals(channel, seed);
      if (end != 4) {
        EXPECT_GT(out_of_order, 0);
      }
    }
  }
  // A point mass (the constant delay): every packet arrives in order, exactly D steps late.
  for (const char* text : {"probs:0,0,0,1", "uniform:4:4", "probs:1"}) {
    LedgerEnv env(0, 60);
    RandomDelayEnvironment channel(&env, Parsed(text), 1);
    EXPECT_EQ(CheckEpisodeArrivals(channel, 3), 0) << text;
  }
}

// Two episodes of the same seed draw the same delays; another seed draws others.
TEST(RandomDelayTest, DelaysAreReproducibleFromTheEpisodesSeed) {
  auto trace_of = [](std::uint64_t seed) {
    LedgerEnv env(0, 80);
    RandomDelayEnvironment channel(&env, Parsed("uniform:0:6"), 0);
    std::vector<PacketArrival> trace;
    channel.set_trace(&trace);
    channel.Reset(seed + 100);  // an earlier episode does not change the next one's draws
    const double a = 1.0;
    while (!channel.Step(&a).done()) {
    }
    trace.clear();
    channel.Reset(seed);
    while (!channel.Step(&a).done()) {
    }
    std::vector<int> delays;
    for (const PacketArrival& p : trace) delays.push_back(p.delay);
    return delays;
  };
  EXPECT_EQ(trace_of(7), trace_of(7));
  EXPECT_NE(trace_of(7), trace_of(8));
}

// The reduction: for any distribution on 0..D, the wrapper gives what the constant delay D
// gives for the same environment, seeds and actions: the first observation, every feedback
// (observation, reward, flags) at the same step, the same applied actions, inner steps and
// true return; with start actions too, and episode ends inside the blind steps or later.
TEST(RandomDelayTest, TheReducedStreamIsTheConstantDelayDStream) {
  for (const char* text : {"uniform:0:5", "probs:0.5,0,0,0.5", "probs:0,0,0,1", "uniform:2:5", "probs:1", "uniform:0:1"}) {
    for (int action_delay : {0, 2}) {
      for (int end : {0, 3, 17}) {
        for (bool start : {false, true}) {
          SCOPED_TRACE(std::string(text) + " d_a " + std::to_string(action_delay) + " end " + std::to_string(end) +
                       (start ? " start actions" : ""));
          const DelayDistribution dist = Parsed(text);
          const int D = dist.max_delay();
          LedgerEnv env_r(end, 40), env_c(end, 40);
          RandomDelayEnvironment random(&env_r, dist, action_delay);
          DelayedEnvironment constant(&env_c, D, action_delay);
          ASSERT_EQ(random.delay(), constant.delay());
          ASSERT_EQ(random.observation_delay(), D);
          std::vector<double> starts(static_cast<std::size_t>(D + action_delay));
          for (std::size_t i = 0; i < starts.size(); ++i) starts[i] = 100.0 + static_cast<double>(i);
          for (std::uint64_t seed = 1; seed <= 3; ++seed) {
            const double* yr = random.Reset(seed, start ? starts.data() : nullptr);
            const std::vector<double> r0(yr, yr + 2);
            const double* yc = constant.Reset(seed, start ? starts.data() : nullptr);
            EXPECT_EQ(r0, std::vector<double>(yc, yc + 2));
            int k = 0;
            for (;; ++k) {
              const double action = 0.25 * k + static_cast<double>(seed);
              const DelayedFeedback fr = random.Step(&action);
              const std::vector<double> obs_r(fr.observation, fr.observation + 2);
              const DelayedFeedback fc = constant.Step(&action);
              ASSERT_EQ(obs_r, std::vector<double>(fc.observation, fc.observation + 2)) << "step " << k;
              ASSERT_EQ(fr.reward, fc.reward) << "step " << k;
              ASSERT_EQ(fr.terminated, fc.terminated) << "step " << k;
              ASSERT_EQ(fr.truncated, fc.truncated) << "step " << k;
              if (fc.done()) break;
            }
            EXPECT_EQ(env_r.applied, env_c.applied);
            EXPECT_EQ(random.inner_steps(), constant.inner_steps());
            EXPECT_EQ(random.true_return(), constant.true_return());
            EXPECT_EQ(k + 1, end > 0 ? end : 40) << "agent steps of the episode (the done packet is packet end)";
          }
        }
      }
    }
  }
}

}  // namespace
}  // namespace bpql::deep
