#include "bpql/io/mdp_io.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>

#include "bpql/delay/policy.hpp"
#include "test_util.hpp"

namespace bpql {
namespace {

TEST(MdpIoTest, MdpRoundTripIsExact) {
  FiniteMdp mdp, back;
  ASSERT_TRUE(MakeGarnet(6, 3, 3, 5, 0.95, &mdp).ok());
  ASSERT_TRUE(ParseMdp(nlohmann::json::parse(MdpToJson(mdp).dump()), "mem", &back).ok());
  EXPECT_EQ(back.discount, mdp.discount);
  for (int a = 0; a < 3; ++a) EXPECT_EQ((Eigen::MatrixXd(back.P(a)) - Eigen::MatrixXd(mdp.P(a))).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((back.rewards - mdp.rewards).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((back.initial - mdp.initial).cwiseAbs().maxCoeff(), 0.0);
}

TEST(MdpIoTest, DuplicateTransitionEntriesAddUp) {
  const auto doc = nlohmann::json::parse(R"({"format":"bpql-mdp/1","num_states":2,"num_actions":1,"discount":0.5,
    "transitions":[[0,0,1,0.25],[0,0,1,0.75],[1,0,0,1]],"rewards":[[0],[1]]})");
  FiniteMdp mdp;
  ASSERT_TRUE(ParseMdp(doc, "dup", &mdp).ok());
  EXPECT_DOUBLE_EQ(mdp.P(0).coeff(0, 1), 1.0);
  EXPECT_DOUBLE_EQ(mdp.initial[0], 0.5);  // default uniform
}

// Issue 10 (fuzz/mdp_fuzz.cpp replaces numbers by 2^30): huge declared sizes with an empty
// transition list made the parser allocate m sparse matrices of n rows (2^30 actions: tens of GiB) before it looked at
// the rewards table, whose shape bounds n and m by the size of the file.
TEST(MdpIoTest, HugeDeclaredSizesAreRefusedBeforeAllocating) {
  for (const char* sizes : {R"("num_states": 2, "num_actions": 1073741824)", R"("num_states": 1073741824, "num_actions": 2)",
                            R"("num_states": 1073741824, "num_actions": 1073741824)"}) {
    const auto doc = nlohmann::json::parse(std::string(R"({"format":"bpql-mdp/1",)") + sizes +
                                           R"(,"discount":0.5,"transitions":[],"rewards":[[0,0],[1,1]]})");
    FiniteMdp mdp;
    const Status s = ParseMdp(doc, "huge.json", &mdp);
    ASSERT_FALSE(s.ok()) << sizes;
    EXPECT_NE(s.message().find("huge.json: rewards"), std::string::npos) << s.message();
  }
}

// Issue 10 (fuzz/weights_fuzz.cpp replaces numbers by 1e308): eight weights of 1e308 summed
// to infinity and were all normalised to 0, and the reader reported success.
TEST(MdpIoTest, LargeFiniteWeightsNormaliseWithoutOverflow) {
  const auto path = (std::filesystem::temp_directory_path() / ("bpql_weights_" + std::to_string(::getpid()) + ".json")).string();
  ASSERT_TRUE(WriteFileAtomically(path, "[1e308, 1e308, 1e308, 1e308, 1e308, 1e308, 1e308, 5e307]").ok());
  Eigen::VectorXd w;
  ASSERT_TRUE(ReadWeightsFile(path, 8, &w).ok());
  std::filesystem::remove(path);
  EXPECT_NEAR(w.sum(), 1.0, 1e-12);
  EXPECT_NEAR(w[0], 1.0 / 7.5, 1e-12);
  EXPECT_NEAR(w[7], 0.5 / 7.5, 1e-12);
}

TEST(MdpIoTest, PolicyRoundTripAndAtomicWrite) {
  AugmentedSpace space;
  ASSERT_TRUE(AugmentedSpace::Create(3, 2, 2, &space).ok());
  const RowMatrix policy = SoftmaxPolicy(space, 3, 0.7);
  const auto path = (std::filesystem::temp_directory_path() / "bpql_policy_roundtrip.json").string();
  ASSERT_TRUE(WriteFileAtomically(path, PolicyToJson(space, policy).dump()).ok());
  RowMatrix back;
  ASSERT_TRUE(ReadPolicyFile(path, space, &back).ok());
  EXPECT_EQ((back - policy).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp." + std::to_string(::getpid())));
  std::filesystem::remove(path);
}

TEST(MdpIoTest, StreamedPolicyFileReadsBackExactly) {
  for (int delay : {0, 1, 3}) {
    AugmentedSpace space;
    ASSERT_TRUE(AugmentedSpace::Create(4, 3, delay, &space).ok());
    const RowMatrix policy = SoftmaxPolicy(space, 11 + delay, 0.3);
    const auto path = (std::filesystem::temp_directory_path() / "bpql_policy_streamed.json").string();
    ASSERT_TRUE(WritePolicyFile(path, space, policy).ok());
    RowMatrix back;
    const Status st = ReadPolicyFile(path, space, &back);
    ASSERT_TRUE(st.ok()) << st.message();
    EXPECT_EQ((back - policy).cwiseAbs().maxCoeff(), 0.0) << "delay " << delay;
    nlohmann::json doc;
    ASSERT_TRUE(ReadJsonFile(path, &doc).ok());
    EXPECT_EQ(doc, PolicyToJson(space, policy)) << "delay " << delay;
    std::filesystem::remove(path);
  }
}

TEST(MdpIoTest, FailedStreamedWriteLeavesNoFile) {
  const auto path = (std::filesystem::temp_directory_path() / "no_such_folder_bpql" / "out.json").string();
  const Status st = WriteFileAtomically(path, [](std::ostream& out) { out << "{}"; });
  EXPECT_FALSE(st.ok());
  EXPECT_NE(st.message().find(path), std::string::npos) << st.message();
  EXPECT_FALSE(std::filesystem::exists(path));
}

TEST(MdpIoTest, AtomicWriteLeavesSpecialFilesInPlace) {
  ASSERT_TRUE(WriteFileAtomically("/dev/null", "{}").ok());
  EXPECT_TRUE(std::filesystem::is_character_file("/dev/null"));
}

TEST(MdpIoTest, LiftedPolicyIsBeliefWeighted) {
  FiniteMdp mdp;
  ASSERT_TRUE(MakeToyMdp("ring", 0.9, &mdp).ok());
  AugmentedSpace space, plain;
  ASSERT_TRUE(AugmentedSpace::Create(6, 2, 3, &space).ok());
  ASSERT_TRUE(AugmentedSpace::Create(6, 2, 0, &plain).ok());
  const RowMatrix state_policy = SoftmaxPolicy(plain, 9, 1.0);
  const RowMatrix belief = BeliefMatrix(mdp, space);
  const RowMatrix lifted = LiftPolicy(belief, state_policy);
  EXPECT_TRUE(ValidatePolicy(lifted, space, "lifted").ok());
  for (std::int64_t i = 0; i < space.size(); i += 5)
    for (int a = 0; a < 2; ++a) {
      double expected = 0.0;
      for (int s = 0; s < 6; ++s) expected += belief(i, s) * state_policy(s, a);
      EXPECT_NEAR(lifted(i, a), expected, testing::Tolerance(1e-15));
    }
}

}  // namespace
}  // namespace bpql
