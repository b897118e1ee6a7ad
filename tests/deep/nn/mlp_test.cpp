#include "bpql/deep/nn/mlp.hpp"


#include <unistd.h>

#include <algorithm>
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

using bpql::testing::MinorFaults;

Matrix RandomMatrix(int rows, int cols, Rng& rng) {
  Matrix m(rows, cols);
  for (int j = 0; j < cols; ++j)
    for (int i = 0; i < rows; ++i) m(i, j) = static_cast<float>(rng.Normal());
  return m;
}

// Loss = sum(C .* output); dLoss/dOutput = C.
double Loss(const Mlp& net, const Matrix& x, const Matrix& c) {
  MlpCache cache = net.MakeCache(static_cast<int>(x.cols()));
  net.Forward(x, cache);
  return (cache.output().cast<double>().array() * c.cast<double>().array()).sum();
}

// Central differences in float with step 1e-3 on a loss of order 1: truncation and rounding
// errors are both below 1e-3, ReLU kinks are crossed with negligible probability.
TEST(MlpTest, BackwardMatchesFiniteDifferences) {
  Rng rng(7);
  Mlp net({5, 16, 12, 3});
  net.InitOrthogonal(rng, std::sqrt(2.0f), 1.0f);
  for (int i = 0; i < net.num_params(); ++i) net.params()[i] += 0.1f * static_cast<float>(rng.Normal());
  const int batch = 4;
  const Matrix x = RandomMatrix(5, batch, rng);
  const Matrix c = RandomMatrix(3, batch, rng);
  MlpCache cache = net.MakeCache(batch);
  net.Forward(x, cache);
  Vector grad(net.num_params());
  Matrix d_input(5, batch);
  net.Backward(cache, c, &grad, &d_input);

  const float h = 1e-3f;
  double worst = 0.0;
  for (int i = 0; i < net.num_params(); ++i) {
    const float saved = net.params()[i];
    net.params()[i] = saved + h;
    const double up = Loss(net, x, c);
    net.params()[i] = saved - h;
    const double down = Loss(net, x, c);
    net.params()[i] = saved;
    worst = std::max(worst, std::abs((up - down) / (2 * h) - grad[i]));
  }
  EXPECT_LT(worst, 5e-3) << "parameter gradient";
  worst = 0.0;
  for (int j = 0; j < batch; ++j)
    for (int i = 0; i < 5; ++i) {
      Matrix xp = x, xm = x;
      xp(i, j) += h;
      xm(i, j) -= h;
      worst = std::max(worst, std::abs((Loss(net, xp, c) - Loss(net, xm, c)) / (2 * h) - d_input(i, j)));
    }
  EXPECT_LT(worst, 5e-3) << "input gradient";
}

TEST(MlpTest, BatchedForwardEqualsPerSampleForward) {
  Rng rng(3);
  Mlp net({4, 8, 2});
  net.InitOrthogonal(rng, 1.4f, 1.0f);
  const Matrix x = RandomMatrix(4, 6, rng);
  MlpCache batch_cache = net.MakeCache(6), one = net.MakeCache(1);
  net.Forward(x, batch_cache);
  for (int j = 0; j < 6; ++j) {
    net.Forward(x.col(j), one);
    EXPECT_LT((one.output() - batch_cache.output().col(j)).norm(), 1e-6f);
  }
}

TEST(MlpTest, OrthogonalInitHasOrthonormalRowsOrColumnsTimesGain) {
  Rng rng(11);
  Mlp net({6, 10, 3});
  net.InitOrthogonal(rng, 2.0f, 0.5f);
  const Eigen::MatrixXf w0 = net.W(0);  // 10 x 6: orthogonal columns
  EXPECT_LT((w0.transpose() * w0 - 4.0f * Eigen::MatrixXf::Identity(6, 6)).norm(), 1e-4f);
  const Eigen::MatrixXf w1 = net.W(1);  // 3 x 10: orthogonal rows
  EXPECT_LT((w1 * w1.transpose() - 0.25f * Eigen::MatrixXf::Identity(3, 3)).norm(), 1e-4f);
  EXPECT_EQ(net.b(0).norm(), 0.0f);
}

TEST(MlpTest, PolyakUpdateIsConvexCombination) {
  Rng rng(1);
  Mlp online({2, 3, 1}), target({2, 3, 1});
  online.InitOrthogonal(rng, 1.0f, 1.0f);
  target.InitOrthogonal(rng, 1.0f, 1.0f);
  const Vector before = target.params();
  target.PolyakUpdate(online, 0.995f);
  EXPECT_LT((target.params() - (0.995f * before + 0.005f * online.params())).norm(), 1e-6f);
}

