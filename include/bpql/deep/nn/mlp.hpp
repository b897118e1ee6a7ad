// Multilayer perceptron on Eigen (single precision) with the pieces an actor-critic needs:
// batched forward and backward passes, orthogonal initialisation, Adam, Polyak averaging and
// binary save/load.
//
// Layout: a batch is a matrix with one column per sample (features x batch), so every layer
// is one matrix product W * X. All parameters of a network live in one contiguous vector
// (per layer: W column-major, then b), so optimisers and target updates are plain vector
// operations and a gradient vector has the same layout as the parameters.
//
// No allocation happens in Forward/Backward once a cache of the right batch size exists;
// call ConfigureAllocator() once per process so that Eigen's matrix-product workspaces
// (which it takes from malloc) are sure to come from the heap, not from fresh mmap'd pages.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "bpql/support/random.hpp"
#include "bpql/support/status.hpp"

namespace bpql::deep {

using Matrix = Eigen::MatrixXf;
using Vector = Eigen::VectorXf;
using RowVector = Eigen::RowVectorXf;

/// Keeps freed memory inside the process (no mmap per large temporary, no trimming), so that
/// repeated updates touch no new pages. Idempotent; call once before training or benchmarking.
void ConfigureAllocator();

/// Activations of one forward pass of one network for a fixed batch size, kept for backward.
class MlpCache {
 public:
  MlpCache() = default;
  /// Batch size this cache was made for.
  int batch() const { return acts_.empty() ? 0 : static_cast<int>(acts_[0].cols()); }
  /// Network output of the last Forward (output_dim x batch).
  const Matrix& output() const { return acts_.back(); }

 private:
  friend class Mlp;
  std::vector<Matrix> acts_;    // acts_[0] input copy, acts_[l+1] output of layer l (ReLU'd if hidden)
  std::vector<Matrix> deltas_;  // deltas_[l]: dLoss/d(pre-activation of layer l)
  Vector ones_;                 // batch ones: bias gradients as one matrix-vector product
};

/// Fully connected network: ReLU on hidden layers, linear output layer.
class Mlp {
 public:
  Mlp() = default;
  /// Bounds of a network's shape, the same as Load accepts, so that any network that can be
  /// built can also be saved and read back: at most kMaxLayers weight layers
  /// (kMaxLayers + 1 sizes), each size in [1, kMaxLayerSize].
  static constexpr int kMaxLayers = 63;
  static constexpr int kMaxLayerSize = 1 << 20;
  /// Checks `sizes` for the constructor: at least two entries, within the bounds above, and a
  /// parameter count (sum of out * in + out) that fits the int offsets and indices the class
  /// uses, counted in 64 bits. The message says what is wrong; callers prefix the option.
  [[nodiscard]] static Status CheckSizes(const std::vector<int>& sizes);
  /// Parameters of a network of `sizes` in 64-bit arithmetic (no check of the bounds).
  static std::int64_t CountParams(const std::vector<int>& sizes);
  /// The layer sizes {in, hidden..., out} of a network with these hidden layers.
  static std::vector<int> LayerSizes(int in, const std::vector<int>& hidden, int out);
  /// `sizes` = {input, hidden..., output}. Precondition: CheckSizes(sizes) is Ok; a violation
  /// throws std::length_error before anything is allocated (never a wrapped size).
  explicit Mlp(std::vector<int> sizes);

  /// Orthogonal weights (rows or columns orthonormal, times the gain), zero biases. Hidden
  /// layers get `hidden_gain` (sqrt(2) suits ReLU), the output layer `output_gain`.
  void InitOrthogonal(Rng& rng, float hidden_gain, float output_gain);

  int input_dim() const { return sizes_.front(); }
  int output_dim() const { return sizes_.back(); }
  int num_layers() const { return static_cast<int>(sizes_.size()) - 1; }
  const std::vector<int>& sizes() const { return sizes_; }
  /// Multiply-adds of one forward pass per sample (sum of in*out over layers).
  long MacsPerSample() const;

