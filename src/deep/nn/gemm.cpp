#include "nn/gemm.hpp"

#include <cstdlib>
#include <cstring>

#if BPQL_AVX512_KERNEL
// Every header the kernel uses is included before the target pragma below, so that no inline
// function of the standard library gets compiled for AVX-512 here (the linker would keep one
// copy for the whole program, and it could then fault on a CPU without AVX-512).
#include <algorithm>
#include <cstddef>
#include <memory>
#include <mutex>

// GCC 12 warns inside its own intrinsics header (the deliberate `__Y = __Y` of its
// _mm512_undefined_* helpers) when some inlining choices expose it; the warning is located in
// that header, so it is silenced there only.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#include <immintrin.h>

#include "bpql/support/parallel.hpp"
#pragma GCC diagnostic pop
#endif

namespace bpql::deep {

namespace {
thread_local long t_multiply_adds = 0;

#if BPQL_AVX512_KERNEL
bool CpuHasKernelIsa() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
         __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512dq") &&
         __builtin_cpu_supports("fma");
}
#endif

bool DecideGemmAvailable() {
  const char* choice = std::getenv("BPQL_GEMM");
  if (choice != nullptr && std::strcmp(choice, "eigen") == 0) return false;
#if BPQL_AVX512_KERNEL
  return CpuHasKernelIsa();
#else
  return false;
#endif
}
}  // namespace

bool GemmAvailable() {
  static const bool available = DecideGemmAvailable();
  return available;
}

long GemmMultiplyAddsOnThisThread() { return t_multiply_adds; }

#if !BPQL_AVX512_KERNEL

void Gemm(const GemmArgs&) { std::abort(); }

#else

// Everything from here to the end of the kernel is compiled for AVX-512 (and only runs after
// GemmAvailable() has checked the CPU); all of it has internal linkage except Gemm itself.
#pragma GCC push_options
#pragma GCC target("avx512f,avx512vl,avx512bw,avx512dq,avx2,fma,bmi,bmi2")

namespace {

// Register block: 32 rows of C (two zmm registers) by 12 columns = 24 accumulators, plus
// two for A and one broadcast of B, within the 32 zmm registers.
constexpr int kMr = 32;
constexpr int kNr = 12;
// Cache blocks: a packed A block (kMc x kKc, 256 KiB) stays in L2, a packed B micro-panel
// (kKc x kNr, 12 KiB) in L1, the packed B block (kKc x kNc) in L2/L3.
constexpr int kKc = 256;
constexpr int kMc = 256;
constexpr int kNc = 516;  // a multiple of kNr

// A buffer that only grows, 64-byte aligned; one per thread and operand.
class PackBuffer {
 public:
  float* Get(std::size_t floats) {
    if (floats > size_) {
      const std::size_t bytes = (floats * sizeof(float) + 63) / 64 * 64;
      data_.reset(static_cast<float*>(std::aligned_alloc(64, bytes)));
      size_ = bytes / sizeof(float);
    }
    return data_.get();
  }

