#include "verify/verify_engine.hpp"

#include <Eigen/LU>

#include <cstdio>
#include <cstdlib>

namespace bpql {

namespace {

// The registry: one line per engine.
using EntryFunction = const VerifyEngineEntry& (*)();
constexpr EntryFunction kEngines[] = {
    &ExplicitEngineEntry,
    &MatrixFreeEngineEntry,
    &PetscEngineEntry,
};

// The PETSc engine lives in bpql_petsc (MPI stays out of bpql_exact); until it registers, its
// slot refuses the request up front.
Status PetscNotAvailable(int) {
  return Status::InvalidArgument(
      "--engine petsc: not available here (a build with BPQL_PETSC, PETSc64 and MPI, through the bpql CLI)");
}
MemoryEstimate NoEstimate(int, const AugmentedSpace&, const VerifyOptions&) { return {}; }
std::unique_ptr<VerifyEnginePhases> NoEngine(const VerifyRequest&) { return nullptr; }
const VerifyEngineEntry kPetscUnavailable{VerifyEngine::kPetsc, "petsc", &PetscNotAvailable, &NoEstimate, &NoEngine};
const VerifyEngineEntry* g_petsc_entry = nullptr;

}  // namespace

const VerifyEngineEntry& FindVerifyEngine(VerifyEngine engine) {
  for (EntryFunction entry : kEngines)
    if (entry().id == engine) return entry();
  std::fprintf(stderr, "bpql: no verify engine is registered for value %d\n", static_cast<int>(engine));
  std::abort();
}

const VerifyEngineEntry& PetscEngineEntry() { return g_petsc_entry != nullptr ? *g_petsc_entry : kPetscUnavailable; }

void RegisterPetscEngine(const VerifyEngineEntry* entry) { g_petsc_entry = entry; }

double DenseWorkBytes(const AugmentedSpace& space, double partial_blocks) {
  const double n = space.num_states(), m = space.num_actions();
  return 8.0 * n * n * (5.0 + 5.0 * m + 3.0 + 4.0 + partial_blocks);
}

Status BetaValuesFromGramBlocks(const FiniteMdp& mdp, const std::vector<Eigen::MatrixXd>& gram_a,
                                const Eigen::MatrixXd& gram_inverse, const Eigen::VectorXd& belief_weighted_entropy,
                                double alpha, double gamma, const ProjectedIterationOptions& iteration,
                                BetaValues* out) {
  const Eigen::Index n = gram_inverse.rows();
  Eigen::MatrixXd moved = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd weighted_reward = alpha * belief_weighted_entropy;
  for (std::size_t a = 0; a < gram_a.size(); ++a) {
    moved += gram_a[a] * mdp.P(static_cast<int>(a));
    weighted_reward += gram_a[a] * mdp.rewards.col(static_cast<Eigen::Index>(a));
  }
  out->m = gram_inverse * moved;
  const Eigen::VectorXd c = gram_inverse * weighted_reward;
  Eigen::FullPivLU<Eigen::MatrixXd> lu(Eigen::MatrixXd::Identity(n, n) - gamma * out->m);
  if (!lu.isInvertible()) return Status::NumericalError("beta values: I - γ G⁺BᵀD P̄ B is singular");
  out->direct = lu.solve(c);
  out->iterated = Eigen::VectorXd::Zero(n);
  const auto step = [&](const Eigen::VectorXd& v, Eigen::VectorXd* next) { *next = c + gamma * (out->m * v); };
  RunProjectedIteration(step, gamma, iteration, &out->iterated, &out->iterations, &out->converged);
  out->max_difference = (out->direct - out->iterated).lpNorm<Eigen::Infinity>();
  return Status::Ok();
}

}  // namespace bpql
