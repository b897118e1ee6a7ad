// Adam (src/deep/nn/adam.cpp): its first step, its minimisation and its two-thread split.
#include "bpql/deep/nn/mlp.hpp"


#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "bpql/support/parallel.hpp"
#include "test_util.hpp"

namespace bpql::deep {
namespace {

Matrix RandomMatrix(int rows, int cols, Rng& rng) {
  Matrix m(rows, cols);
  for (int j = 0; j < cols; ++j)
    for (int i = 0; i < rows; ++i) m(i, j) = static_cast<float>(rng.Normal());
  return m;
}

TEST(MlpTest, AdamFirstStepIsLearningRateTimesSignAndMinimisesQuadratic) {
  Vector p(3);
  p << 1.0f, -2.0f, 0.5f;
  Vector g(3);
  g << 4.0f, -0.1f, 1e-3f;
  Adam adam(3, 0.01f);
  const Vector before = p;
  adam.Step(p, g);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(before[i] - p[i], 0.01f * (g[i] > 0 ? 1 : -1), 1e-4f);
  // Minimise 0.5 * ||p - t||^2.
  Vector t(3);
  t << 0.3f, 0.7f, -1.0f;
  Adam fresh(3, 0.05f);
  for (int k = 0; k < 2000; ++k) {
    const Vector grad = p - t;
    fresh.Step(p, grad);
  }
  EXPECT_LT((p - t).norm(), 1e-2f);
}


// Adam's step is entry-wise: split over two threads it gives the same bits as on one.
TEST(MlpTest, AdamStepIsTheSameOnTwoThreads) {
  Rng rng(4);
  const int n = 20000;
  Vector p1 = RandomMatrix(n, 1, rng).col(0), p2 = p1;
  Adam one(n), two(n);
  two.set_threads(2);
  EXPECT_EQ(two.threads(), 2);
  ResetParallelCounters();
  for (int k = 0; k < 3; ++k) {
    const Vector g = RandomMatrix(n, 1, rng).col(0);
    one.Step(p1, g);
    two.Step(p2, g);
  }
  EXPECT_EQ(GetParallelCounters().loops, 3);
  EXPECT_EQ(p1, p2);
  // A copy (as a checkpoint load makes) keeps the setting.
  const Adam copy = two;
  EXPECT_EQ(copy.threads(), 2);
}

}  // namespace
}  // namespace bpql::deep