 private:
  struct Free {
    void operator()(float* p) const { std::free(p); }
  };
  std::unique_ptr<float, Free> data_;
  std::size_t size_ = 0;
};

// The packing buffers. A split product (RunInTwoParts) runs on the caller and on the
// runtime's first worker (slot 1), whichever takes a part; the worker's pair is allocated,
// full-size, by the first product of any thread, so that a worker that first takes a part in
// the middle of training allocates nothing then. Every other thread keeps its own pair, grown
// to full size at its first product (callers always run parts, so theirs is set up at once).
struct PackPair {
  PackBuffer a, b;
  void Fill() {
    a.Get(static_cast<std::size_t>(kMc) * kKc);
    b.Get(static_cast<std::size_t>(kNc) * kKc);
  }
};
PackPair g_first_worker_packs;
std::once_flag g_first_worker_packs_once;
thread_local PackPair t_packs;

PackPair& Packs() {
  std::call_once(g_first_worker_packs_once, [] { g_first_worker_packs.Fill(); });
  PackPair& p = ParallelSlot() == 1 ? g_first_worker_packs : t_packs;
  p.Fill();  // no-op once full-size
  return p;
}

__mmask16 RowMask(int rows) { return rows >= 16 ? __mmask16(0xFFFF) : rows <= 0 ? __mmask16(0) : __mmask16((1u << rows) - 1); }

// Transposes a 16 x 16 block held as 16 rows: afterwards v[x] holds what was column x.
inline void Transpose16(__m512 v[16]) {
  __m512 t[16];
  for (int i = 0; i < 8; ++i) {
    t[2 * i] = _mm512_unpacklo_ps(v[2 * i], v[2 * i + 1]);
    t[2 * i + 1] = _mm512_unpackhi_ps(v[2 * i], v[2 * i + 1]);
  }
  for (int i = 0; i < 4; ++i) {
    v[4 * i] = _mm512_shuffle_ps(t[4 * i], t[4 * i + 2], _MM_SHUFFLE(1, 0, 1, 0));
    v[4 * i + 1] = _mm512_shuffle_ps(t[4 * i], t[4 * i + 2], _MM_SHUFFLE(3, 2, 3, 2));
    v[4 * i + 2] = _mm512_shuffle_ps(t[4 * i + 1], t[4 * i + 3], _MM_SHUFFLE(1, 0, 1, 0));
    v[4 * i + 3] = _mm512_shuffle_ps(t[4 * i + 1], t[4 * i + 3], _MM_SHUFFLE(3, 2, 3, 2));
  }
  for (int i = 0; i < 2; ++i)
    for (int q = 0; q < 4; ++q) {
      t[8 * i + q] = _mm512_shuffle_f32x4(v[8 * i + q], v[8 * i + 4 + q], 0x88);
      t[8 * i + 4 + q] = _mm512_shuffle_f32x4(v[8 * i + q], v[8 * i + 4 + q], 0xdd);
    }
  for (int q = 0; q < 8; ++q) {
    v[q] = _mm512_shuffle_f32x4(t[q], t[8 + q], 0x88);
    v[8 + q] = _mm512_shuffle_f32x4(t[q], t[8 + q], 0xdd);
  }
}

// Reads a block of up to 16 x 16: rows q < rows (row q at src + q*ld, `steps` contiguous
// floats; missing rows and columns read as 0), and writes its transpose: column x of the
// block becomes dst[x*stride ...], keeping the lanes in `keep`.
void TransposeBlockInto(const float* src, std::size_t ld, int rows, int steps, float* dst, int stride,
                        __mmask16 keep) {
  const __mmask16 load = RowMask(steps);
  __m512 v[16];
  for (int q = 0; q < 16; ++q)
    v[q] = q < rows ? _mm512_maskz_loadu_ps(load, src + static_cast<std::size_t>(q) * ld) : _mm512_setzero_ps();
  Transpose16(v);
  for (int x = 0; x < steps; ++x) _mm512_mask_storeu_ps(dst + x * stride, keep, v[x]);
}

// Packs rows [i0, i0 + mc) and inner indices [p0, p0 + kc) of A into panels of kMr rows:
// panel r holds A(i0 + r*kMr + i, p0 + p) at [r*kMr*kc + p*kMr + i], zero-padded past m.
void PackA(const GemmArgs& g, int i0, int mc, int p0, int kc, float* dst) {
  for (int r = 0; r < mc; r += kMr) {
    const int rows = std::min(kMr, mc - r);
    float* panel = dst + static_cast<std::size_t>(r) * kc;
    if (!g.a_trans) {
      const __mmask16 m0 = RowMask(rows), m1 = RowMask(rows - 16);
      const float* src = g.a + (i0 + r) + static_cast<std::size_t>(p0) * g.lda;
      for (int p = 0; p < kc; ++p, src += g.lda) {
        _mm512_store_ps(panel + p * kMr, _mm512_maskz_loadu_ps(m0, src));
        _mm512_store_ps(panel + p * kMr + 16, _mm512_maskz_loadu_ps(m1, src + 16));
      }
    } else {
      // A(i, p) = a[p + i*lda]: rows are contiguous in p; transpose 16 x 16 blocks.
      for (int h = 0; h < kMr; h += 16) {
        const float* src = g.a + p0 + static_cast<std::size_t>(i0 + r + h) * g.lda;
        for (int p = 0; p < kc; p += 16)
          TransposeBlockInto(src + p, static_cast<std::size_t>(g.lda), rows - h, std::min(16, kc - p),
                             panel + p * kMr + h, kMr, RowMask(16));
      }
    }
  }
}

// Packs inner indices [p0, p0 + kc) and columns [j0, j0 + nc) of B into panels of kNr
// columns: panel s holds B(p0 + p, j0 + s*kNr + j) at [s*kNr*kc + p*kNr + j], zero-padded.
void PackB(const GemmArgs& g, int p0, int kc, int j0, int nc, float* dst) {
  for (int s = 0; s < nc; s += kNr) {
    const int cols = std::min(kNr, nc - s);
    float* panel = dst + static_cast<std::size_t>(s) * kc;
    if (g.b_trans) {
      // B(p, j) = b[j + p*ldb]: a row of the panel is contiguous.
      const __mmask16 load = RowMask(cols), store = RowMask(kNr);
      const float* src = g.b + (j0 + s) + static_cast<std::size_t>(p0) * g.ldb;
      for (int p = 0; p < kc; ++p, src += g.ldb)
        _mm512_mask_storeu_ps(panel + p * kNr, store, _mm512_maskz_loadu_ps(load, src));
    } else {
      // B(p, j) = b[p + j*ldb]: columns are contiguous in p; transpose 16 x 16 blocks (the
      // last four of the 16 columns are padding) and keep kNr of each row.
      const float* src = g.b + p0 + static_cast<std::size_t>(j0 + s) * g.ldb;
      for (int p = 0; p < kc; p += 16)
        TransposeBlockInto(src + p, static_cast<std::size_t>(g.ldb), cols, std::min(16, kc - p), panel + p * kNr,
                           kNr, RowMask(kNr));
    }
  }
}

// What the micro-kernel does with its block of C beyond the product.
struct Tile {
  float* c;
  int rows, cols;          // valid part of the kMr x kNr block
  bool accumulate;         // add to C (a later inner block) instead of starting afresh
  const float* bias;       // start from bias rows when not accumulating (may be null)
  bool finish;             // last inner block: apply ReLU / mask
  const float* mask;       // mask block, same layout as C (may be null)
};

// C block (kMr x kNr) from kc inner steps of packed A. B is packed (B(p, j) = bp[p*kNr + j])
// or, with kDirectB, read in place from kNr full columns (B(p, j) = bp[p + j*ldb]): the
// transposing pack of a column-major B costs more than its columns being 12 streams.
template <bool kDirectB>
inline void MicroKernel(int kc, const float* __restrict ap, const float* __restrict bp, int ldb, const Tile& t,
                        int ldc, bool relu, int ldmask) {
  const __mmask16 m0 = RowMask(t.rows), m1 = RowMask(t.rows - 16);
  __m512 c0[kNr], c1[kNr];
  if (t.accumulate) {
#pragma GCC unroll 12
    for (int j = 0; j < kNr; ++j) {
      if (j < t.cols) {
        c0[j] = _mm512_maskz_loadu_ps(m0, t.c + j * ldc);
        c1[j] = _mm512_maskz_loadu_ps(m1, t.c + j * ldc + 16);
      } else {
        c0[j] = c1[j] = _mm512_setzero_ps();
      }
    }
  } else {
    const __m512 b0 = t.bias != nullptr ? _mm512_maskz_loadu_ps(m0, t.bias) : _mm512_setzero_ps();
    const __m512 b1 = t.bias != nullptr ? _mm512_maskz_loadu_ps(m1, t.bias + 16) : _mm512_setzero_ps();
#pragma GCC unroll 12
    for (int j = 0; j < kNr; ++j) {
      c0[j] = b0;
      c1[j] = b1;
    }
  }
  if constexpr (kDirectB) {
    // Columns j = 3q + r are addressed as base q plus r*ldb, so that four base pointers and
    // one stride register cover all twelve (x86 scales an index by 4 or 8 bytes).
    const float* b0 = bp;
    const float* b3 = bp + 3 * static_cast<std::size_t>(ldb);
    const float* b6 = bp + 6 * static_cast<std::size_t>(ldb);
    const float* b9 = bp + 9 * static_cast<std::size_t>(ldb);
    const std::size_t l1 = static_cast<std::size_t>(ldb), l2 = 2 * l1;
#pragma GCC unroll 2
    for (int p = 0; p < kc; ++p) {
      const __m512 a0 = _mm512_load_ps(ap);
      const __m512 a1 = _mm512_load_ps(ap + 16);
      const float* base[4] = {b0, b3, b6, b9};
#pragma GCC unroll 12
      for (int j = 0; j < kNr; ++j) {
        const float* q = base[j / 3];
        const __m512 bj = _mm512_set1_ps(j % 3 == 0 ? q[0] : j % 3 == 1 ? q[l1] : q[l2]);
        c0[j] = _mm512_fmadd_ps(a0, bj, c0[j]);
        c1[j] = _mm512_fmadd_ps(a1, bj, c1[j]);
      }
      ap += kMr;
      ++b0;
      ++b3;
      ++b6;
      ++b9;
    }
  } else {
#pragma GCC unroll 2
    for (int p = 0; p < kc; ++p) {
      const __m512 a0 = _mm512_load_ps(ap);
      const __m512 a1 = _mm512_load_ps(ap + 16);
#pragma GCC unroll 12
      for (int j = 0; j < kNr; ++j) {
        const __m512 bj = _mm512_set1_ps(bp[j]);
        c0[j] = _mm512_fmadd_ps(a0, bj, c0[j]);
        c1[j] = _mm512_fmadd_ps(a1, bj, c1[j]);
      }
      ap += kMr;
      bp += kNr;
    }
  }
  const __m512 zero = _mm512_setzero_ps();
#pragma GCC unroll 12
  for (int j = 0; j < kNr; ++j) {
    if (j >= t.cols) break;
    __m512 v0 = c0[j], v1 = c1[j];
    if (t.finish) {
      if (relu) {
        // max_ps returns its second operand when either is NaN: zero first, so that a NaN
        // pre-activation stays NaN (a diverging run must show it) instead of becoming 0.
        v0 = _mm512_max_ps(zero, v0);
        v1 = _mm512_max_ps(zero, v1);
      }
      if (t.mask != nullptr) {
        const float* mk = t.mask + j * ldmask;
        v0 = _mm512_maskz_mov_ps(_mm512_cmp_ps_mask(_mm512_maskz_loadu_ps(m0, mk), zero, _CMP_GT_OQ), v0);
        v1 = _mm512_maskz_mov_ps(_mm512_cmp_ps_mask(_mm512_maskz_loadu_ps(m1, mk + 16), zero, _CMP_GT_OQ), v1);
      }
    }
    _mm512_mask_storeu_ps(t.c + j * ldc, m0, v0);
    _mm512_mask_storeu_ps(t.c + j * ldc + 16, m1, v1);
  }
}

}  // namespace