// The allocation-free contract: after a warm-up pass, repeated 256x256 forward/backward passes
// (whose GEMM workspaces exceed glibc's initial mmap threshold) touch no new pages.
TEST(MlpTest, RepeatedPassesTouchNoNewPages) {
  ConfigureAllocator();
  Rng rng(2);
  Mlp net({71, 256, 256, 12});
  net.InitOrthogonal(rng, std::sqrt(2.0f), 1.0f);
  const Matrix x = RandomMatrix(71, 256, rng), d = RandomMatrix(12, 256, rng);
  MlpCache cache = net.MakeCache(256);
  Vector grad(net.num_params());
  Matrix d_input(71, 256);
  Adam adam(net.num_params());
  for (int k = 0; k < 3; ++k) {
    net.Forward(x, cache);
    net.Backward(cache, d, &grad, &d_input);
    adam.Step(net.params(), grad);
  }
  const long before = MinorFaults();
  for (int k = 0; k < 30; ++k) {
    net.Forward(x, cache);
    net.Backward(cache, d, &grad, &d_input);
    adam.Step(net.params(), grad);
  }
  EXPECT_LE(MinorFaults() - before, 4);
}

}  // namespace
}  // namespace bpql::deep

#include "deep/nn/gemm.hpp"  // private header (src/deep)
#include "bpql/deep/nn/parallel.hpp"
#include "bpql/support/parallel.hpp"

