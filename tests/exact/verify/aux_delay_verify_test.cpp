// RunAuxDelay and CheckAuxDelayRequest (include/bpql/verify/aux_delay_verify.hpp): the
// result beside a verify result (n = 0 equal to its beta objects, n = d to V̄ and Q̄, the
// residuals' identities), the refusals before any work, and the JSON object's keys.
#include "bpql/verify/aux_delay_verify.hpp"

#include <gtest/gtest.h>

#include "bpql/delay/policy.hpp"
#include "random_cases.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

using testing::MaxAbsDifference;
using testing::Tolerance;

struct Fixture {
  FiniteMdp mdp;
  RowMatrix policy;
  VerifyRequest request;
  VerifyResult result;
};

void Build(int delay, VerifyOptions options, Fixture* f) {
  ASSERT_TRUE(MakeGarnet(6, 2, 3, 11, 0.9, &f->mdp).ok());
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(6, 2, delay, &space).ok());
  f->policy = SoftmaxPolicy(space, 2, 1.0);
  options.delay = delay;
  ASSERT_TRUE(BuildVerifyRequest(f->mdp, f->policy, options, &f->request).ok());
  ASSERT_TRUE(RunVerify(f->request, &f->result).ok());
}

TEST(AuxDelayVerifyTest, BothEndsReproduceTheVerifyResult) {
  Fixture f;
  VerifyOptions options;
  options.alpha = 0.3;
  Build(3, options, &f);
  ASSERT_TRUE(f.result.stationary.irreducible);
  const VerifyResult& r = f.result;
  AuxDelayResult zero, full;
  ASSERT_TRUE(RunAuxDelay(f.request, r, 0, 2000, &zero).ok());
  ASSERT_TRUE(RunAuxDelay(f.request, r, 3, 2000, &full).ok());
  EXPECT_LT(MaxAbsDifference(zero.values.direct, r.beta_values.direct), Tolerance(1e-10));
  EXPECT_LT(MaxAbsDifference(zero.q_projected.direct, r.beta_q_projected.direct), Tolerance(1e-10));
  EXPECT_LT(MaxAbsDifference(zero.q_sampled.q, r.beta_q_sampled.q), Tolerance(1e-10));
  EXPECT_NEAR(zero.residual_w_norm, r.residual_w_norm, Tolerance(1e-10));
  EXPECT_NEAR(zero.projection_w_error, r.projection_w_error, Tolerance(1e-10));
  EXPECT_NEAR(zero.q_residual_w_norm, r.q_residual_w_norm, Tolerance(1e-10));
  EXPECT_EQ(zero.gram_rank, r.gram.rank);
  EXPECT_LT(MaxAbsDifference(full.values.direct, r.augmented.values), Tolerance(1e-10));
  EXPECT_LT(MaxAbsDifference(full.q_projected.direct, Eigen::MatrixXd(r.augmented.q)), Tolerance(1e-10));
  EXPECT_LT(MaxAbsDifference(full.q_sampled.q, Eigen::MatrixXd(r.augmented.q)), Tolerance(1e-10));
  EXPECT_LT(full.residual_w_norm, Tolerance(1e-10));
  EXPECT_LT(full.projection_w_error, Tolerance(1e-10));
  EXPECT_EQ(full.gram_rank, static_cast<int>(r.space.size()));
  // Residuals fall as the critic sees more (nested spans), for the projection error exactly.
  AuxDelayResult one;
  ASSERT_TRUE(RunAuxDelay(f.request, r, 1, 2000, &one).ok());
  EXPECT_LE(one.projection_w_error, zero.projection_w_error + Tolerance(1e-12));
  const nlohmann::json doc = AuxDelayJson(one);
  for (const char* key : {"aux_delay", "augmented_states", "values", "values_iterated", "q_projected", "q_sampled",
                          "q_sampled_weight", "residual_w_norm", "projection_w_error", "q_residual_w_norm",
                          "contraction", "diagnostics"})
    EXPECT_TRUE(doc.contains(key)) << key;
  EXPECT_EQ(doc["augmented_states"], 12);
  EXPECT_NE(AuxDelayReport(one, 0.9).find("Auxiliary delay n = 1"), std::string::npos);
}

TEST(AuxDelayVerifyTest, RefusesBeforeAnyWork) {
  Fixture f;
  Build(2, VerifyOptions{}, &f);
  for (int n : {-1, 3}) {
    const Status s = CheckAuxDelayRequest(f.request, n, 2000);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
    EXPECT_NE(s.message().find("--aux-delay"), std::string::npos) << s.message();
  }
  // A memory limit that the verify alone fits but the auxiliary objects do not.
  VerifyOptions tight;
  tight.memory_limit_bytes = f.request.memory().bytes + 16;
  Fixture g;
  Build(2, tight, &g);
  const Status s = CheckAuxDelayRequest(g.request, 1, 2000);
  EXPECT_EQ(s.code(), StatusCode::kResourceExhausted);
  EXPECT_NE(s.message().find("auxiliary delay 1"), std::string::npos) << s.message();
  AuxDelayResult never;
  EXPECT_EQ(RunAuxDelay(g.request, g.result, 1, 2000, &never).code(), StatusCode::kResourceExhausted);
  // The matrix-free engine never forms B_n.
  VerifyOptions free_options;
  free_options.engine = VerifyEngine::kMatrixFree;
  Fixture h;
  Build(2, free_options, &h);
  const Status refused = CheckAuxDelayRequest(h.request, 1, 2000);
  EXPECT_EQ(refused.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(refused.message().find("explicit engine"), std::string::npos) << refused.message();
}

}  // namespace
}  // namespace bpql
