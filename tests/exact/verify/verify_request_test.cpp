// The verify request: every refusal made once, by the stage that first has what it needs,
// with the message the CLI has always printed; and the request RunVerify runs is the one
// BuildVerifyRequest checked.
#include "bpql/verify/verify_request.hpp"

#include <utility>

#include <gtest/gtest.h>

#include "bpql/delay/policy.hpp"
#include "bpql/verify/verify.hpp"
#include "random_cases.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

testing::BuiltCase SmallCase(int delay) {
  testing::BuiltCase b;
  if (!MakeGarnet(5, 2, 3, 3, 0.9, &b.mdp).ok()) std::abort();
  if (!AugmentedSpace::Create(5, 2, delay, &b.space).ok()) std::abort();
  b.policy = SoftmaxPolicy(b.space, 4, 1.0);
  return b;
}

VerifyOptions OptionsFor(int delay) {
  VerifyOptions o;
  o.delay = delay;
  return o;
}

// Each bad option is refused by Create with exactly ValidateVerifyOptions' message (the one
// the CLI prints), and by the all-at-once paths with the same status.
TEST(VerifyRequestTest, BadOptionsAreRefusedAtCreateWithTheirMessage) {
  struct Case {
    const char* what;
    void (*spoil)(VerifyOptions*);
    const char* message;
  };
  const Case cases[] = {
      {"delay", [](VerifyOptions* o) { o->delay = -1; }, "--delay: -1 is negative"},
      {"alpha", [](VerifyOptions* o) { o->alpha = -1.0; }, "--alpha: -1 must be finite and >= 0"},
      {"alpha nan", [](VerifyOptions* o) { o->alpha = std::nan(""); }, "--alpha: nan must be finite and >= 0"},
      {"tolerance", [](VerifyOptions* o) { o->iteration.tolerance = 0.0; }, "--tolerance: 0 is not in (0, 1)"},
      {"max iterations", [](VerifyOptions* o) { o->iteration.max_iterations = 0; }, "--max-iterations: 0 must be positive"},
      {"krylov", [](VerifyOptions* o) { o->krylov_tolerance = 2.0; }, "--krylov-tolerance: 2 is not in (0, 1)"},
      {"modulus", [](VerifyOptions* o) { o->modulus_iterations = 0; }, "--modulus-iterations: 0 must be positive"},
      {"explicit limit", [](VerifyOptions* o) { o->explicit_limit = -1; }, "--explicit-limit: -1 is negative"},
      {"direct limit", [](VerifyOptions* o) { o->solve.direct_limit = -1; }, "--direct-limit: -1 is negative"},
      {"engine", [](VerifyOptions* o) { o->engine = VerifyEngine::kMatrixFree; o->delay = 0; },
       "--engine matrix-free: needs --delay >= 1"},
  };
  const auto b = SmallCase(1);
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    VerifyOptions o = OptionsFor(1);
    c.spoil(&o);
    EXPECT_EQ(ValidateVerifyOptions(o).message(), c.message);
    VerifyRequest request;
    const Status created = VerifyRequest::Create(o, &request);
    EXPECT_EQ(created.code(), StatusCode::kInvalidArgument);
    EXPECT_EQ(created.message(), c.message);
    EXPECT_FALSE(request.complete());
    const Status built = BuildVerifyRequest(b.mdp, b.policy, o, &request);
    EXPECT_EQ(built.message(), c.message);
    VerifyResult r;
    EXPECT_EQ(RunVerify(b.mdp, b.policy, o, &r).message(), c.message);
  }
}

TEST(VerifyRequestTest, StagesRunInOrder) {
  const auto b = SmallCase(1);
  VerifyRequest request;
  EXPECT_EQ(request.SetMdp(b.mdp).code(), StatusCode::kInvalidArgument);
  ASSERT_TRUE(VerifyRequest::Create(OptionsFor(1), &request).ok());
  EXPECT_EQ(request.SetPolicy(b.policy).code(), StatusCode::kInvalidArgument);
  VerifyResult r;
  EXPECT_EQ(RunVerify(request, &r).code(), StatusCode::kInvalidArgument);
  ASSERT_TRUE(request.SetMdp(b.mdp).ok());
  EXPECT_EQ(request.space().size(), b.space.size());
  EXPECT_FALSE(request.complete());
  ASSERT_TRUE(request.SetPolicy(b.policy).ok());
  EXPECT_TRUE(request.complete());
  EXPECT_TRUE(RunVerify(request, &r).ok());
}

// A policy of the wrong shape or not stochastic: refused by SetPolicy with ValidatePolicy's
// message, and the one-call RunVerify gives that same message (the check is made once).
TEST(VerifyRequestTest, BadPoliciesAreRefusedOnceWithValidatePolicysMessage) {
  const auto b = SmallCase(2);
  RowMatrix short_policy = b.policy.topRows(b.policy.rows() - 1);
  RowMatrix not_stochastic = b.policy;
  not_stochastic(3, 0) += 0.25;
  RowMatrix negative = b.policy;
  negative(0, 0) = -negative(0, 0);
  for (const RowMatrix* policy : {&short_policy, &not_stochastic, &negative}) {
    const Status expected = ValidatePolicy(*policy, b.space, "policy");
    ASSERT_FALSE(expected.ok());
    VerifyRequest request;
    const Status built = BuildVerifyRequest(b.mdp, *policy, OptionsFor(2), &request);
    EXPECT_EQ(built.code(), expected.code());
    EXPECT_EQ(built.message(), expected.message());
    VerifyResult r;
    EXPECT_EQ(RunVerify(b.mdp, *policy, OptionsFor(2), &r).message(), expected.message());
  }
}