void Gemm(const GemmArgs& g) {
  if (g.m <= 0 || g.n <= 0) return;
  t_multiply_adds += static_cast<long>(g.m) * g.n * g.k;
  if (g.k == 0) {
    // No inner dimension: C is the bias (or zero), then ReLU and mask.
    for (int j = 0; j < g.n; ++j)
      for (int i = 0; i < g.m; ++i) {
        float v = g.bias != nullptr ? g.bias[i] : 0.0f;
        if (g.relu) v = std::max(v, 0.0f);
        if (g.mask != nullptr && !(g.mask[i + static_cast<std::size_t>(j) * g.ldmask] > 0.0f)) v = 0.0f;
        g.c[i + static_cast<std::size_t>(j) * g.ldc] = v;
      }
    return;
  }
  // Each thread's buffers at their largest (one cache block: 256 KiB and 516 KiB) from its
  // first product on: which thread runs which part of a split product is decided at run time,
  // so buffers sized by the parts a thread happened to run first would grow later (Packs).
  static_assert(kMc % kMr == 0 && kNc % kNr == 0, "the packed blocks are whole register blocks");
  PackPair& packs = Packs();
  float* pack_a = packs.a.Get(static_cast<std::size_t>(kMc) * kKc);
  float* pack_b = packs.b.Get(static_cast<std::size_t>(kNc) * kKc);
  for (int j0 = 0; j0 < g.n; j0 += kNc) {
    const int nc = std::min(kNc, g.n - j0);
    for (int p0 = 0; p0 < g.k; p0 += kKc) {
      const int kc = std::min(kKc, g.k - p0);
      // A column-major B is read in place, except for a last panel of fewer than kNr columns
      // (packed with zero padding, so the kernel never reads past the matrix).
      const bool direct_b = !g.b_trans;
      if (!direct_b) {
        PackB(g, p0, kc, j0, nc, pack_b);
      } else if (nc % kNr != 0) {
        const int full = nc / kNr * kNr;
        PackB(g, p0, kc, j0 + full, nc - full, pack_b + static_cast<std::size_t>(full) * kc);
      }
      for (int i0 = 0; i0 < g.m; i0 += kMc) {
        const int mc = std::min(kMc, g.m - i0);
        PackA(g, i0, mc, p0, kc, pack_a);
        for (int s = 0; s < nc; s += kNr) {
          const float* bp = pack_b + static_cast<std::size_t>(s) * kc;
          for (int r = 0; r < mc; r += kMr) {
            const int i = i0 + r, j = j0 + s;
            Tile t;
            t.c = g.c + i + static_cast<std::size_t>(j) * g.ldc;
            t.rows = std::min(kMr, mc - r);
            t.cols = std::min(kNr, nc - s);
            t.accumulate = p0 > 0;
            t.bias = g.bias != nullptr ? g.bias + i : nullptr;
            t.finish = p0 + kc == g.k;
            t.mask = g.mask != nullptr ? g.mask + i + static_cast<std::size_t>(j) * g.ldmask : nullptr;
            if (direct_b && t.cols == kNr)
              MicroKernel<true>(kc, pack_a + static_cast<std::size_t>(r) * kc,
                                g.b + p0 + static_cast<std::size_t>(j) * g.ldb, g.ldb, t, g.ldc, g.relu, g.ldmask);
            else
              MicroKernel<false>(kc, pack_a + static_cast<std::size_t>(r) * kc, bp, 0, t, g.ldc, g.relu, g.ldmask);
          }
        }
      }
    }
  }
}

#pragma GCC pop_options

#endif

}  // namespace bpql::deep
