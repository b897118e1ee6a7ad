#include "bpql/mdp.hpp"

#include <gtest/gtest.h>

namespace bpql {
namespace {

TEST(MdpTest, GarnetRowsAreStochasticWithExactBranching) {
  for (int seed = 0; seed < 20; ++seed) {
    FiniteMdp mdp;
    ASSERT_TRUE(MakeGarnet(7, 3, 4, seed, 0.9, &mdp).ok());
    for (int a = 0; a < 3; ++a)
      for (int s = 0; s < 7; ++s) {
        EXPECT_NEAR(mdp.P(a).row(s).sum(), 1.0, 1e-12);
        EXPECT_EQ(mdp.P(a).row(s).nonZeros(), 4);
      }
  }
}

TEST(MdpTest, GarnetIsReproducible) {
  FiniteMdp a, b, c;
  ASSERT_TRUE(MakeGarnet(10, 2, 3, 42, 0.9, &a).ok());
  ASSERT_TRUE(MakeGarnet(10, 2, 3, 42, 0.9, &b).ok());
  ASSERT_TRUE(MakeGarnet(10, 2, 3, 43, 0.9, &c).ok());
  EXPECT_EQ((Eigen::MatrixXd(a.P(1)) - Eigen::MatrixXd(b.P(1))).norm(), 0.0);
  EXPECT_GT((Eigen::MatrixXd(a.P(1)) - Eigen::MatrixXd(c.P(1))).norm(), 0.0);
}

TEST(MdpTest, ToysAreValid) {
  for (const auto& name : ToyMdpNames()) {
    FiniteMdp mdp;
    EXPECT_TRUE(MakeToyMdp(name, 0.9, &mdp).ok()) << name;
  }
  FiniteMdp mdp;
  EXPECT_FALSE(MakeToyMdp("nope", 0.9, &mdp).ok());
}

TEST(MdpTest, ValidationRejectsNonStochasticRows) {
  FiniteMdp mdp;
  ASSERT_TRUE(MakeToyMdp("two-state", 0.9, &mdp).ok());
  mdp.transitions[1].coeffRef(0, 0) += 1e-6;
  const Status st = ValidateMdp(mdp, "x.json");
  EXPECT_FALSE(st.ok());
  EXPECT_NE(st.message().find("x.json"), std::string::npos);
  EXPECT_NE(st.message().find("s=0, a=1"), std::string::npos);
}

}  // namespace
}  // namespace bpql