TEST(VerifyRequestTest, FileWeightsMustHaveOnePerAugmentedState) {
  const auto b = SmallCase(1);
  VerifyOptions o = OptionsFor(1);
  o.weight_kind = WeightKind::kFile;
  o.weight_source = "w.json";
  o.file_weights = Eigen::VectorXd::Constant(3, 1.0 / 3.0);
  VerifyRequest request;
  const Status st = BuildVerifyRequest(b.mdp, b.policy, o, &request);
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(st.message(), "w.json: 3 weights for 10 augmented states");
  // Set between the stages, as the CLI does once j is known.
  ASSERT_TRUE(VerifyRequest::Create(o, &request).ok());
  ASSERT_TRUE(request.SetMdp(b.mdp).ok());
  request.set_file_weights(Eigen::VectorXd::Constant(10, 0.1));
  ASSERT_TRUE(request.SetPolicy(b.policy).ok());
  VerifyResult r;
  ASSERT_TRUE(RunVerify(request, &r).ok());
  EXPECT_EQ(r.weights, Eigen::VectorXd::Constant(10, 0.1));
  EXPECT_EQ(r.weight_source, "w.json");
}

TEST(VerifyRequestTest, OverflowingValuesAreRefusedBeforeAnyWork) {
  auto b = SmallCase(1);
  b.mdp.rewards(0, 0) = -1e308;
  VerifyRequest request;
  const Status st = BuildVerifyRequest(b.mdp, b.policy, OptionsFor(1), &request);
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << "refused input (exit 2), not a non-finite result (exit 3)";
  EXPECT_NE(st.message().find("values would overflow"), std::string::npos) << st.message();
}

// The size check before the MDP exists and the one on the MDP agree: same engine, same
// estimate, same verdict against any limit (a limit just below the estimate refuses, one at it
// accepts), over random sizes and both engine choices.
TEST(VerifyRequestTest, SizeCheckBeforeTheMdpAgreesWithTheOneOnIt) {
  for (const auto& c : testing::MakeRandomCases(30, 5000, std::int64_t{1} << 40, 23)) {
    SCOPED_TRACE(c.Describe());
    const auto b = testing::BuildCase(c);
    for (VerifyEngine engine : {VerifyEngine::kAuto, VerifyEngine::kExplicit, VerifyEngine::kMatrixFree}) {
      if (engine == VerifyEngine::kMatrixFree && c.delay == 0) continue;
      VerifyOptions o = OptionsFor(c.delay);
      o.engine = engine;
      o.explicit_limit = 50;
      VerifyRequest request;
      ASSERT_TRUE(VerifyRequest::Create(o, &request).ok());
      ASSERT_TRUE(request.SetMdp(b.mdp).ok());
      EXPECT_EQ(request.engine(), ChooseVerifyEngine(b.space, o));
      EXPECT_NE(request.engine(), VerifyEngine::kAuto);
      const MemoryEstimate e = EstimateVerifyMemory(b.mdp, b.space, request.engine());
      EXPECT_EQ(request.memory().bytes, e.bytes);
      EXPECT_EQ(request.memory().breakdown, e.breakdown);
      for (std::uint64_t limit : {e.bytes - 1, e.bytes}) {
        o.memory_limit_bytes = limit;
        ASSERT_TRUE(VerifyRequest::Create(o, &request).ok());
        const Status before = request.CheckSize(c.n, c.m, b.mdp.MaxBranching());
        const Status on = request.SetMdp(b.mdp);
        EXPECT_EQ(before.code(), on.code());
        EXPECT_EQ(before.message(), on.message());
        EXPECT_EQ(on.ok(), limit == e.bytes) << on.message();
      }
    }
  }
}

TEST(VerifyRequestTest, AutoPicksMatrixFreeAboveTheExplicitLimitUnderDelay) {
  AugmentedSpace small, large, undelayed;
  ASSERT_TRUE(AugmentedSpace::Create(5, 2, 2, &small).ok());     // j = 20
  ASSERT_TRUE(AugmentedSpace::Create(5, 2, 3, &large).ok());     // j = 40
  ASSERT_TRUE(AugmentedSpace::Create(50, 2, 0, &undelayed).ok());  // j = 50, d = 0
  VerifyOptions o;
  o.explicit_limit = 30;
  EXPECT_EQ(ChooseVerifyEngine(small, o), VerifyEngine::kExplicit);
  EXPECT_EQ(ChooseVerifyEngine(large, o), VerifyEngine::kMatrixFree);
  EXPECT_EQ(ChooseVerifyEngine(undelayed, o), VerifyEngine::kExplicit);
  o.engine = VerifyEngine::kExplicit;
  EXPECT_EQ(ChooseVerifyEngine(large, o), VerifyEngine::kExplicit);
}

TEST(VerifyRequestTest, WeightWordsNameTheirKindAndAnythingElseIsAFile) {
  EXPECT_EQ(ParseWeightKind("stationary"), WeightKind::kStationary);
  EXPECT_EQ(ParseWeightKind("uniform"), WeightKind::kUniform);
  EXPECT_EQ(ParseWeightKind("weights.json"), WeightKind::kFile);
  EXPECT_EQ(ParseWeightKind("array"), WeightKind::kFile);
}

}  // namespace
}  // namespace bpql
