// The petsc engine against the single-process engines, run under mpiexec with 1, 2 and 3 ranks
// (CTest petsc_engine_*_ranks). Its own main starts PETSc (StartPetscRuntime), prints from rank
// 0 only and fails when any rank fails. Every rank runs the petsc engine collectively and the
// single-process engines on its own; the j-sized results (gathered on rank 0) are compared on
// rank 0, the n-sized ones on every rank.
#include <gtest/gtest.h>
#include <petscsys.h>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <iterator>
#include <string>

#include "bpql/delay/policy.hpp"
#include "bpql/verify/petsc_runtime.hpp"
#include "bpql/verify/verify.hpp"
#include "random_cases.hpp"
#include "test_util.hpp"
#include "verify/petsc_engine.hpp"
#include "verify/verify_engine.hpp"

namespace bpql {
namespace {

using testing::MaxAbsDifference;
using testing::Tolerance;

// The comparison's tolerance: 1e-9 relative to the reference's largest magnitude (at least 1).
template <typename A>
double Relative(const A& reference) {
  const double scale = reference.size() == 0 ? 0.0 : reference.cwiseAbs().maxCoeff();
  return Tolerance(1e-9) * std::max(1.0, std::isfinite(scale) ? scale : 1.0);
}

VerifyOptions Options(int delay, double alpha, VerifyEngine engine, WeightKind weights) {
  VerifyOptions o;
  o.delay = delay;
  o.alpha = alpha;
  o.engine = engine;
  o.weight_kind = weights;
  o.weight_source = weights == WeightKind::kUniform ? "uniform" : "stationary";
  o.krylov_tolerance = 1e-13;
  o.krylov_max_iterations = 5000;
  // The same capped power method in both engines, from the same start: equal to rounding.
  o.modulus_iterations = 200;
  o.modulus_tolerance = 1e-13;
  return o;
}

struct Counts {
  int compared = 0, with_explicit = 0, transient = 0, alpha = 0, uniform = 0, ranks_seen = 0, several_classes = 0;
};

// Every quantity of the petsc result against the matrix-free engine (the same algorithm: the
// power-method modulus included), and, where ρ is unique (one closed class), against the
// explicit engine (all but the modulus, which is exact there).
void Compare(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy, double alpha,
             WeightKind weights, Counts* counts) {
  const bool root = PetscRank() == 0;
  VerifyResult p, f, e;
  const Status sp = RunVerify(mdp, policy, Options(space.delay(), alpha, VerifyEngine::kPetsc, weights), &p);
  const Status sf = RunVerify(mdp, policy, Options(space.delay(), alpha, VerifyEngine::kMatrixFree, weights), &f);
  ASSERT_EQ(sp.code(), sf.code()) << sp.message() << " | " << sf.message();
  if (!sf.ok()) return;
  ++counts->compared;
  if (weights == WeightKind::kUniform) ++counts->uniform;
  if (alpha > 0.0) ++counts->alpha;
  if (f.stationary.classes.num_transient > 0) ++counts->transient;
  EXPECT_EQ(p.engine, "petsc");
  EXPECT_EQ(p.stationary.irreducible, f.stationary.irreducible);
  EXPECT_EQ(p.stationary.classes.num_closed_classes(), f.stationary.classes.num_closed_classes());
  EXPECT_EQ(p.stationary.classes.num_transient, f.stationary.classes.num_transient);
  // ρ and the weights are whole on every rank; V̄ and Q̄ on rank 0 only.
  EXPECT_LE(MaxAbsDifference(p.stationary.distribution, f.stationary.distribution), Tolerance(1e-9));
  EXPECT_LE(MaxAbsDifference(p.weights, f.weights), Tolerance(1e-9));
  if (root) {
    EXPECT_LE(MaxAbsDifference(p.augmented.values, f.augmented.values), Relative(f.augmented.values));
    EXPECT_LE(MaxAbsDifference(p.augmented.q, f.augmented.q), Relative(f.augmented.q));
  } else {
    EXPECT_EQ(p.augmented.values.size(), 0);
  }
  const auto n_sized = [&](const VerifyResult& ref) {
    EXPECT_EQ(p.gram.rank, ref.gram.rank);
    EXPECT_LE(MaxAbsDifference(p.gram.inverse, ref.gram.inverse), Relative(ref.gram.inverse));
    EXPECT_LE(MaxAbsDifference(p.beta_values.m, ref.beta_values.m), Relative(ref.beta_values.m));
    EXPECT_LE(MaxAbsDifference(p.beta_values.direct, ref.beta_values.direct), Relative(ref.beta_values.direct));
    EXPECT_LE(MaxAbsDifference(p.beta_values.iterated, ref.beta_values.iterated), Relative(ref.beta_values.direct));
    EXPECT_LE(MaxAbsDifference(p.beta_values_least_squares, ref.beta_values_least_squares),
              Relative(ref.beta_values_least_squares));
    EXPECT_LE(MaxAbsDifference(p.beta_q_projected.direct, ref.beta_q_projected.direct),
              Relative(ref.beta_q_projected.direct));
    EXPECT_EQ(p.beta_q_projected.gram_ranks, ref.beta_q_projected.gram_ranks);
    // NaN where the sampled pair has no weight, in both.
    EXPECT_LE(MaxAbsDifference(p.beta_q_sampled.q, ref.beta_q_sampled.q), Relative(ref.beta_q_projected.direct));
    EXPECT_LE(MaxAbsDifference(p.beta_q_sampled.weight, ref.beta_q_sampled.weight), Tolerance(1e-9));
    EXPECT_NEAR(p.contraction.spectral_radius, ref.contraction.spectral_radius, Tolerance(1e-9));
    const double scale = 1.0 + ref.augmented.values.cwiseAbs().maxCoeff();
    EXPECT_NEAR(p.residual_w_norm, ref.residual_w_norm, Tolerance(1e-9) * scale);
    EXPECT_NEAR(p.projection_w_error, ref.projection_w_error, Tolerance(1e-9) * scale);
    EXPECT_NEAR(p.q_residual_w_norm, ref.q_residual_w_norm, Tolerance(1e-9) * scale);
  };
  n_sized(f);
  EXPECT_FALSE(p.modulus_exact);
  EXPECT_NEAR(p.contraction.modulus, f.contraction.modulus, Tolerance(1e-9) * f.contraction.modulus);
  EXPECT_EQ(p.contraction.bounded, f.contraction.bounded);
  if (f.stationary.classes.num_closed_classes() != 1) return;
  VerifyOptions explicit_options = Options(space.delay(), alpha, VerifyEngine::kExplicit, weights);
  explicit_options.solve.method = SolveMethod::kDirect;
  explicit_options.stationary.method = SolveMethod::kDirect;
  ASSERT_TRUE(RunVerify(mdp, policy, explicit_options, &e).ok());
  ++counts->with_explicit;
  EXPECT_LE(MaxAbsDifference(p.stationary.distribution, e.stationary.distribution), Tolerance(1e-9));
  if (root) {
    EXPECT_LE(MaxAbsDifference(p.augmented.values, e.augmented.values), Relative(e.augmented.values));
    EXPECT_LE(MaxAbsDifference(p.augmented.q, e.augmented.q), Relative(e.augmented.q));
  }
  n_sized(e);
  // The power method approaches the exact modulus from below.
  EXPECT_LE(p.contraction.modulus, e.contraction.modulus * (1 + Tolerance(1e-9)));
}

TEST(PetscEngineTest, IsRegisteredOnceStartedAndRefusesDelayZero) {
  const VerifyEngineEntry& entry = FindVerifyEngine(VerifyEngine::kPetsc);
  EXPECT_EQ(std::string(entry.name), "petsc");
  EXPECT_TRUE(entry.takes_delay(1).ok());
  EXPECT_EQ(entry.takes_delay(0).message(), "--engine petsc: needs --delay >= 1");
  const auto b = testing::BuildCase(testing::MakeRandomCases(1, 200, std::int64_t{1} << 40, 3, 2)[0]);
  VerifyRequest request;
  VerifyOptions o = Options(0, 0.0, VerifyEngine::kPetsc, WeightKind::kStationary);
  const Status s = VerifyRequest::Create(o, &request);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "--engine petsc: needs --delay >= 1");
}

// The per-rank estimate refuses up front (before any collective work), alike on every rank;
// it shrinks with more ranks only in its local part, and names the ranks.
TEST(PetscEngineTest, RefusesARequestThatWouldNotFitAlikeOnEveryRank) {
  const auto b = testing::BuildCase(testing::MakeRandomCases(1, 2000, std::int64_t{1} << 40, 5, 2)[0]);
  VerifyOptions o = Options(std::max(1, b.space.delay()), 0.0, VerifyEngine::kPetsc, WeightKind::kStationary);
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(b.mdp.num_states, b.mdp.num_actions, o.delay, &space).ok());
  const RowMatrix policy = SoftmaxPolicy(space, 3, 1.0);
  o.memory_limit_bytes = 1000;
  VerifyRequest request;
  const Status s = BuildVerifyRequest(b.mdp, policy, o, &request);
  EXPECT_EQ(s.code(), StatusCode::kResourceExhausted);
  EXPECT_NE(s.message().find(fmt::format("petsc, per rank of {}", PetscRanks())), std::string::npos) << s.message();
  // The ghost entries named are the largest rank's, counted exactly.
  std::int64_t first = 0, last = 0, ghost = 0;
  PetscLayoutRange(space, PetscRank(), PetscRanks(), &first, &last);
  const std::int64_t mine = PetscGhostEntries(space, first, last);
  MPI_Allreduce(&mine, &ghost, 1, MPI_INT64_T, MPI_MAX, PETSC_COMM_WORLD);
  EXPECT_NE(s.message().find(fmt::format("ghost entries {} (", ghost)), std::string::npos) << s.message();
  if (PetscRanks() == 1) {
    EXPECT_EQ(ghost, 0);
  }
  int refused = s.code() == StatusCode::kResourceExhausted ? 1 : 0, everywhere = 0;
  MPI_Allreduce(&refused, &everywhere, 1, MPI_INT, MPI_MIN, PETSC_COMM_WORLD);
  EXPECT_EQ(everywhere, 1);
}

