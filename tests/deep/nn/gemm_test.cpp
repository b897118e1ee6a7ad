// The packed AVX-512 product against a plain double-precision triple loop, over shapes that
// cross every blocking edge (rows of 32, columns of 12, inner blocks of 256, column blocks of
// 516), both operand orientations, padded leading dimensions and each fused epilogue.
#include "deep/nn/gemm.hpp"  // private header (src/deep)

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <tuple>
#include <vector>

#include "bpql/support/random.hpp"
#include "test_util.hpp"

namespace bpql::deep {
namespace {

// The backend is chosen at run time: the kernel exactly when it is compiled in (CMake option
// BPQL_AVX512_KERNEL), the CPU has the instructions it uses and BPQL_GEMM=eigen is not set.
TEST(GemmDispatchTest, KernelChosenByBuildCpuAndEnvironment) {
  __builtin_cpu_init();
  const bool cpu = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
                   __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512dq") &&
                   __builtin_cpu_supports("fma");
  const char* choice = std::getenv("BPQL_GEMM");
  const bool forced_off = choice != nullptr && std::strcmp(choice, "eigen") == 0;
  EXPECT_EQ(GemmAvailable(), BPQL_AVX512_KERNEL && cpu && !forced_off);
  if (!GemmAvailable()) {
    EXPECT_EQ(GemmMultiplyAddsOnThisThread(), 0);
  }
}

struct Shape {
  int m, n, k;
};

// Float accumulation of k products errs by at most about k * 6e-8 relative to the sum of the
// terms' magnitudes (plus one rounding of the bias); allow three times that.
double Bound(int k) { return testing::Tolerance(2e-7 * (k + 1)); }

// The operands of C = op(A) op(B), no epilogue.
GemmArgs Product(int m, int n, int k, const float* a, int lda, bool a_trans, const float* b, int ldb, bool b_trans,
                 float* c, int ldc) {
  GemmArgs g;
  g.m = m;
  g.n = n;
  g.k = k;
  g.a = a;
  g.lda = lda;
  g.a_trans = a_trans;
  g.b = b;
  g.ldb = ldb;
  g.b_trans = b_trans;
  g.c = c;
  g.ldc = ldc;
  return g;
}

class GemmTest : public ::testing::TestWithParam<std::tuple<Shape, bool, bool>> {};

TEST_P(GemmTest, MatchesDoubleReference) {
  if (!GemmAvailable()) GTEST_SKIP() << "AVX-512 kernel not available (not built, no AVX-512 on this CPU, or BPQL_GEMM=eigen)";
  const auto [shape, a_trans, b_trans] = GetParam();
  const int m = shape.m, n = shape.n, k = shape.k;
  Rng rng(static_cast<std::uint64_t>(m * 7919 + n * 104729 + k * 31 + a_trans * 2 + b_trans));
  // Leading dimensions larger than needed, so that strides and sizes are not confused.
  const int lda = (a_trans ? k : m) + 3, ldb = (b_trans ? n : k) + 5, ldc = m + 2, ldmask = m + 1;
  std::vector<float> a(static_cast<std::size_t>(lda) * (a_trans ? m : k) + 1),
      b(static_cast<std::size_t>(ldb) * (b_trans ? k : n) + 1), bias(static_cast<std::size_t>(m)),
      mask(static_cast<std::size_t>(ldmask) * n);
  for (float& x : a) x = static_cast<float>(rng.Normal());
  for (float& x : b) x = static_cast<float>(rng.Normal());
  for (float& x : bias) x = static_cast<float>(rng.Normal());
  for (float& x : mask) x = rng.Uniform(0, 1) < 0.5 ? 0.0f : static_cast<float>(rng.Uniform(0.1, 1));
  auto A = [&](int i, int p) { return double(a_trans ? a[p + std::size_t(i) * lda] : a[i + std::size_t(p) * lda]); };
  auto B = [&](int p, int j) { return double(b_trans ? b[j + std::size_t(p) * ldb] : b[p + std::size_t(j) * ldb]); };

  for (int epilogue = 0; epilogue < 3; ++epilogue) {  // plain, bias + ReLU, mask
    const float sentinel = 12345.0f;  // C's padding rows must stay untouched
    std::vector<float> c(static_cast<std::size_t>(ldc) * n, sentinel);
    GemmArgs g = Product(m, n, k, a.data(), lda, a_trans, b.data(), ldb, b_trans, c.data(), ldc);
    if (epilogue == 1) {
      g.bias = bias.data();
      g.relu = true;
    }
    if (epilogue == 2) {
      g.mask = mask.data();
      g.ldmask = ldmask;
    }
    Gemm(g);
    double worst = 0.0;
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < m; ++i) {
        double want = epilogue == 1 ? bias[i] : 0.0;
        double scale = 1.0;
        for (int p = 0; p < k; ++p) {
          want += A(i, p) * B(p, j);
          scale += std::abs(A(i, p) * B(p, j));
        }
        if (epilogue == 1) want = std::max(want, 0.0);
        if (epilogue == 2 && !(mask[i + std::size_t(j) * ldmask] > 0.0f)) want = 0.0;
        worst = std::max(worst, std::abs(c[i + std::size_t(j) * ldc] - want) / scale);
      }
      for (int i = m; i < ldc; ++i) ASSERT_EQ(c[i + std::size_t(j) * ldc], sentinel) << "row " << i << " col " << j;
    }
    EXPECT_LE(worst, Bound(k)) << "m=" << m << " n=" << n << " k=" << k << " epilogue " << epilogue;
  }
}

// A NaN in the input reaches the output through the fused ReLU (it must not be clipped to 0,
// which would hide a diverging run), and only in the columns it feeds.
TEST(GemmNanTest, ReluPropagatesNan) {
  if (!GemmAvailable()) GTEST_SKIP() << "AVX-512 kernel not available (not built, no AVX-512 on this CPU, or BPQL_GEMM=eigen)";
  const int m = 40, n = 14, k = 9;
  std::vector<float> a(static_cast<std::size_t>(m) * k, 0.5f), b(static_cast<std::size_t>(k) * n, -1.0f),
      bias(static_cast<std::size_t>(m), 0.0f), c(static_cast<std::size_t>(m) * n, 0.0f);
  b[3 + 5 * k] = std::nanf("");  // B(3, 5): column 5 of C becomes NaN
  GemmArgs g = Product(m, n, k, a.data(), m, false, b.data(), k, false, c.data(), m);
  g.bias = bias.data();
  g.relu = true;
  Gemm(g);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < m; ++i) {
      const float v = c[i + static_cast<std::size_t>(j) * m];
      if (j == 5)
        EXPECT_TRUE(std::isnan(v)) << i;
      else
        EXPECT_EQ(v, 0.0f) << i << "," << j;  // 0.5 * 9 * (-1) < 0, clipped by the ReLU
    }
}

INSTANTIATE_TEST_SUITE_P(
    Shapes, GemmTest,
    ::testing::Combine(::testing::Values(Shape{1, 1, 1}, Shape{16, 12, 1}, Shape{17, 13, 15}, Shape{31, 11, 17},
                                         Shape{33, 25, 16}, Shape{64, 24, 0}, Shape{71, 40, 23},
                                         Shape{256, 36, 257}, Shape{40, 530, 33}, Shape{290, 14, 520}),
                       ::testing::Bool(), ::testing::Bool()));

}  // namespace
}  // namespace bpql::deep
