#include "bpql/deep/nn/mlp.hpp"

#include "bpql/support/allocation.hpp"
#include "nn/gemm.hpp"
#include "bpql/deep/nn/parallel.hpp"

#include <atomic>
#include <filesystem>
#include <limits>
#include <cmath>
#include <cstring>
#include <fstream>
#include <istream>
#include <limits>
#include <stdexcept>
#include <ostream>

#include <Eigen/QR>
#include <fmt/format.h>

#include "bpql/deep/io/run_folder.hpp"

namespace bpql::deep {

void ConfigureAllocator() {
  // Eigen's GEMM takes blocking workspaces above 128 KiB from malloc on every product. glibc's
  // dynamic mmap threshold normally recycles them after the first free; pinning both
  // thresholds keeps it so (no mmap per temporary, no trimming of the heap top) regardless.
  KeepFreedMemoryInHeap();
}

std::int64_t Mlp::CountParams(const std::vector<int>& sizes) {
  std::int64_t total = 0;
  for (std::size_t l = 0; l + 1 < sizes.size(); ++l)
    total += static_cast<std::int64_t>(sizes[l + 1]) * sizes[l] + sizes[l + 1];
  return total;
}

Status Mlp::CheckSizes(const std::vector<int>& sizes) {
  if (sizes.size() < 2) return Status::InvalidArgument("a network needs an input and an output size");
  if (sizes.size() > static_cast<std::size_t>(kMaxLayers) + 1)
    return Status::InvalidArgument(fmt::format("{} layers, more than the {} a network may have", sizes.size() - 1, kMaxLayers));
  for (int s : sizes)
    if (s <= 0 || s > kMaxLayerSize)
      return Status::InvalidArgument(fmt::format("layer size {} is not in [1, {}]", s, kMaxLayerSize));
  // Each size is at most 2^20 and there are at most 64 of them: the 64-bit count is exact.
  const std::int64_t params = CountParams(sizes);
  if (params > std::numeric_limits<int>::max())
    return Status::InvalidArgument(fmt::format("a network of {} parameters is more than the {} one network may have",
                                               params, std::numeric_limits<int>::max()));
  return Status::Ok();
}

Mlp::Mlp(std::vector<int> sizes) : sizes_(std::move(sizes)) {
  // A violated precondition must not wrap an int and allocate from the wrapped size.
  const Status valid = CheckSizes(sizes_);
  if (!valid.ok()) throw std::length_error("Mlp: " + valid.message());
  int offset = 0;  // fits: CheckSizes bounded the total by INT_MAX
  for (int l = 0; l + 1 < static_cast<int>(sizes_.size()); ++l) {
    offsets_.push_back(offset);
    offset += sizes_[l + 1] * sizes_[l] + sizes_[l + 1];
  }
  params_ = Vector::Zero(offset);
}

long Mlp::MacsPerSample() const {
  long macs = 0;
  for (int l = 0; l < num_layers(); ++l) macs += static_cast<long>(sizes_[l]) * sizes_[l + 1];
  return macs;
}

Eigen::Map<const Matrix> Mlp::W(int l) const {
  return {params_.data() + offsets_[l], sizes_[l + 1], sizes_[l]};
}
Eigen::Map<const Vector> Mlp::b(int l) const {
  return {params_.data() + offsets_[l] + sizes_[l + 1] * sizes_[l], sizes_[l + 1]};
}

void Mlp::InitOrthogonal(Rng& rng, float hidden_gain, float output_gain) {
  for (int l = 0; l < num_layers(); ++l) {
    const int rows = sizes_[l + 1], cols = sizes_[l];
    // Orthonormalise a Gaussian matrix of the taller shape, then fix the signs through R's
    // diagonal so the result is Haar-distributed.
    const int tall = std::max(rows, cols), wide = std::min(rows, cols);
    Eigen::MatrixXd g(tall, wide);
    for (int j = 0; j < wide; ++j)
      for (int i = 0; i < tall; ++i) g(i, j) = rng.Normal();
    Eigen::HouseholderQR<Eigen::MatrixXd> qr(g);
    Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(tall, wide);
    const Eigen::MatrixXd r = qr.matrixQR();
    for (int j = 0; j < wide; ++j)
      if (r(j, j) < 0) q.col(j) = -q.col(j);
    const float gain = (l + 1 == num_layers()) ? output_gain : hidden_gain;
    Eigen::Map<Matrix> w(params_.data() + offsets_[l], rows, cols);
    if (rows >= cols)
      w = (gain * q).cast<float>();
    else
      w = (gain * q.transpose()).cast<float>();
    Eigen::Map<Vector>(params_.data() + offsets_[l] + rows * cols, rows).setZero();
  }
}

std::vector<int> Mlp::LayerSizes(int in, const std::vector<int>& hidden, int out) {
  std::vector<int> sizes = {in};
  sizes.insert(sizes.end(), hidden.begin(), hidden.end());
  sizes.push_back(out);
  return sizes;
}

MlpCache Mlp::MakeCache(int batch) const {
  MlpCache cache;
  for (int s : sizes_) cache.acts_.emplace_back(Matrix::Zero(s, batch));
  for (int l = 0; l < num_layers(); ++l) cache.deltas_.emplace_back(Matrix::Zero(sizes_[l + 1], batch));
  cache.ones_ = Vector::Ones(batch);
  return cache;
}

namespace {
// The packed AVX-512 kernel computes 32 rows at a time; measured against Eigen it still wins
// at 12 rows (an actor's output layer: 63 against 53 GFLOP/s) but loses tenfold at one row (a
// critic's output, a matrix-vector product that Eigen does well).
// A single sample (acting) is a matrix-vector product too: packing W would double its memory
// traffic, so batches below 8 columns also stay with Eigen.
bool UseGemm(int rows, Eigen::Index batch) { return GemmAvailable() && rows >= 8 && batch >= 8; }

// Rows [begin, begin + count) of part `part` when `rows` are split in two (all in part 1
// when the product is too small to be worth splitting or one thread is on).
using RowRange = Mlp::Range;
// Both halves, decided by the calling thread with UsableThreads (1 inside a part), so the split
// is settled before the parts start.
struct Halves {
  RowRange part[2];
  bool split() const { return part[0].count > 0; }
};
Halves Split(int rows, int threads) {
  if (UsableThreads(threads) < 2 || rows < 64) return {{{0, 0}, {0, rows}}};
  const int h = (rows / 2 + 15) / 16 * 16;  // keep the split on a 16-float boundary
  return {{{0, h}, {h, rows - h}}};
}
}  // namespace

void Mlp::Forward(const Eigen::Ref<const Matrix>& input, MlpCache& cache) const {
  cache.acts_[0] = input;
  const int last = num_layers() - 1;
  for (int l = 0; l <= last; ++l) {
    Matrix& out = cache.acts_[l + 1];
    const Matrix& in = cache.acts_[l];
    const auto w = W(l);
    const auto bias = b(l);
    const bool hidden = l < last;
    const Halves halves = Split(sizes_[l + 1], threads_);
    auto part = [&](int p) {
      const RowRange r = halves.part[p];
      if (r.count == 0) return;
      if (UseGemm(r.count, in.cols())) {
        // out = act(W in + b) in one pass over the output.
        GemmArgs g;
        g.m = r.count;
        g.n = static_cast<int>(in.cols());
        g.k = static_cast<int>(in.rows());
        g.a = w.data() + r.begin;
        g.lda = sizes_[l + 1];
        g.b = in.data();
        g.ldb = static_cast<int>(in.rows());
        g.c = out.data() + r.begin;
        g.ldc = static_cast<int>(out.rows());
        g.bias = bias.data() + r.begin;
        g.relu = hidden;
        Gemm(g);
        return;
      }
      auto o = out.middleRows(r.begin, r.count);
      // Start from the bias and accumulate the product into it: Eigen then skips zeroing the
      // destination, and the bias needs no pass of its own.
      o.colwise() = bias.segment(r.begin, r.count);
      o.noalias() += w.middleRows(r.begin, r.count) * in;
      if (hidden) o = o.cwiseMax(0.0f);
    };
    if (halves.split())
      RunInTwoParts(threads_, part);
    else
      part(1);  // too small to split: no hand-off to the worker
  }
}

void Mlp::WeightGradient(int l, const MlpCache& cache, Range r, Range c, Vector* grad) const {
  if (r.count <= 0 || c.count <= 0) return;
  const int rows = sizes_[l + 1], cols = sizes_[l];
  const Matrix& delta = cache.deltas_[l];
  const Matrix& x = cache.acts_[l];
  Eigen::Map<Matrix> gw(grad->data() + offsets_[l], rows, cols);
  Eigen::Map<Vector> gb(grad->data() + offsets_[l] + rows * cols, rows);
  if (UseGemm(r.count, x.cols())) {
    // dW = delta x^T: the inner dimension is the batch.
    GemmArgs g;
    g.m = r.count;
    g.n = c.count;
    g.k = static_cast<int>(x.cols());
    g.a = delta.data() + r.begin;
    g.lda = rows;
    g.b = x.data() + c.begin;
    g.ldb = cols;
    g.b_trans = true;
    g.c = gw.data() + r.begin + static_cast<std::size_t>(c.begin) * rows;
    g.ldc = rows;
    Gemm(g);
  } else {
    gw.block(r.begin, c.begin, r.count, c.count).noalias() =
        delta.middleRows(r.begin, r.count) * x.middleRows(c.begin, c.count).transpose();
  }
  // db once per row: by whoever holds the first columns.
  if (c.begin == 0) gb.segment(r.begin, r.count).noalias() = delta.middleRows(r.begin, r.count) * cache.ones_;
}

void Mlp::InputGradient(int l, const MlpCache& cache, Range c, Matrix* below) const {
  if (c.count <= 0) return;
  const int rows = sizes_[l + 1];
  const Matrix& delta = cache.deltas_[l];
  const Matrix* mask = l > 0 ? &cache.acts_[l] : nullptr;
  const auto w = W(l);
  if (UseGemm(c.count, delta.cols())) {
    // below = (W^T delta), zeroed where the layer's ReLU was off.
    GemmArgs g;
    g.m = c.count;
    g.n = static_cast<int>(delta.cols());
    g.k = rows;
    g.a = w.data() + static_cast<std::size_t>(c.begin) * rows;
    g.lda = rows;
    g.a_trans = true;
    g.b = delta.data();
    g.ldb = rows;
    g.c = below->data() + c.begin;
    g.ldc = static_cast<int>(below->rows());
    if (mask != nullptr) {
      g.mask = mask->data() + c.begin;
      g.ldmask = static_cast<int>(mask->rows());
    }
    Gemm(g);
    return;
  }
  auto bl = below->middleRows(c.begin, c.count);
  bl.noalias() = w.middleCols(c.begin, c.count).transpose() * delta;
  if (mask != nullptr) bl.array() *= (mask->middleRows(c.begin, c.count).array() > 0.0f).cast<float>();
}

void Mlp::Backward(MlpCache& cache, const Eigen::Ref<const Matrix>& d_output, Vector* grad,
                   Matrix* d_input) const {
  const int last = num_layers() - 1;
  cache.deltas_[last] = d_output;
  auto below_of = [&](int l) { return l > 0 ? &cache.deltas_[l - 1] : d_input; };
  if (grad != nullptr && last >= 1 && UsableThreads(threads_) >= 2) {
    // Two threads, whole products: part 1 runs the chain of deltas (each needs the one
    // before), part 0 each layer's dW as soon as its delta is published; the first
    // layer's dW, left when the chain ends, is shared by rows. No product is split in two
    // (no operand packed twice) and only one hand-off is needed for the whole pass.
    std::atomic<int> ready{last};  // deltas_[l] is final for every l >= ready
    const Halves first = Split(sizes_[1], threads_);
    const RowRange first_worker = first.split() ? first.part[0] : RowRange{0, sizes_[1]};
    const RowRange first_caller = first.split() ? first.part[1] : RowRange{0, 0};
    const RowRange all_cols{0, sizes_[0]};
    auto part = [&](int p) {
      if (p == 1) {
        for (int l = last; l >= 1; --l) {
          InputGradient(l, cache, RowRange{0, sizes_[l]}, below_of(l));
          ready.store(l - 1, std::memory_order_release);
          ready.notify_all();
        }
        if (d_input != nullptr) InputGradient(0, cache, all_cols, d_input);
        WeightGradient(0, cache, first_caller, all_cols, grad);
      } else {
        for (int l = last; l >= 0; --l) {
          WaitUntilAtMost(ready, l);
          if (l > 0)
            WeightGradient(l, cache, RowRange{0, sizes_[l + 1]}, RowRange{0, sizes_[l]}, grad);
          else
            WeightGradient(0, cache, first_worker, all_cols, grad);
        }
      }
    };
    RunInTwoParts(threads_, part);
    return;
  }
  for (int l = last; l >= 0; --l) {
    const int rows = sizes_[l + 1], cols = sizes_[l];
    Matrix* below = below_of(l);
    // Part p computes its half of dW (and of db) and its half of the rows of the gradient
    // below; the halves write disjoint memory. dW is split by rows, or by columns when it
    // has too few rows to split (a thin output layer), so neither thread idles.
    const Halves row_halves = Split(rows, threads_), col_halves = Split(cols, threads_);
    const bool dw_by_rows = row_halves.split();
    const Halves dw_col_halves = dw_by_rows || grad == nullptr ? Halves{{{0, 0}, {0, cols}}} : Split(cols, threads_);
    auto part = [&](int p) {
      if (grad != nullptr) {
        const RowRange r = dw_by_rows ? row_halves.part[p] : RowRange{0, p == 1 || dw_col_halves.split() ? rows : 0};
        const RowRange c = dw_by_rows ? RowRange{0, cols} : dw_col_halves.part[p];
        WeightGradient(l, cache, r, c, grad);
      }
      if (below != nullptr) InputGradient(l, cache, col_halves.part[p], below);
    };
    if (row_halves.split() || col_halves.split() || dw_col_halves.split()) {
      RunInTwoParts(threads_, part);
    } else {
      part(1);
    }
  }
}

void Mlp::PolyakUpdate(const Mlp& online, float polyak) {
  params_ = polyak * params_ + (1.0f - polyak) * online.params_;
}

}  // namespace bpql::deep