// The layout (PetscLayoutIndex) is a bijection of [0, j), inverse to PetscContractIndex, under
// which the successors (s', a_2..a_d, a') of (s, a_1..a_d) are s' + n (p div n m) + a' j/m; the
// ghost entries of every rank's range are the n-blocks of its successors' entries that the
// range does not hold (the ranges are whole groups of n m; a dense MDP: every s' is a
// successor), none on one rank, and at most j/6 plus the two boundary groups' blocks on two
// ranks (m = 3).
TEST(PetscEngineTest, TheLayoutMakesMostSuccessorsLocal) {
  for (const int n : {5, 7}) {
    FiniteMdp mdp;
    ASSERT_TRUE(MakeGarnet(n, 3, n, 11, 0.9, &mdp).ok());  // branching n: dense rows
    for (int d = 1; d <= 4; ++d) {
      AugmentedSpace space;
      ASSERT_TRUE(AugmentedSpace::Create(n, 3, d, &space).ok());
      const std::int64_t j = space.size(), windows = space.num_windows();
      std::vector<char> seen(static_cast<std::size_t>(j), 0);
      for (std::int64_t c = 0; c < j; ++c) {
        const std::int64_t p = PetscLayoutIndex(space, c);
        ASSERT_GE(p, 0);
        ASSERT_LT(p, j);
        EXPECT_EQ(seen[p], 0) << "layout index " << p << " twice";
        seen[p] = 1;
        EXPECT_EQ(PetscContractIndex(space, p), c);
        const std::int64_t w = c % windows;
        for (int s2 = 0; s2 < n; s2 += 2)
          for (int a = 0; a < 3; ++a)
            EXPECT_EQ(PetscLayoutIndex(space, space.Index(s2, space.NextWindow(w, a))),
                      s2 + n * (p / (n * 3)) + a * (j / 3));
      }
      std::int64_t first = 0, last = 0;
      PetscLayoutRange(space, PetscRank(), PetscRanks(), &first, &last);
      EXPECT_EQ(first % (n * 3), 0);
      EXPECT_EQ(last % (n * 3), 0);
      std::set<std::int64_t> blocks;  // the n-blocks of the successors outside [first, last)
      for (std::int64_t p = first; p < last; ++p) {
        const std::int64_t c = PetscContractIndex(space, p), w = c % windows;
        const int s = space.StateOf(c), a1 = space.EffectiveAction(w, 0);
        for (SparseRowMatrix::InnerIterator it(mdp.P(a1), s); it; ++it)
          for (int a = 0; a < 3; ++a) {
            const std::int64_t next = PetscLayoutIndex(space, space.Index(static_cast<int>(it.col()), space.NextWindow(w, a)));
            if (next < first || next >= last) blocks.insert(next / n);
          }
      }
      // The ranges are whole groups: every block is in the range or out of it.
      const std::int64_t ghost = PetscGhostEntries(space, first, last);
      EXPECT_EQ(ghost, static_cast<std::int64_t>(blocks.size()) * n) << "n " << n << " d " << d;
      if (PetscRanks() == 1) {
        EXPECT_EQ(ghost, 0);
      }
      if (PetscRanks() == 2) {
        EXPECT_LE(ghost, j / 6 + 2 * 3 * n) << "n " << n << " d " << d;
      }
    }
  }
}