namespace bpql::deep {
namespace {

// Two threads (forward: products split by rows; backward: the delta chain on the caller and
// the weight gradients on the worker): the same results up to rounding, for networks of one
// to four layers, thin and wide.
TEST(MlpTest, TwoThreadProductsAgreeWithOneThread) {
  const std::vector<std::vector<int>> shapes = {
      {71, 256, 256, 12}, {23, 300}, {40, 96, 12}, {64, 128, 70, 128, 1}};
  for (const auto& sizes : shapes) {
    Rng rng(8);
    Mlp net(sizes);
    net.InitOrthogonal(rng, std::sqrt(2.0f), 1.0f);
    const int in = sizes.front(), out = sizes.back();
    const Matrix x = RandomMatrix(in, 256, rng), d = RandomMatrix(out, 256, rng);
    MlpCache one = net.MakeCache(256), two = net.MakeCache(256);
    Vector g1(net.num_params()), g2(net.num_params());
    Matrix dx1(in, 256), dx2(in, 256);
    net.Forward(x, one);
    net.Backward(one, d, &g1, &dx1);
    net.set_threads(2);
    net.Forward(x, two);
    net.Backward(two, d, &g2, &dx2);
    // Compared after the first pass: a fresh cache holds zero deltas, so a weight gradient
    // taken before its delta was published would show here.
    EXPECT_LT((one.output() - two.output()).norm(), 1e-5f * one.output().norm()) << sizes.size() << " layers";
    EXPECT_LT((g1 - g2).norm(), 1e-5f * g1.norm()) << sizes.size();
    EXPECT_LT((dx1 - dx2).norm(), 1e-5f * dx1.norm()) << sizes.size();
    // No fresh memory in the steady state with the worker thread (its malloc arena
    // included): page faults are what an allocation in a hot loop costs here. Which thread
    // runs which part is decided at run time, so on a loaded machine a thread may meet a
    // part's shape (and Eigen's blocking workspace, on the path without the AVX-512 kernel)
    // for the first time after the warm-up and touch a few new pages once; memory that grows
    // by even one activation matrix per pass (23 x 256 floats, 6 pages) would fault 120
    // times or more over the 20 passes. So the fewest faults of three windows of 20 passes
    // is checked: growth shows in every window, a late first touch in one (CI once saw 50
    // faults in a single window on a loaded machine).
    ConfigureAllocator();
    for (int k = 0; k < 10; ++k) {
      net.Forward(x, two);
      net.Backward(two, d, &g2, &dx2);
    }
    long fewest = -1;
    for (int window = 0; window < 3; ++window) {
      const long before = MinorFaults();
      for (int k = 0; k < 20; ++k) {
        net.Forward(x, two);
        net.Backward(two, d, &g2, &dx2);
      }
      const long faults = MinorFaults() - before;
      fewest = fewest < 0 ? faults : std::min(fewest, faults);
    }
    EXPECT_LE(fewest, 16);
    net.set_threads(1);
    EXPECT_LT((g1 - g2).norm(), 1e-5f * g1.norm()) << sizes.size() << " layers, repeated";
  }
}

// With two threads the products are really cut in two parts and handed to the parallel
// runtime (a split once decided inside the parts ran every product whole on the caller); with
// one thread nothing is. Which thread runs which part is the runtime's choice (a running
// thread takes a part the other has not started), so this counts the hand-offs, not threads:
// of one forward and one backward pass of a 71-256-256-12 network (batch 256), the two
// hidden layers' forward products and the pipelined backward pass at least.
TEST(MlpTest, TwoThreadsCutTheProductsInParts) {
  Rng rng(9);
  Mlp net({71, 256, 256, 12});
  net.InitOrthogonal(rng, std::sqrt(2.0f), 1.0f);
  const Matrix x = RandomMatrix(71, 256, rng), d = RandomMatrix(12, 256, rng);
  MlpCache cache = net.MakeCache(256);
  Vector g(net.num_params());
  Matrix dx(71, 256);
  for (int threads : {1, 2}) {
    net.set_threads(threads);
    ResetParallelCounters();
    net.Forward(x, cache);
    net.Backward(cache, d, &g, &dx);
    const ParallelCounters c = GetParallelCounters();
    if (threads == 1) {
      EXPECT_EQ(c.loops, 0);
    } else {
      EXPECT_GE(c.loops, 3);
      // Every part of every shared loop ran exactly once, on some thread.
      EXPECT_EQ(c.worker_chunks + c.caller_chunks, 2 * (c.loops - c.solo_loops));
    }
  }
}

// The thread count is a setting of each network (and each optimiser), not of the process:
// copies and Load keep it, the file does not hold it, and another network is not affected.
TEST(MlpTest, ThreadCountIsPerNetwork) {
  Rng rng(9);
  Mlp net({71, 256, 256, 12});
  net.InitOrthogonal(rng, std::sqrt(2.0f), 1.0f);
  EXPECT_EQ(net.threads(), 1);
  net.set_threads(5);
  EXPECT_EQ(net.threads(), 2);
  net.set_threads(0);
  EXPECT_EQ(net.threads(), 1);
  net.set_threads(2);
  const Mlp copy = net;
  EXPECT_EQ(copy.threads(), 2);
  std::stringstream file;
  ASSERT_TRUE(net.Save(file).ok());
  Mlp one_thread({71, 256, 256, 12}), two_threads({71, 256, 256, 12});
  two_threads.set_threads(2);
  ASSERT_TRUE(one_thread.Load(file).ok());
  file.clear();
  file.seekg(0);
  ASSERT_TRUE(two_threads.Load(file).ok());
  EXPECT_EQ(one_thread.threads(), 1);
  EXPECT_EQ(two_threads.threads(), 2);
  // Only the two-thread network hands products to the parallel runtime.
  const Matrix x = RandomMatrix(71, 256, rng);
  MlpCache cache = net.MakeCache(256);
  ResetParallelCounters();
  one_thread.Forward(x, cache);
  EXPECT_EQ(GetParallelCounters().loops, 0);
  two_threads.Forward(x, cache);
  EXPECT_GE(GetParallelCounters().loops, 2);
}

// 46341^2 > 2^31 - 1: such a network's offsets would wrap; the constructor refuses it
// (std::length_error) instead of allocating from a wrapped size.
TEST(MlpTest, ShapesThatOverflowAnIntOrExceedWhatLoadReadsAreRefusedBeforeConstruction) {
  EXPECT_EQ(Mlp::CountParams({46341, 46341}), 46341LL * 46341 + 46341);
  EXPECT_FALSE(Mlp::CheckSizes({46341, 46341}).ok());
  EXPECT_TRUE(Mlp::CheckSizes({46340, 46340}).ok());
  EXPECT_FALSE(Mlp::CheckSizes({3}).ok());
  EXPECT_FALSE(Mlp::CheckSizes({3, 0, 1}).ok());
  EXPECT_FALSE(Mlp::CheckSizes({3, Mlp::kMaxLayerSize + 1, 1}).ok());
  EXPECT_FALSE(Mlp::CheckSizes(std::vector<int>(Mlp::kMaxLayers + 2, 4)).ok());
  EXPECT_TRUE(Mlp::CheckSizes(std::vector<int>(Mlp::kMaxLayers + 1, 4)).ok());
  EXPECT_THROW(Mlp({65536, 65536}), std::length_error);
  EXPECT_THROW(Mlp({-1, 4}), std::length_error);
}

}  // namespace
}  // namespace bpql::deep
