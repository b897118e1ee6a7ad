// Single-precision matrix product for the MLP's three shapes of product, with the layer's
// bias, ReLU and ReLU-derivative mask fused into the product instead of separate passes.
//
// Why not Eigen's GEMM: for the 256-wide products of an actor-critic update it reaches about
// 60 % of the FMA peak of an AVX-512 core, and the bias, ReLU and mask cost three more passes
// over the output. This kernel packs both operands into cache-sized panels (preallocated per
// thread, so no allocation once the largest product has run) and keeps a 32 x 12 block of C in
// registers.
//
// A private backend of the deep library (this header is not installed). The kernel is compiled
// for AVX-512 whatever the library's own flags (function-level target attributes, so nothing
// built for AVX-512 leaks into code that runs on other CPUs) and chosen at run time: it is used
// only where the CPU has AVX-512F/VL/BW/DQ, the build kept it (CMake option BPQL_AVX512_KERNEL)
// and the environment does not ask for Eigen (BPQL_GEMM=eigen). Otherwise GemmAvailable() is
// false and callers keep using Eigen, which gives the same products within rounding.
#pragma once

namespace bpql::deep {

/// Operands and options of C = op(A) * op(B) (+ bias) for column-major storage.
struct GemmArgs {
  int m = 0, n = 0, k = 0;  // C is m x n, the inner dimension is k
  // A(i, p) = a_trans ? a[p + i * lda] : a[i + p * lda]
  const float* a = nullptr;
  int lda = 0;
  bool a_trans = false;
  // B(p, j) = b_trans ? b[j + p * ldb] : b[p + j * ldb]
  const float* b = nullptr;
  int ldb = 0;
  bool b_trans = false;
  float* c = nullptr;  // C(i, j) = c[i + j * ldc], overwritten
  int ldc = 0;
  const float* bias = nullptr;  // when set, C(i, j) starts from bias[i] instead of 0
  bool relu = false;            // C = max(C, 0) at the end
  const float* mask = nullptr;  // when set, C(i, j) = 0 where mask[i + j * ldmask] <= 0
  int ldmask = 0;
};

/// True when the AVX-512 kernel can be used in this process: compiled in, supported by the CPU,
/// and not switched off by BPQL_GEMM=eigen. Decided once, on the first call; otherwise Gemm
/// must not be called.
bool GemmAvailable();

/// C = op(A) op(B), then bias, ReLU and mask as set in `args`. Requires m, n >= 1, k >= 0
/// (k = 0 gives the bias or zeros) and leading dimensions large enough for the strides
/// described above; C must not overlap A, B or the mask. Allocation-free once the thread has
/// run a product at least as large in each blocked dimension. Thread-safe: each thread packs
/// into its own buffers.
void Gemm(const GemmArgs& args);

/// Multiply-adds (m n k summed over calls) that Gemm has done on the calling thread: shows
/// how a two-way split shares a product's work between the threads. 0 where the kernel is
/// not available.
long GemmMultiplyAddsOnThisThread();

}  // namespace bpql::deep