// The comparisons' problems: random Garnets (branching from 1: reducible chains, several
// closed classes and transient states among them) with d = 1..4 ...
template <typename Visit>
void ForEachRandomGarnet(const Visit& visit) {
  for (const auto& c : testing::MakeRandomCases(20, 1500, std::int64_t{1} << 40, 41, 1)) {
    if (c.delay == 0) continue;
    const auto b = testing::BuildCase(c);
    SCOPED_TRACE(c.Describe());
    visit(b.mdp, b.space, b.policy, c.alpha);
  }
}

// ... and the toys with d = 1..4 (at most 1500 augmented states; α = 0.5 at odd d, 0 at even
// d), each with the softmax policy of seed `policy_seed + d`.
template <typename Visit>
void ForEachToy(int policy_seed, const Visit& visit) {
  for (const std::string& name : ToyMdpNames()) {
    FiniteMdp mdp;
    ASSERT_TRUE(MakeToyMdp(name, 0.9, &mdp).ok());
    for (int d = 1; d <= 4; ++d) {
      AugmentedSpace space;
      ASSERT_TRUE(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, d, &space).ok());
      if (space.size() > 1500) continue;
      SCOPED_TRACE(fmt::format("{} d={}", name, d));
      visit(mdp, space, SoftmaxPolicy(space, policy_seed + d, 1.0), d % 2 == 1 ? 0.5 : 0.0);
    }
  }
}

// Random Garnets, stationary and uniform weights, α = 0 and α > 0.
TEST(PetscEngineTest, AgreesWithTheSingleProcessEnginesOnRandomGarnets) {
  Counts counts;
  ForEachRandomGarnet([&](const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy, double alpha) {
    for (WeightKind weights : {WeightKind::kStationary, WeightKind::kUniform})
      Compare(mdp, space, policy, alpha, weights, &counts);
  });
  EXPECT_GE(counts.compared, 20);
  EXPECT_GE(counts.with_explicit, 8);
  EXPECT_GE(counts.transient, 2);
  EXPECT_GE(counts.alpha, 8);
  EXPECT_GE(counts.uniform, 8);
}

// The toys with d = 1..4 (α = 0.5 at odd d, 0 at even d), stationary and uniform weights.
TEST(PetscEngineTest, AgreesWithTheSingleProcessEnginesOnTheToys) {
  Counts counts;
  ForEachToy(7, [&](const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy, double alpha) {
    for (WeightKind weights : {WeightKind::kStationary, WeightKind::kUniform})
      Compare(mdp, space, policy, alpha, weights, &counts);
  });
  EXPECT_GE(counts.compared, 12);
  EXPECT_GE(counts.alpha, 6);
}

