// The explicit engine of `bpql verify`, the reference: it forms the belief matrix B (j x n)
// and the augmented chain P̄_π (sparse j x j) and computes every quantity from them with the
// operators of src/exact/operators (sparse LU or an iterative solve for V̄, the projected
// iterations and their direct solves, the exact W-norm modulus from an n x n eigenproblem).
#include <fmt/format.h>

#include <algorithm>
#include <memory>

#include "bpql/delay/policy.hpp"
#include "verify/verify_engine.hpp"

namespace bpql {

namespace {

class ExplicitEngine final : public VerifyEnginePhases {
 public:
  explicit ExplicitEngine(const VerifyRequest& request)
      : mdp_(request.mdp()), space_(request.space()), policy_(request.policy()),
        options_(request.options()) {}

  Status Prepare(VerifyResult*) override {
    chain_ = AugmentedChain(mdp_, space_, policy_);
    return Status::Ok();
  }

  Status StationaryLaw(VerifyResult* r) override {
    return StationaryDistribution(chain_, options_.stationary, &r->stationary);
  }

  Status BeliefStream(VerifyResult* r) override {
    belief_ = BeliefMatrix(mdp_, space_);
    rewards_ = AugmentedRewards(mdp_, belief_);
    soft_reward_ = SoftPolicyReward(rewards_, policy_, options_.alpha);
    // Keeps references to belief_ and r->weights: both outlive the engine's phases.
    projection_ = std::make_unique<BeliefProjection>(belief_, r->weights);
    r->gram = projection_->gram_inverse();
    return Status::Ok();
  }

  Status BetaValues(VerifyResult* r) override {
    return SolveBetaValues(*projection_, chain_, mdp_.discount, soft_reward_, options_.iteration, &r->beta_values);
  }

  Status Evaluation(VerifyResult* r) override {
    BPQL_RETURN_IF_ERROR(
        EvaluateAugmentedPolicy(mdp_, space_, chain_, rewards_, policy_, options_.alpha, options_.solve, &r->augmented));
    r->beta_values_least_squares = projection_->Coefficients(r->augmented.values);
    return Status::Ok();
  }

  Status BetaQProjected(VerifyResult* r) override {
    return SolveBetaQProjected(mdp_, space_, belief_, rewards_, policy_, r->weights, options_.alpha, options_.iteration,
                               &r->beta_q_projected);
  }

  Status BetaQSampled(VerifyResult* r) override {
    return SolveBetaQSampled(mdp_, space_, policy_, r->stationary.distribution, options_.alpha, &r->beta_q_sampled);
  }

  Status Contraction(VerifyResult* r) override {
    r->contraction = CheckContraction(*projection_, chain_, mdp_.discount, r->beta_values.m);
    return Status::Ok();
  }

  Status Residuals(VerifyResult* r) override {
    const Eigen::VectorXd& values = r->augmented.values;
    r->residual_w_norm = WNorm(values - belief_ * r->beta_values.direct, r->weights);
    r->projection_w_error = WNorm(values - projection_->Apply(values), r->weights);
    const RowMatrix q_residual = r->augmented.q - belief_ * r->beta_q_projected.direct;
    r->q_residual_w_norm = WPolicyNorm(q_residual, r->weights, policy_);
    return Status::Ok();
  }

  const char* PhaseLabel(VerifyPhase) const override { return nullptr; }  // one pass, timed as a whole
  std::string DescribeThreads() const override { return "1 thread"; }

 private:
  const FiniteMdp& mdp_;
  const AugmentedSpace& space_;
  const RowMatrix& policy_;
  const VerifyOptions& options_;
  SparseRowMatrix chain_;
  RowMatrix belief_, rewards_;
  Eigen::VectorXd soft_reward_;
  std::unique_ptr<BeliefProjection> projection_;
};

Status TakesAnyDelay(int) { return Status::Ok(); }

MemoryEstimate EstimateExplicit(int max_branching, const AugmentedSpace& space, const VerifyOptions&) {
  const double j = static_cast<double>(space.size());
  const double n = space.num_states(), m = space.num_actions();
  const double dense_nn = DenseWorkBytes(space, 0.0);
  const double b = std::max(1, max_branching);
  const double nnz = j * m * b;
  const double dense_jn = j * n * 8.0;
  const double belief = dense_jn;
  const double chain = nnz * 12.0 + j * 4.0;
  const double per_action = 3.0 * j * m * 8.0;            // policy, R̄, Q̄
  const double work = 5.0 * dense_jn + m * dense_jn;      // P̄B, Y, DB, moved/πB and the m weighted solves
  const double lu = nnz * 16.0 * 30.0;                    // sparse LU with a 30x fill allowance
  MemoryEstimate e;
  e.bytes = SaturatedBytes(belief + chain + per_action + work + lu + dense_nn);
  e.breakdown = fmt::format(
      "j = {} augmented states: belief matrix {}, augmented chain {}, work arrays {}, sparse LU {}, dense n x n work {}",
      space.size(), FormatBytes(SaturatedBytes(belief)), FormatBytes(SaturatedBytes(chain)),
      FormatBytes(SaturatedBytes(per_action + work)), FormatBytes(SaturatedBytes(lu)), FormatBytes(SaturatedBytes(dense_nn)));
  return e;
}

std::unique_ptr<VerifyEnginePhases> CreateExplicit(const VerifyRequest& request) {
  return std::make_unique<ExplicitEngine>(request);
}

}  // namespace

const VerifyEngineEntry& ExplicitEngineEntry() {
  static const VerifyEngineEntry entry{VerifyEngine::kExplicit, "explicit", &TakesAnyDelay, &EstimateExplicit,
                                       &CreateExplicit};
  return entry;
}

}  // namespace bpql
