// Uses the installed libraries across their boundary: Eigen objects made by the library are
// copied, resized and destroyed here (compiled with -O2 and no -march, so with Eigen's default
// vectorisation while the library may use AVX-512), and one classic-control and one MuJoCo
// environment are stepped. Exits 0 only when every result is sensible.
//   consumer MDP_FILE   (e.g. examples/two-state.json)
#include <cmath>
#include <cstdio>
#include <memory>
#include <utility>
#include <vector>

#include "bpql/delay/augmented.hpp"
#include "bpql/io/mdp_io.hpp"
#include "bpql/delay/policy.hpp"
#include "bpql/verify/verify.hpp"
#if CONSUMER_DEEP
#include "bpql/deep/envs/env.hpp"
#endif

namespace {

int Fail(const char* what) {
  std::fprintf(stderr, "consumer: %s\n", what);
  return 1;
}

bool AllFinite(const Eigen::VectorXd& v) { return v.size() > 0 && v.allFinite(); }

#if CONSUMER_DEEP
// Resets `name` and steps it with its no-op action; the observation must stay finite.
bool StepEnvironment(const char* name, double* total_reward) {
  std::unique_ptr<bpql::deep::Environment> env;
  if (!bpql::deep::MakeEnvironment(name, 0.0, 1, &env).ok()) return false;
  std::vector<double> obs(static_cast<std::size_t>(env->observation_dim()));
  env->Reset(7, obs.data());
  const std::vector<double> action = env->NoOpAction();
  *total_reward = 0.0;
  for (int t = 0; t < 10; ++t) {
    const bpql::deep::StepResult step = env->Step(action.data(), obs.data());
    *total_reward += step.reward;
    for (double x : obs)
      if (!std::isfinite(x)) return false;
  }
  return std::isfinite(*total_reward);
}
#endif

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) return Fail("usage: consumer MDP_FILE");
  bpql::FiniteMdp mdp;
  if (!bpql::ReadMdpFile(argv[1], &mdp).ok()) return Fail("cannot read the MDP");

  bpql::VerifyOptions options;
  options.delay = 2;
  bpql::AugmentedSpace space;
  if (!bpql::AugmentedSpace::Create(mdp.num_states, mdp.num_actions, options.delay, &space).ok())
    return Fail("cannot build the augmented space");
  const bpql::RowMatrix policy = bpql::UniformPolicy(space);  // allocated by the library
  bpql::VerifyResult result;
  if (!bpql::RunVerify(mdp, policy, options, &result).ok()) return Fail("RunVerify failed");

  const Eigen::VectorXd& v = result.beta_values.direct;
  if (v.size() != mdp.num_states || !AllFinite(v)) return Fail("beta values missing or not finite");
  if (!AllFinite(result.weights) || std::abs(result.weights.sum() - 1.0) > 1e-9)
    return Fail("weights are not a probability vector");
  // Proposition 3.2: the projected operator contracts with modulus at most gamma.
  if (!(result.contraction.modulus <= mdp.discount + 1e-9)) return Fail("contraction modulus above gamma");

  // Across the boundary: a copy made here, then library-made storage resized, reassigned and
  // destroyed here. With mismatched Eigen alignment this is where the heap broke.
  bpql::VerifyResult copy = result;
  result.weights.resize(1000);
  result.weights.setZero();
  result.beta_values.m = Eigen::MatrixXd::Identity(7, 7);
  { bpql::VerifyResult moved = std::move(copy); }
  std::printf("exact: %s, d = %d, j = %lld, V_beta = [%.6f, %.6f], modulus %.6f <= gamma %.2f\n",
              mdp.name.c_str(), options.delay, static_cast<long long>(space.size()), v(0), v(1),
              result.contraction.modulus, mdp.discount);

#if CONSUMER_DEEP
  for (const char* name : {"pendulum", "InvertedPendulum"}) {
    double reward = 0.0;
    if (!StepEnvironment(name, &reward)) return Fail("an environment gave a non-finite step");
    std::printf("deep: %s, 10 no-op steps, reward %.4f\n", name, reward);
  }
#endif
  return 0;
}