// --petsc-operators assembled against the shell operators of the same engine (the same
// algorithm with P̄_π and B as MPIAIJ matrices, whose exact preallocation the engine checks as
// it builds them): every quantity of the result equal to 1e-9 relative.
void CompareAssembled(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy, double alpha,
                      WeightKind weights, Counts* counts) {
  const VerifyOptions shell_options = Options(space.delay(), alpha, VerifyEngine::kPetsc, weights);
  VerifyOptions assembled_options = shell_options;
  assembled_options.petsc_operators = PetscOperators::kAssembled;
  VerifyResult s, a;
  const Status ss = RunVerify(mdp, policy, shell_options, &s);
  const Status sa = RunVerify(mdp, policy, assembled_options, &a);
  ASSERT_EQ(ss.code(), sa.code()) << ss.message() << " | " << sa.message();
  if (!ss.ok()) return;
  ++counts->compared;
  if (weights == WeightKind::kUniform) ++counts->uniform;
  if (alpha > 0.0) ++counts->alpha;
  if (s.stationary.classes.num_transient > 0) ++counts->transient;
  if (s.stationary.classes.num_closed_classes() != 1) ++counts->several_classes;  // the lazy chain's branch
  EXPECT_NE(a.threads.find("operators assembled (MPIAIJ)"), std::string::npos) << a.threads;
  EXPECT_EQ(s.threads.find("assembled"), std::string::npos) << s.threads;
  EXPECT_EQ(a.stationary.irreducible, s.stationary.irreducible);
  EXPECT_EQ(a.stationary.classes.num_closed_classes(), s.stationary.classes.num_closed_classes());
  EXPECT_EQ(a.stationary.classes.num_transient, s.stationary.classes.num_transient);
  EXPECT_LE(MaxAbsDifference(a.stationary.distribution, s.stationary.distribution),
            Relative(s.stationary.distribution));
  EXPECT_NEAR(a.stationary.residual_l1, s.stationary.residual_l1, Tolerance(1e-9));
  EXPECT_LE(MaxAbsDifference(a.weights, s.weights), Relative(s.weights));
  if (PetscRank() == 0) {
    EXPECT_LE(MaxAbsDifference(a.augmented.values, s.augmented.values), Relative(s.augmented.values));
    EXPECT_LE(MaxAbsDifference(a.augmented.q, s.augmented.q), Relative(s.augmented.q));
  }
  // V̄'s magnitude (gathered on rank 0), for the norms' tolerance on every rank.
  double scale = 1.0 + (s.augmented.values.size() > 0 ? s.augmented.values.cwiseAbs().maxCoeff() : 0.0);
  MPI_Bcast(&scale, 1, MPI_DOUBLE, 0, PETSC_COMM_WORLD);
  EXPECT_NEAR(a.augmented.bellman_residual, s.augmented.bellman_residual, Tolerance(1e-9) * scale);
  EXPECT_EQ(a.gram.rank, s.gram.rank);
  EXPECT_LE(MaxAbsDifference(a.gram.inverse, s.gram.inverse), Relative(s.gram.inverse));
  EXPECT_LE(MaxAbsDifference(a.beta_values.m, s.beta_values.m), Relative(s.beta_values.m));
  EXPECT_LE(MaxAbsDifference(a.beta_values.direct, s.beta_values.direct), Relative(s.beta_values.direct));
  EXPECT_LE(MaxAbsDifference(a.beta_values.iterated, s.beta_values.iterated), Relative(s.beta_values.direct));
  EXPECT_LE(MaxAbsDifference(a.beta_values_least_squares, s.beta_values_least_squares),
            Relative(s.beta_values_least_squares));
  EXPECT_LE(MaxAbsDifference(a.beta_q_projected.direct, s.beta_q_projected.direct), Relative(s.beta_q_projected.direct));
  EXPECT_LE(MaxAbsDifference(a.beta_q_projected.iterated, s.beta_q_projected.iterated),
            Relative(s.beta_q_projected.direct));
  EXPECT_EQ(a.beta_q_projected.gram_ranks, s.beta_q_projected.gram_ranks);
  EXPECT_LE(MaxAbsDifference(a.beta_q_sampled.q, s.beta_q_sampled.q), Relative(s.beta_q_projected.direct));
  EXPECT_LE(MaxAbsDifference(a.beta_q_sampled.weight, s.beta_q_sampled.weight), Tolerance(1e-9));
  EXPECT_NEAR(a.contraction.spectral_radius, s.contraction.spectral_radius, 1e-12);  // from M, formed alike
  EXPECT_NEAR(a.contraction.modulus, s.contraction.modulus, Tolerance(1e-9) * s.contraction.modulus);
  EXPECT_NEAR(a.residual_w_norm, s.residual_w_norm, Tolerance(1e-9) * scale);
  EXPECT_NEAR(a.projection_w_error, s.projection_w_error, Tolerance(1e-9) * scale);
  EXPECT_NEAR(a.q_residual_w_norm, s.q_residual_w_norm, Tolerance(1e-9) * scale);
}