  /// Threads of this network's products, 1 (default) or 2 (see parallel.hpp); values above 2
  /// mean 2, below 1 mean 1. Kept by copies and by Load; not part of the saved network.
  void set_threads(int threads) { threads_ = threads >= 2 ? 2 : 1; }
  int threads() const { return threads_; }

  /// A cache for batches of `batch` columns (allocates; do it once, outside hot loops).
  MlpCache MakeCache(int batch) const;

  /// Runs the network on `input` (input_dim x cache.batch()); result in cache.output().
  void Forward(const Eigen::Ref<const Matrix>& input, MlpCache& cache) const;

  /// Backpropagates dLoss/dOutput (`d_output`, output_dim x batch) through the activations of
  /// the last Forward with this cache. Writes (overwrites) the parameter gradient into `grad`
  /// (size num_params()) unless null, and dLoss/dInput into `d_input` (input_dim x batch,
  /// already sized) unless null.
  void Backward(MlpCache& cache, const Eigen::Ref<const Matrix>& d_output, Vector* grad,
                Matrix* d_input) const;

  /// All parameters in one vector (layout described at the top of this header).
  Vector& params() { return params_; }
  const Vector& params() const { return params_; }
  int num_params() const { return static_cast<int>(params_.size()); }

  /// Target-network update: this <- polyak * this + (1 - polyak) * online (same shapes).
  void PolyakUpdate(const Mlp& online, float polyak);

  /// Weight matrix and bias of layer l as views into params().
  Eigen::Map<const Matrix> W(int l) const;
  Eigen::Map<const Vector> b(int l) const;

  /// Writes sizes and parameters in a small binary format ("BPQLMLP1"). A parameter that is
  /// NaN or infinite is refused (NonFinite) before anything is written.
  Status Save(std::ostream& out) const;
  /// Reads what Save wrote; fails with a message when the stream is not such a network, its
  /// sizes need more than `max_bytes` (checked before allocating), or a parameter is not
  /// finite. On failure this network is unchanged.
  Status Load(std::istream& in, std::uint64_t max_bytes = ~std::uint64_t{0});
  /// Save/Load through a file with a checksum trailer (WriteChecksummedFile in
  /// run_folder.hpp), written atomically; a damaged or truncated file is refused on load with
  /// its path in the message.
  Status SaveFile(const std::string& path) const;
  Status LoadFile(const std::string& path);

  /// Indices [begin, begin + count) of the rows or columns of one product.
  struct Range {
    int begin = 0, count = 0;
  };

 private:
  // Backward pieces: dW and db of layer l on rows r and columns c of dW (db when c starts
  // at 0); rows c of the gradient below layer l (ReLU mask applied for hidden layers).
  void WeightGradient(int l, const MlpCache& cache, Range r, Range c, Vector* grad) const;
  void InputGradient(int l, const MlpCache& cache, Range c, Matrix* below) const;

  std::vector<int> sizes_;
  std::vector<int> offsets_;  // offset of W_l in params_; b_l follows it
  Vector params_;
  int threads_ = 1;
};

/// Adam (Kingma and Ba), with PyTorch's bias-correction formula.
class Adam {
 public:
  Adam() = default;
  /// Optimiser state for `n` parameters.
  explicit Adam(int n, float lr = 3e-4f, float beta1 = 0.9f, float beta2 = 0.999f, float eps = 1e-8f);
  /// One step on `params` along `grad` (same size as n). Allocation-free.
  void Step(Vector& params, const Vector& grad);
  long steps() const { return t_; }
  /// Threads of Step, 1 (default) or 2 (see parallel.hpp); not part of the saved state.
  void set_threads(int threads) { threads_ = threads >= 2 ? 2 : 1; }
  int threads() const { return threads_; }
  /// Step count and moments ("BPQLADM1"); non-finite moments are refused (NonFinite).
  Status Save(std::ostream& out) const;
  /// Reads what Save wrote for the same parameter count; refuses non-finite moments and
  /// leaves this optimiser unchanged on failure.
  Status Load(std::istream& in);

 private:
  float lr_ = 3e-4f, beta1_ = 0.9f, beta2_ = 0.999f, eps_ = 1e-8f;
  long t_ = 0;
  Vector m_, v_;
  int threads_ = 1;
};

}  // namespace bpql::deep
