// VDPO (vdpo.cpp, docs/vdpo.md): the SAC networks are the delay-free reference on true states,
// a delayed actor on the augmented state is fitted to it by behaviour cloning (the KL of the
// delayed policy to the reference) and alone acts.
#include "deep/agents/vdpo.hpp"  // private header (src/deep)

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "bpql/deep/agents/registry.hpp"
#include "deep/agents/sac_core.hpp"  // private header (src/deep)
#include "deep/agents/seam_test_util.hpp"
#include "deep/agents/small_config.hpp"

namespace bpql::deep {
namespace {

std::filesystem::path TempDir(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("bpql_vdpo_test_" + std::to_string(getpid()) + "_" + name);
}

std::string ReadBytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Bit for bit (memcmp: -0 and 0, NaN payloads all count).
bool SameBits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

TEST(VdpoTest, ReferenceOnTrueStatesAndBothSlotsInTheReplay) {
  testing::SeamRun run(Algorithm::kVdpo);
  ASSERT_NE(run.algorithm, nullptr);
  EXPECT_EQ(run.algorithm->actor_view(), View::kState);
  EXPECT_EQ(run.algorithm->critic_view(), View::kState);
  // The tuple whole: s̄_m and s̄_{m+1} for the delayed actor, y_m and y_{m+1} for the reference.
  testing::ExpectReplayHoldsTheTuples(run, /*augmented=*/true, /*state=*/true);
  ASSERT_NE(run.algorithm->model(), nullptr);
  ASSERT_NE(run.algorithm->model_adam(), nullptr);
  // The delayed actor: the actor's layers (obs + d act inputs, mean and log std out).
  EXPECT_EQ(run.algorithm->model()->sizes(), (std::vector<int>{2 + 2, 8, 2}));
  EXPECT_TRUE(run.algorithm->Check(run.config).ok());
  // It acts itself (the seam's Act returns true and writes an action in (-1, 1)).
  float action = 5.0f;
  Rng rng(3);
  EXPECT_TRUE(run.algorithm->Act(run.buffer, false, rng, &action));
  EXPECT_GT(action, -1.0f);
  EXPECT_LT(action, 1.0f);
}

// The loss against a direct evaluation: the KL of two one-dimensional Gaussians by numerical
// integration of p log(p / q) (double, trapezoid on [-12, 12] with 240,001 points; the
// integrand's tails beyond are below 1e-12), and the exact sum for a softmax pair. The
// closed form must agree to 1e-5 relative: it is KL(delayed || reference), not the reverse.
TEST(VdpoTest, BehaviourCloningLossIsTheKlOfTheDelayedPolicyToTheReference) {
  const double mu_d = 0.3, l_d = -0.2, mu_r = -0.5, l_r = 0.4;
  Matrix d(2, 1), r(2, 1), grad(2, 1), scratch[4];
  d << static_cast<float>(mu_d), static_cast<float>(l_d);
  r << static_cast<float>(mu_r), static_cast<float>(l_r);
  const float kl = BehaviourCloningLoss(false, d, r, &grad, scratch);
  auto log_n = [](double x, double mu, double l) {
    const double z = (x - mu) / std::exp(l);
    return -0.5 * z * z - l - 0.5 * std::log(2.0 * M_PI);
  };
  double integral = 0.0;
  const int n = 240000;
  const double lo = -12.0, h = 24.0 / n;
  for (int i = 0; i <= n; ++i) {
    const double x = lo + h * i, lp = log_n(x, mu_d, l_d), lq = log_n(x, mu_r, l_r);
    integral += (i == 0 || i == n ? 0.5 : 1.0) * h * std::exp(lp) * (lp - lq);
  }
  EXPECT_NEAR(kl, integral, 1e-5 * integral);
  // The reverse KL differs here (the control: the comparison can fail).
  Matrix grad2(2, 1);
  const float reverse = BehaviourCloningLoss(false, r, d, &grad2, scratch);
  EXPECT_GT(std::abs(reverse - kl), 1e-2f);

  // Discrete: sum_k p_k (log p_k - log q_k) of the two softmaxes.
  Matrix zd(3, 1), zr(3, 1), gz(3, 1);
  zd << 0.5f, -1.0f, 2.0f;
  zr << 0.0f, 1.0f, -0.5f;
  auto softmax = [](const Matrix& z, int k) {
    double s = 0.0;
    for (int i = 0; i < 3; ++i) s += std::exp(static_cast<double>(z(i, 0)));
    return std::exp(static_cast<double>(z(k, 0))) / s;
  };
  double exact = 0.0;
  for (int k = 0; k < 3; ++k) exact += softmax(zd, k) * std::log(softmax(zd, k) / softmax(zr, k));
  EXPECT_NEAR(BehaviourCloningLoss(true, zd, zr, &gz, scratch), exact, 1e-6 * (1.0 + exact));
}

// The gradient with respect to the delayed actor's output against central differences (h =
// 3e-3 in float; tolerance 2e-3 (1 + |g|), above the truncation (h^2 times third derivatives of
// a few units) and rounding (1e-7 |L| / h) errors), on a minibatch of 5 with 2 action components,
// two of the log stds beyond the clamp (their gradient is 0 and so is the difference: the loss
// is flat there), and for discrete logits.
TEST(VdpoTest, BehaviourCloningGradientMatchesFiniteDifferences) {
  Rng rng(17);
  for (bool discrete : {false, true}) {
    SCOPED_TRACE(discrete ? "discrete" : "continuous");
    const int rows = discrete ? 4 : 4, batch = 5;  // continuous: 2 A with A = 2; discrete: K = 4
    Matrix d(rows, batch), r(rows, batch), grad(rows, batch), unused(rows, batch), scratch[4];
    for (Eigen::Index i = 0; i < d.size(); ++i) {
      d.data()[i] = static_cast<float>(0.8 * rng.Normal());
      r.data()[i] = static_cast<float>(0.8 * rng.Normal());
    }
    if (!discrete) {
      d(2, 1) = kLogStdMin - 3.0f;  // clamped below
      d(3, 4) = kLogStdMax + 1.0f;  // clamped above
    }
    BehaviourCloningLoss(discrete, d, r, &grad, scratch);
    int checked = 0;
    for (Eigen::Index i = 0; i < d.size(); ++i) {
      const float h = 3e-3f;
      Matrix plus = d, minus = d;
      plus.data()[i] += h;
      minus.data()[i] -= h;
      const double fd = (static_cast<double>(BehaviourCloningLoss(discrete, plus, r, &unused, scratch)) -
                         BehaviourCloningLoss(discrete, minus, r, &unused, scratch)) /
                        (2.0 * h);
      const double g = grad.data()[i];
      EXPECT_NEAR(g, fd, 2e-3 * (1.0 + std::abs(g))) << "entry " << i;
      checked += g != 0.0;
    }
    EXPECT_GE(checked, discrete ? 20 : 18);  // all but the two clamped entries carry gradient
    if (!discrete) {
      EXPECT_EQ(grad(2, 1), 0.0f);
      EXPECT_EQ(grad(3, 4), 0.0f);
    }
  }
}

// And through the delayed actor's network: the parameter gradient Backward gives for the loss
// matches central differences of the loss in 12 parameters (h = 1e-2 on a network whose
// outputs move about linearly; tolerance 3e-3 (1 + |g|)).
TEST(VdpoTest, BehaviourCloningParameterGradientMatchesFiniteDifferences) {
  Rng rng(5);
  Mlp net(Mlp::LayerSizes(6, {8}, 4));
  net.InitOrthogonal(rng, std::sqrt(2.0f), 1.0f);
  Matrix x(6, 7), r(4, 7), grad_out(4, 7), unused(4, 7), scratch[4];
  for (Eigen::Index i = 0; i < x.size(); ++i) x.data()[i] = static_cast<float>(rng.Normal());
  for (Eigen::Index i = 0; i < r.size(); ++i) r.data()[i] = static_cast<float>(0.5 * rng.Normal());
  MlpCache cache = net.MakeCache(7);
  auto loss = [&](Mlp& m) {
    m.Forward(x, cache);
    return BehaviourCloningLoss(false, cache.output(), r, &unused, scratch);
  };
  net.Forward(x, cache);
  BehaviourCloningLoss(false, cache.output(), r, &grad_out, scratch);
  Vector g = Vector::Zero(net.num_params());
  net.Backward(cache, grad_out, &g, nullptr);
  for (int k = 0; k < 12; ++k) {
    const int p = (k * 37) % net.num_params();
    const float keep = net.params()[p], h = 1e-2f;
    net.params()[p] = keep + h;
    const double up = loss(net);
    net.params()[p] = keep - h;
    const double down = loss(net);
    net.params()[p] = keep;
    EXPECT_NEAR(g[p], (up - down) / (2.0 * h), 3e-3 * (1.0 + std::abs(g[p]))) << "parameter " << p;
  }
}

// At total delay 0 the augmented state is the state: s̄_m = y_m (ViewDim is obs_dim for
// both), so the delayed actor's minibatch input equals the reference's bit for bit, and so
// does its input when acting. Then a delayed actor with the reference's parameters has KL 0
// exactly (l_r - l_d = 0, exp(0) = 1, 0.5 - 0.5 = 0) and gradient 0: with the reference frozen
// (actor learning rate 0) every update's loss is exactly 0 and model.bin stays actor.bin,
// byte for byte. The control: with the actor learning rate left at its default the reference
// moves and the loss is positive.
TEST(VdpoTest, AtDelayZeroTheDelayedActorSeesWhatTheReferenceSees) {
  testing::SeamRun run(Algorithm::kVdpo, 0, 0);
  const ReplayMemory::Batch e = run.Entries();
  ASSERT_GT(e.actor_state.cols(), 4);
  ASSERT_EQ(e.actor_state.rows(), 2);
  ASSERT_EQ(e.critic_state.rows(), 2);
  EXPECT_EQ(std::memcmp(e.actor_state.data(), e.critic_state.data(), sizeof(float) * e.actor_state.size()), 0);
  EXPECT_EQ(std::memcmp(e.next_actor_state.data(), e.next_critic_state.data(), sizeof(float) * e.actor_state.size()), 0);
  EXPECT_EQ(std::memcmp(run.buffer.augmented_state(), run.buffer.latest_state(), 2 * sizeof(float)), 0);

  for (bool frozen : {true, false}) {
    SCOPED_TRACE(frozen ? "reference frozen" : "reference learning");
    AgentConfig c = testing::SmallConfig(Algorithm::kVdpo, 3, 2, 0);
    c.hidden = {16};
    c.batch_size = 16;
    if (frozen) c.actor_lr = 0.0f;
    Rng rng(4);
    std::unique_ptr<Agent> agent;
    ASSERT_TRUE(MakeAgent(c, rng, &agent).ok());
    Rng data(8);
    std::vector<float> s(3), s2(3), act(2);
    for (int i = 0; i < 100; ++i) {
      for (auto* v : {&s, &s2}) for (float& x : *v) x = static_cast<float>(data.Normal());
      for (float& x : act) x = static_cast<float>(data.Uniform(-1, 1));
      // At d = 0 the tuple's augmented state is its state.
      ExpandedTransition t{s.data(), s.data(), act.data(), static_cast<float>(data.Normal()), s2.data(), s2.data(),
                           i % 20 == 19};
      agent->Observe(AgentStep{s.data(), act.data(), t.reward, s2.data(), t.terminated, &t});
    }
    const auto dir = TempDir(frozen ? "zero_frozen" : "zero_learning");
    std::filesystem::create_directories(dir);
    ASSERT_TRUE(agent->Save(dir.string()).ok());
    std::filesystem::copy_file(dir / "actor.bin", dir / "model.bin", std::filesystem::copy_options::overwrite_existing);
    ASSERT_TRUE(agent->Load(dir.string()).ok());
    float max_loss = 0.0f;
    for (int k = 0; k < 5; ++k) max_loss = std::max(max_loss, agent->Update(rng).model_loss);
    ASSERT_TRUE(agent->Save(dir.string()).ok());
    if (frozen) {
      EXPECT_EQ(max_loss, 0.0f);
      EXPECT_EQ(ReadBytes(dir / "model.bin"), ReadBytes(dir / "actor.bin"));
    } else {
      EXPECT_GT(max_loss, 0.0f);
      EXPECT_NE(ReadBytes(dir / "model.bin"), ReadBytes(dir / "actor.bin"));
    }
    std::filesystem::remove_all(dir);
  }
}

// The agent acts with the delayed actor: its deterministic action is tanh of the mean
// (MeanSquashedAction) that model.bin's network gives on the temporary buffer's augmented
// state, or its arg-max logit, bit for bit (the reference sees a state of another size).
TEST(VdpoTest, TheDelayedActorActsOnTheAugmentedState) {
  for (bool discrete : {false, true}) {
    SCOPED_TRACE(discrete ? "discrete" : "continuous");
    AgentConfig c = testing::SmallConfig(Algorithm::kVdpo, 3, discrete ? 3 : 2, 2);
    c.discrete = discrete;
    c.hidden = {16};
    Rng rng(6);
    std::unique_ptr<Agent> agent;
    ASSERT_TRUE(MakeAgent(c, rng, &agent).ok());
    const auto dir = TempDir(discrete ? "acts_k" : "acts");
    std::filesystem::create_directories(dir);
    ASSERT_TRUE(agent->Save(dir.string()).ok());
    Mlp delayed;
    ASSERT_TRUE(delayed.LoadFile((dir / "model.bin").string()).ok());
    std::filesystem::remove_all(dir);
    ASSERT_EQ(delayed.sizes()[0], 3 + 2 * c.act_dim);
    TemporaryBuffer buffer(3, c.act_dim, 2);
    const double y0[3] = {0.5, -1.5, 2.0};
    std::vector<float> noop(static_cast<std::size_t>(c.act_dim), 0.0f);
    noop[0] = discrete ? 1.0f : 0.7f;
    buffer.Reset(y0, noop.data());
    const double y1[3] = {1.0, 0.25, -0.5};
    std::vector<float> a(noop.size(), 0.0f);
    a[discrete ? 2 : 1] = discrete ? 1.0f : -0.3f;
    buffer.Push(a.data(), y1, 0.0, false);
    Matrix in = Eigen::Map<const Matrix>(buffer.augmented_state(), buffer.augmented_dim(), 1);
    MlpCache cache = delayed.MakeCache(1);
    delayed.Forward(in, cache);
    std::vector<float> chosen(noop.size());
    agent->Act(buffer, true, rng, chosen.data());
    Matrix mean(c.act_dim, 1);
    if (!discrete) MeanSquashedAction(cache.output(), &mean);
    for (int i = 0; i < c.act_dim; ++i) {
      if (discrete) {
        int best = 0;
        for (int k = 1; k < c.act_dim; ++k)
          if (cache.output()(k, 0) > cache.output()(best, 0)) best = k;
        EXPECT_EQ(chosen[static_cast<std::size_t>(i)], i == best ? 1.0f : 0.0f) << i;
      } else {
        EXPECT_EQ(chosen[static_cast<std::size_t>(i)], mean(i, 0)) << i;
      }
    }
  }
}

// An easy task: 200 augmented states s̄ (obs 3, d = 2; normal draws) whose true state is a
// fixed linear function y = W s̄ (so y is determined by s̄ and the delayed actor can match the
// reference exactly), and a fixed reference whose policy varies with y (an actor of output gain
// 3): 400 behaviour-cloning steps (Learn) on minibatches of 32 take the mean KL below a fifth of
// its first value, continuous and discrete.
TEST(VdpoTest, BehaviourCloningLossFallsOnAnEasyTask) {
  for (bool discrete : {false, true}) {
    SCOPED_TRACE(discrete ? "discrete" : "continuous");
    AgentConfig c = testing::SmallConfig(Algorithm::kVdpo, 3, discrete ? 3 : 2, 2);
    c.discrete = discrete;
    c.batch_size = 32;
    const int aug = 3 + 2 * c.act_dim, out = discrete ? 3 : 4, n = 200;
    Rng rng(9);
    SacNetworks sac;
    sac.actor = Mlp(Mlp::LayerSizes(3, c.hidden, out));
    sac.actor.InitOrthogonal(rng, std::sqrt(2.0f), 3.0f);
    std::unique_ptr<AgentAlgorithm> algorithm = MakeAgentAlgorithm(Algorithm::kVdpo);
    algorithm->Init(c, rng);
    Matrix states(aug, n), w(3, aug);
    for (Eigen::Index i = 0; i < states.size(); ++i) states.data()[i] = static_cast<float>(rng.Normal());
    for (Eigen::Index i = 0; i < w.size(); ++i) w.data()[i] = static_cast<float>(rng.Normal() / std::sqrt(aug));
    const Matrix truth = w * states;
    ReplayMemory::Batch batch;
    batch.actor_state = Matrix::Zero(aug, c.batch_size);
    batch.critic_state = Matrix::Zero(3, c.batch_size);
    Rng draw(2);
    float first = 0.0f, last = 0.0f;
    for (int k = 0; k < 400; ++k) {
      for (int b = 0; b < c.batch_size; ++b) {
        const auto i = static_cast<Eigen::Index>(draw.UniformInt(n));
        batch.actor_state.col(b) = states.col(i);
        batch.critic_state.col(b) = truth.col(i);
      }
      const float loss = algorithm->Learn(batch, sac);
      if (k == 0) first = loss;
      last = loss;
    }
    std::printf("vdpo bc loss (%s): first %.4f, last %.4f\n", discrete ? "discrete" : "continuous", first, last);
    EXPECT_GT(first, 0.05f);
    EXPECT_LT(last, 0.2f * first) << "first " << first << ", last " << last;
  }
}

// What an agent did on a scripted run (random observations and rewards, through a real
// TemporaryBuffer, one update per step once a minibatch is stored): every action, every
// update's statistics, and the bytes of every file of its saved state.
struct Trace {
  std::vector<float> actions, stats;
  std::map<std::string, std::string> files;
};

Trace RunScripted(Agent& agent, const AgentConfig& c, int steps, Rng& rng, Rng& world, TemporaryBuffer& buffer,
                  const std::string& save_as) {
  Trace trace;
  std::vector<double> obs(static_cast<std::size_t>(c.obs_dim));
  std::vector<float> noop(static_cast<std::size_t>(c.act_dim), 0.0f), action(noop.size()), observed(obs.size()),
      arrived(obs.size());
  if (c.discrete) noop[0] = 1.0f;
  auto fill = [&] {
    for (std::size_t i = 0; i < obs.size(); ++i) {
      obs[i] = world.Normal();
      arrived[i] = static_cast<float>(obs[i]);
    }
  };
  for (int k = 0; k < steps; ++k) {
    std::copy(buffer.latest_state(), buffer.latest_state() + c.obs_dim, observed.begin());
    agent.Act(buffer, false, rng, action.data());
    trace.actions.insert(trace.actions.end(), action.begin(), action.end());
    fill();
    const float reward = static_cast<float>(world.Normal());
    const bool terminated = k % 25 == 24;
    const bool formed = buffer.Push(action.data(), obs.data(), reward, terminated);
    agent.Observe(AgentStep{observed.data(), action.data(), reward, arrived.data(), terminated,
                            formed ? &buffer.transition() : nullptr});
    if (agent.replay_size() >= c.batch_size) {
      const UpdateStats s = agent.Update(rng);
      trace.stats.insert(trace.stats.end(), {s.critic_loss, s.actor_loss, s.alpha, s.entropy, s.model_loss});
    }
    if (terminated) {
      fill();
      buffer.Reset(obs.data(), noop.data());
    }
  }
  const auto dir = TempDir(save_as);
  std::filesystem::create_directories(dir);
  EXPECT_TRUE(agent.Save(dir.string()).ok());
  for (const auto& entry : std::filesystem::directory_iterator(dir))
    trace.files[entry.path().filename().string()] = ReadBytes(entry.path());
  std::filesystem::remove_all(dir);
  return trace;
}

// Stop after 120 steps, save agent and replay, load them into a fresh agent (other seed) and
// go on for 120 steps with copies of the generators: the same actions, statistics and saved
// files, bit for bit, as the agent that never stopped (model.bin, the delayed actor, and its
// Adam state included); continuous and discrete. An agent of another delay refuses the files.
TEST(VdpoTest, SaveLoadResumesExactly) {
  for (bool discrete : {false, true}) {
    SCOPED_TRACE(discrete ? "discrete" : "continuous");
    AgentConfig c = testing::SmallConfig(Algorithm::kVdpo, 3, discrete ? 3 : 2, 3);
    c.discrete = discrete;
    c.hidden = {16, 16};
    c.batch_size = 16;
    Rng rng(7), world(11), fresh(99);
    std::unique_ptr<Agent> a, b;
    ASSERT_TRUE(MakeAgent(c, rng, &a).ok());
    ASSERT_TRUE(MakeAgent(c, fresh, &b).ok());
    TemporaryBuffer buffer(c.obs_dim, c.act_dim, c.delay);
    std::vector<double> y0 = {0.1, 0.2, 0.3};
    std::vector<float> noop(static_cast<std::size_t>(c.act_dim), 0.0f);
    if (discrete) noop[0] = 1.0f;
    buffer.Reset(y0.data(), noop.data());
    const Trace head = RunScripted(*a, c, 120, rng, world, buffer, discrete ? "head_k" : "head");
    ASSERT_GT(head.stats.size(), 5u * 80);
    EXPECT_EQ(head.files.count("model.bin"), 1u);
    const auto dir = TempDir(discrete ? "resume_k" : "resume");
    std::filesystem::create_directories(dir);
    ASSERT_TRUE(a->Save(dir.string()).ok());
    ASSERT_TRUE(a->SaveReplay((dir / "replay.bin").string()).ok());
    ASSERT_TRUE(b->Load(dir.string()).ok());
    ASSERT_TRUE(b->LoadReplay((dir / "replay.bin").string()).ok());
    Rng rng_b = rng, world_b = world;
    TemporaryBuffer buffer_b = buffer;
    const Trace straight = RunScripted(*a, c, 120, rng, world, buffer, discrete ? "a_k" : "a");
    const Trace resumed = RunScripted(*b, c, 120, rng_b, world_b, buffer_b, discrete ? "b_k" : "b");
    EXPECT_TRUE(SameBits(straight.actions, resumed.actions));
    EXPECT_TRUE(SameBits(straight.stats, resumed.stats));
    EXPECT_EQ(straight.files, resumed.files);
    EXPECT_GE(straight.files.size(), 7u);  // five networks, model.bin and the optimisers
    // The behaviour-cloning loss is reported (model_loss, every fifth value) and positive.
    EXPECT_GT(straight.stats[4], 0.0f);
    AgentConfig w = c;
    w.delay = 2;
    std::unique_ptr<Agent> wrong;
    ASSERT_TRUE(MakeAgent(w, rng, &wrong).ok());
    const Status s = wrong->Load(dir.string());
    EXPECT_FALSE(s.ok());
    EXPECT_NE(s.message().find("model.bin"), std::string::npos) << s.message();
    EXPECT_FALSE(wrong->LoadReplay((dir / "replay.bin").string()).ok());
    std::filesystem::remove_all(dir);
  }
}

// MakeAgent refuses an auxiliary delay for vdpo (it is ad-sac's alone: the base Check).
TEST(VdpoTest, RefusesAnAuxiliaryDelay) {
  AgentConfig c = testing::SmallConfig(Algorithm::kVdpo, 3, 1, 2);
  c.aux_delay = 1;
  Rng rng(1);
  std::unique_ptr<Agent> agent;
  const Status s = MakeAgent(c, rng, &agent);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("only --algo ad-sac has an auxiliary delay (--algo is vdpo)"), std::string::npos)
      << s.message();
  c.aux_delay = 0;
  EXPECT_TRUE(MakeAgent(c, rng, &agent).ok());
}

}  // namespace
}  // namespace bpql::deep