// Random Garnets (reducible ones among them: the lazy chain's branch) with d = 1..4, the toys
// with d = 1..4; stationary and uniform weights, α = 0 and α > 0.
TEST(PetscEngineTest, AssembledOperatorsAgreeWithTheShellOperators) {
  Counts counts;
  const auto compare = [&](const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy, double alpha) {
    for (WeightKind weights : {WeightKind::kStationary, WeightKind::kUniform})
      CompareAssembled(mdp, space, policy, alpha, weights, &counts);
  };
  ForEachRandomGarnet(compare);
  ForEachToy(3, compare);
  EXPECT_GE(counts.compared, 24);
  EXPECT_GE(counts.uniform, 10);
  EXPECT_GE(counts.alpha, 10);
  EXPECT_GE(counts.transient, 1);
  EXPECT_GE(counts.several_classes, 1);
}

// The assembled operators are counted in the per-rank estimate (on top of the shell's, which
// the default options give): at least their nonzeros at 16 bytes (b m a row of P̄_π, n a row of
// B, for the largest rank's rows), named in the breakdown; a limit between the two estimates
// refuses the assembled request alone, alike on every rank. The option is the petsc engine's.
TEST(PetscEngineTest, TheEstimateCountsTheAssembledOperators) {
  FiniteMdp mdp;
  ASSERT_TRUE(MakeGarnet(20, 3, 4, 5, 0.9, &mdp).ok());
  const double b = mdp.MaxBranching();
  for (int d = 1; d <= 5; ++d) {
    AugmentedSpace space;
    ASSERT_TRUE(AugmentedSpace::Create(20, 3, d, &space).ok());
    VerifyOptions shell = Options(d, 0.0, VerifyEngine::kPetsc, WeightKind::kStationary), assembled = shell;
    assembled.petsc_operators = PetscOperators::kAssembled;
    const MemoryEstimate es = EstimateVerifyMemory(mdp.MaxBranching(), space, VerifyEngine::kPetsc, shell);
    const MemoryEstimate ea = EstimateVerifyMemory(mdp.MaxBranching(), space, VerifyEngine::kPetsc, assembled);
    EXPECT_EQ(EstimateVerifyMemory(mdp.MaxBranching(), space, VerifyEngine::kPetsc).bytes, es.bytes);
    std::int64_t largest = 0;
    for (int k = 0; k < PetscRanks(); ++k) {
      std::int64_t first = 0, last = 0;
      PetscLayoutRange(space, k, PetscRanks(), &first, &last);
      largest = std::max(largest, last - first);
    }
    EXPECT_GE(static_cast<double>(ea.bytes) - static_cast<double>(es.bytes),
              16.0 * static_cast<double>(largest) * (b * 3 + 20))
        << "d " << d;
    EXPECT_EQ(es.breakdown.find("assembled"), std::string::npos) << es.breakdown;
    EXPECT_EQ(ea.breakdown.rfind(es.breakdown, 0), 0u) << ea.breakdown;
    EXPECT_NE(ea.breakdown.find("assembled operators"), std::string::npos) << ea.breakdown;
    if (d < 5) continue;
    const RowMatrix policy = SoftmaxPolicy(space, 3, 1.0);
    shell.memory_limit_bytes = assembled.memory_limit_bytes = (es.bytes + ea.bytes) / 2;
    VerifyRequest fits, refused;
    EXPECT_TRUE(BuildVerifyRequest(mdp, policy, shell, &fits).ok());
    const Status s = BuildVerifyRequest(mdp, policy, assembled, &refused);
    EXPECT_EQ(s.code(), StatusCode::kResourceExhausted);
    EXPECT_NE(s.message().find("assembled operators"), std::string::npos) << s.message();
    int refused_here = s.code() == StatusCode::kResourceExhausted ? 1 : 0, everywhere = 0;
    MPI_Allreduce(&refused_here, &everywhere, 1, MPI_INT, MPI_MIN, PETSC_COMM_WORLD);
    EXPECT_EQ(everywhere, 1);
  }
  VerifyOptions other = Options(2, 0.0, VerifyEngine::kMatrixFree, WeightKind::kStationary);
  other.petsc_operators = PetscOperators::kAssembled;
  VerifyRequest request;
  const Status s = VerifyRequest::Create(other, &request);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "--petsc-operators: only with --engine petsc");
}

// --petsc-modulus slepc (PetscModulus::kSlepc) against independent computations, to 1e-8
// relative: the explicit engine's exact modulus (its n x n eigenproblem) wherever both engines
// have the same weights (uniform; ρ with one closed class, its transient states weighted 0),
// and the matrix-free engine's power method wherever it stopped on its tolerance rather than
// its cap (converged); the power method is a lower bound everywhere. Everything but the
// modulus is the power-method run's quantities (n-sized, to 1e-9).
struct SlepcCounts {
  int compared = 0, exact = 0, power = 0, zero_weights = 0, above_gamma = 0, alpha = 0;
  double default_error = 0.0;  // largest relative error of the default tolerance's modulus
};

void CompareSlepc(const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy, double alpha,
                  WeightKind weights, SlepcCounts* counts) {
  VerifyOptions slepc_options = Options(space.delay(), alpha, VerifyEngine::kPetsc, weights);
  slepc_options.petsc_modulus = PetscModulus::kSlepc;
  slepc_options.slepc_tolerance = 1e-11;  // the SVD's relative residual: σ's error is far smaller
  VerifyOptions power_options = Options(space.delay(), alpha, VerifyEngine::kMatrixFree, weights);
  power_options.modulus_iterations = 5000;
  VerifyResult s, f, e;
  const Status ss = RunVerify(mdp, policy, slepc_options, &s);
  const Status sf = RunVerify(mdp, policy, power_options, &f);
  ASSERT_EQ(ss.code(), sf.code()) << ss.message() << " | " << sf.message();
  if (!sf.ok()) return;
  ++counts->compared;
  if (alpha > 0.0) ++counts->alpha;
  EXPECT_EQ(s.modulus_method.rfind("slepc svd ", 0), 0u) << s.modulus_method;
  EXPECT_EQ(f.modulus_method, "power");
  EXPECT_FALSE(s.modulus_exact);
  EXPECT_TRUE(s.contraction.bounded);
  EXPECT_GE(s.modulus_iterations, 1);
  EXPECT_EQ(s.modulus_change, 1e-11);  // the SVD's tolerance: slepc_tolerance
  EXPECT_NEAR(s.contraction.spectral_radius, f.contraction.spectral_radius, Tolerance(1e-9));
  EXPECT_LE(MaxAbsDifference(s.beta_values.direct, f.beta_values.direct), Relative(f.beta_values.direct));
  EXPECT_NEAR(s.residual_w_norm, f.residual_w_norm, Tolerance(1e-9) * (1.0 + f.augmented.values.cwiseAbs().maxCoeff()));
  const double modulus = s.contraction.modulus;
  EXPECT_LE(f.contraction.modulus, modulus * (1 + Tolerance(1e-10))) << "the power method is a lower bound";
  const bool zero_weights = (f.weights.array() == 0.0).any();
  bool compared = false;
  if (f.modulus_iterations < power_options.modulus_iterations) {
    ++counts->power;
    compared = true;
    EXPECT_NEAR(modulus, f.contraction.modulus, 1e-8 * f.contraction.modulus)
        << "power method: " << f.modulus_iterations << " iterations, last change " << f.modulus_change;
  }
  if (weights == WeightKind::kUniform || f.stationary.classes.num_closed_classes() == 1) {
    VerifyOptions explicit_options = Options(space.delay(), alpha, VerifyEngine::kExplicit, weights);
    explicit_options.solve.method = SolveMethod::kDirect;
    explicit_options.stationary.method = SolveMethod::kDirect;
    ASSERT_TRUE(RunVerify(mdp, policy, explicit_options, &e).ok());
    ASSERT_TRUE(e.contraction.bounded);
    EXPECT_EQ(e.modulus_method, "dense");
    ++counts->exact;
    compared = true;
    EXPECT_NEAR(modulus, e.contraction.modulus, 1e-8 * e.contraction.modulus);
    // The default tolerance (1e-6) is a residual test: the singular value itself comes out
    // within 1e-9 of the exact one.
    VerifyOptions default_options = Options(space.delay(), alpha, VerifyEngine::kPetsc, weights);
    default_options.petsc_modulus = PetscModulus::kSlepc;
    VerifyResult loose;
    ASSERT_TRUE(RunVerify(mdp, policy, default_options, &loose).ok());
    EXPECT_EQ(loose.modulus_change, VerifyOptions().slepc_tolerance);
    const double error = std::abs(loose.contraction.modulus - e.contraction.modulus) / e.contraction.modulus;
    EXPECT_LE(error, 1e-9) << "default SLEPc tolerance";
    counts->default_error = std::max(counts->default_error, error);
    if (weights == WeightKind::kUniform && e.contraction.modulus > mdp.discount * (1 + 1e-6)) ++counts->above_gamma;
  }
  if (zero_weights && compared) ++counts->zero_weights;
}

TEST(PetscEngineTest, TheSlepcModulusIsTheExactOneAndThePowerMethods) {
  if (!PetscEngineHasSlepc()) {  // a build without SLEPc refuses it
    FiniteMdp mdp;
    ASSERT_TRUE(MakeToyMdp("two-state", 0.9, &mdp).ok());
    AugmentedSpace space;
    ASSERT_TRUE(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, 2, &space).ok());
    VerifyOptions o = Options(2, 0.0, VerifyEngine::kPetsc, WeightKind::kStationary);
    o.petsc_modulus = PetscModulus::kSlepc;
    VerifyResult r;
    const Status s = RunVerify(mdp, SoftmaxPolicy(space, 1, 1.0), o, &r);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
    EXPECT_EQ(s.message(), kNoSlepcMessage);
    GTEST_SKIP() << "no SLEPc in this build";
  }
  SlepcCounts counts;
  const auto compare = [&](const FiniteMdp& mdp, const AugmentedSpace& space, const RowMatrix& policy, double alpha) {
    for (WeightKind weights : {WeightKind::kStationary, WeightKind::kUniform})
      CompareSlepc(mdp, space, policy, alpha, weights, &counts);
  };
  ForEachRandomGarnet(compare);
  ForEachToy(7, compare);
  if (PetscRank() == 0)
    std::printf("slepc modulus: %d compared, %d with the exact modulus, %d with a converged power method, %d with "
                "zero weights, %d above gamma, %d with alpha > 0; default tolerance: largest relative error %.1e\n",
                counts.compared, counts.exact, counts.power, counts.zero_weights, counts.above_gamma, counts.alpha,
                counts.default_error);
  EXPECT_GE(counts.compared, 30);
  EXPECT_GE(counts.exact, 20);
  EXPECT_GE(counts.power, 20);
  EXPECT_GE(counts.zero_weights, 1);
  EXPECT_GE(counts.above_gamma, 1);
  EXPECT_GE(counts.alpha, 10);
}

// The option and its memory: refused for the other engines (named as the CLI spells it), and
// counted by the petsc engine's per-rank estimate (SLEPc's bases: more than the power method).
TEST(PetscEngineTest, TheSlepcModulusIsPetscOnlyAndCountedInTheEstimate) {
  VerifyOptions o = Options(2, 0.0, VerifyEngine::kMatrixFree, WeightKind::kStationary);
  o.petsc_modulus = PetscModulus::kSlepc;
  VerifyRequest refused;
  const Status s = VerifyRequest::Create(o, &refused);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "--petsc-modulus: only with --engine petsc");
  FiniteMdp mdp;
  ASSERT_TRUE(MakeGarnet(9, 3, 3, 17, 0.9, &mdp).ok());
  std::uint64_t bytes[2] = {0, 0};
  for (int k = 0; k < 2; ++k) {
    VerifyOptions p = Options(4, 0.0, VerifyEngine::kPetsc, WeightKind::kStationary);
    p.petsc_modulus = k == 0 ? PetscModulus::kPower : PetscModulus::kSlepc;
    VerifyRequest request;
    ASSERT_TRUE(VerifyRequest::Create(p, &request).ok());
    ASSERT_TRUE(request.SetMdp(mdp).ok());
    bytes[k] = request.memory().bytes;
  }
  EXPECT_GT(bytes[1], bytes[0]);
}

// The CLI's way (split results, each rank building only its rows of the policy) against the
// gathered way: the same numbers on every rank's rows, and a document written piece by piece
// from the ranks (rank 0 asking, the others serving) that is byte for byte the document
// written from the gathered arrays (timings zeroed in both: they are the only difference).
TEST(PetscEngineTest, TheSplitDocumentIsTheGatheredDocumentByteForByte) {
  const bool root = PetscRank() == 0;
  FiniteMdp mdp;
  ASSERT_TRUE(MakeGarnet(9, 3, 3, 17, 0.9, &mdp).ok());
  for (WeightKind weights : {WeightKind::kStationary, WeightKind::kUniform}) {
    AugmentedSpace space;
    ASSERT_TRUE(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, 3, &space).ok());
    const VerifyOptions o = Options(3, 0.4, VerifyEngine::kPetsc, weights);
    const RowMatrix whole = SoftmaxPolicy(space, 5, 1.0);
    std::int64_t first = 0, last = 0;
    PetscOwnedRange(space.size(), &first, &last);
    const RowMatrix rows = SoftmaxPolicyRows(space, 5, 1.0, first, last);
    ASSERT_EQ(rows.rows(), last - first);
    EXPECT_EQ(MaxAbsDifference(rows, RowMatrix(whole.middleRows(first, last - first))), 0.0);
    VerifyRequest request;
    ASSERT_TRUE(VerifyRequest::Create(o, &request).ok());
    ASSERT_TRUE(request.SetMdp(mdp).ok());
    EXPECT_EQ(request.SetPolicyRows(rows, first).code(), StatusCode::kInvalidArgument);  // not split yet
    request.set_split_results(true);
    ASSERT_TRUE(request.SetPolicyRows(rows, first).ok());
    VerifyResult split, gathered, generated;
    ASSERT_TRUE(RunVerify(request, &split).ok());
    ASSERT_TRUE(RunVerify(mdp, whole, o, &gathered).ok());
    // The CLI's way now: the engine generates each rank's rows itself, in its layout; the
    // same rows, so the same numbers to the bit.
    VerifyRequest by_engine;
    ASSERT_TRUE(VerifyRequest::Create(o, &by_engine).ok());
    ASSERT_TRUE(by_engine.SetMdp(mdp).ok());
    const GeneratedPolicy softmax{true, 5, 1.0};
    EXPECT_EQ(by_engine.SetGeneratedPolicy(softmax).code(), StatusCode::kInvalidArgument);  // not split yet
    by_engine.set_split_results(true);
    EXPECT_EQ(by_engine.SetGeneratedPolicy(GeneratedPolicy{true, 5, 1e-310}).code(), StatusCode::kInvalidArgument);
    EXPECT_FALSE(by_engine.complete());
    ASSERT_TRUE(by_engine.SetGeneratedPolicy(softmax).ok());
    EXPECT_TRUE(by_engine.policy_generated());
    EXPECT_EQ(by_engine.policy().size(), 0);
    ASSERT_TRUE(RunVerify(by_engine, &generated).ok());
    ASSERT_TRUE(generated.rows_split);
    EXPECT_EQ(generated.rows_first, first);
    EXPECT_TRUE(generated.stationary.distribution == split.stationary.distribution);
    EXPECT_TRUE(generated.weights == split.weights);
    EXPECT_TRUE(generated.augmented.values == split.augmented.values);
    EXPECT_TRUE(generated.augmented.q == split.augmented.q);
    EXPECT_TRUE(generated.beta_values.direct == split.beta_values.direct);
    EXPECT_TRUE(generated.beta_q_sampled.weight == split.beta_q_sampled.weight);
    EXPECT_TRUE(generated.beta_q_projected.direct == split.beta_q_projected.direct);
    EXPECT_EQ(generated.contraction.modulus, split.contraction.modulus);
    EXPECT_EQ(generated.residual_w_norm, split.residual_w_norm);
    ASSERT_TRUE(split.rows_split);
    EXPECT_FALSE(gathered.rows_split);
    EXPECT_EQ(split.rows_first, first);
    ASSERT_EQ(split.augmented.values.size(), last - first);
    EXPECT_EQ(split.stationary.classes.num_transient, gathered.stationary.classes.num_transient);
    EXPECT_EQ(MaxAbsDifference(split.stationary.distribution,
                               Eigen::VectorXd(gathered.stationary.distribution.segment(first, last - first))),
              0.0);
    EXPECT_EQ(MaxAbsDifference(split.weights, Eigen::VectorXd(gathered.weights.segment(first, last - first))), 0.0);
    for (VerifyResult* r : {&split, &gathered}) {
      for (auto& phase : r->phase_seconds) phase.second = 0.0;
      r->seconds_total = r->seconds_sampled = r->seconds_modulus = 0.0;
    }
    const std::string base = (std::filesystem::temp_directory_path() /
                              fmt::format("bpql_petsc_split_{}_{}", ::getpid(), static_cast<int>(weights)))
                                 .string();
    if (!root) {
      EXPECT_TRUE(ServeSplitResult(split).ok());
      continue;
    }
    const Status written = WriteVerifyResultFile(base + ".split.json", mdp, split);
    EndSplitResult(written);
    ASSERT_TRUE(written.ok()) << written.message();
    EXPECT_EQ(split.values_min, gathered.augmented.values.minCoeff());
    EXPECT_EQ(split.rho_max, gathered.stationary.distribution.maxCoeff());
    ASSERT_TRUE(WriteVerifyResultFile(base + ".gathered.json", mdp, gathered).ok());
    const auto read = [](const std::string& path) {
      std::ifstream in(path, std::ios::binary);
      return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    };
    const std::string a = read(base + ".split.json"), b = read(base + ".gathered.json");
    EXPECT_GT(a.size(), 1000u);
    EXPECT_TRUE(a == b) << "the split document differs from the gathered one (" << a.size() << " and " << b.size()
                        << " bytes)";
    std::filesystem::remove(base + ".split.json");
    std::filesystem::remove(base + ".gathered.json");
  }
}

// With its rows alone, a policy with a zero probability is refused alike on every rank (its
// classes would need the whole policy); with the whole policy it is run.
TEST(PetscEngineTest, RefusesSplitPolicyRowsWithZerosAlikeOnEveryRank) {
  FiniteMdp mdp;
  ASSERT_TRUE(MakeGarnet(6, 2, 2, 3, 0.9, &mdp).ok());
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(mdp.num_states, mdp.num_actions, 2, &space).ok());
  RowMatrix whole = RowMatrix::Constant(space.size(), 2, 0.5);
  whole.row(space.size() - 1) << 1.0, 0.0;  // on the last rank only
  std::int64_t first = 0, last = 0;
  PetscOwnedRange(space.size(), &first, &last);
  const RowMatrix rows = whole.middleRows(first, last - first);
  const VerifyOptions o = Options(2, 0.0, VerifyEngine::kPetsc, WeightKind::kStationary);
  VerifyRequest request;
  ASSERT_TRUE(VerifyRequest::Create(o, &request).ok());
  ASSERT_TRUE(request.SetMdp(mdp).ok());
  request.set_split_results(true);
  ASSERT_TRUE(request.SetPolicyRows(rows, first).ok());
  VerifyResult r;
  const Status s = RunVerify(request, &r);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("need the whole policy"), std::string::npos) << s.message();
  VerifyRequest with_whole;
  ASSERT_TRUE(VerifyRequest::Create(o, &with_whole).ok());
  ASSERT_TRUE(with_whole.SetMdp(mdp).ok());
  with_whole.set_split_results(true);
  ASSERT_TRUE(with_whole.SetPolicy(whole).ok());
  VerifyResult w, f;
  ASSERT_TRUE(RunVerify(with_whole, &w).ok());
  ASSERT_TRUE(RunVerify(mdp, whole, Options(2, 0.0, VerifyEngine::kMatrixFree, WeightKind::kStationary), &f).ok());
  EXPECT_EQ(w.stationary.classes.num_transient, f.stationary.classes.num_transient);
  EXPECT_LE(MaxAbsDifference(w.stationary.distribution, Eigen::VectorXd(f.stationary.distribution.segment(first, last - first))),
            Tolerance(1e-9));
  if (PetscRank() == 0) EndSplitResult(Status::Ok());
  else EXPECT_TRUE(ServeSplitResult(w).ok());
}

}  // namespace
}  // namespace bpql

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  if (!bpql::StartPetscRuntime().ok()) return 1;
  if (bpql::PetscRank() != 0) {
    ::testing::TestEventListeners& listeners = ::testing::UnitTest::GetInstance()->listeners();
    delete listeners.Release(listeners.default_result_printer());
  }
  int failed = RUN_ALL_TESTS() != 0 ? 1 : 0, any = 0;
  MPI_Allreduce(&failed, &any, 1, MPI_INT, MPI_MAX, PETSC_COMM_WORLD);
  bpql::StopPetscRuntime();
  return any;
}
