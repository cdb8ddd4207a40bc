// Fused multiresolution hash-grid encoding on CPU: forward and backward, OpenMP over sample blocks.
//
// Plain C ABI (called through ctypes), no torch headers: on the shared 2-core machine this file compiled
// in ~5-13 s, where a file including only <torch/extension.h> took 131 s.
// Conventions are those of avatarpose_core/avatar/hash_kernels.py.
// Speed: samples are processed in blocks, level by level inside a block, so each inner loop reads one
// level's table and has no branches: the compiler vectorises it (gathers) with -march=native.
// The backward avoids atomics: thread 0 accumulates into the output gradient, every other thread into a
// private buffer the size of the table (kept between calls), summed into the output at the end; an
// `omp atomic` add instead made the table backward ~5x slower (uncontended atomics stop vectorisation).
#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <type_traits>
#include <vector>

#ifndef HASHGRID_BLOCK
#define HASHGRID_BLOCK 2048
#endif

namespace {

constexpr int64_t kBlock = HASHGRID_BLOCK;

struct Grid {
  const int64_t* res;      // (L,) cells per axis
  const int64_t* offsets;  // (L,) first table row of each level
  const uint8_t* hashed;   // (L,) 1 if the level is hashed
  int64_t levels;
  uint32_t hash_mask;      // hashmap_size - 1 (a power of two)
};

// Cell of x on a level of `res` cells (x clamped to [0, 1]; NaN reads as 0, so rows stay in range) and
// the per-axis factors w1[d][b]: {1 - f_d, f_d}.
template <typename T>
inline void locate(const T* x, T r, int32_t cmax, uint32_t c[3], T w1[3][2]) {
  for (int d = 0; d < 3; ++d) {
    T xd = x[d] > T(0) ? x[d] : T(0);
    xd = xd < T(1) ? xd : T(1);
    const T pos = xd * r;
    int32_t ci = static_cast<int32_t>(pos);  // pos >= 0, so truncation is floor
    ci = ci < cmax ? ci : cmax;
    c[d] = static_cast<uint32_t>(ci);
    const T f = pos - T(ci);
    w1[d][0] = T(1) - f;
    w1[d][1] = f;
  }
}

// Row (within its level) of corner k of cell c.
template <bool HASHED>
inline uint32_t corner_row(const uint32_t c[3], int k, uint32_t stride, uint32_t mask) {
  const uint32_t a = c[0] + (k & 1), b = c[1] + ((k >> 1) & 1), e = c[2] + ((k >> 2) & 1);
  if (HASHED) return (a ^ (b * 2654435761u) ^ (e * 805459861u)) & mask;
  return a + stride * (b + stride * e);
}

template <typename T>
inline T corner_weight(const T w1[3][2], int k) {
  return w1[0][k & 1] * w1[1][(k >> 1) & 1] * w1[2][(k >> 2) & 1];
}

// FT > 0 fixes the feature count at compile time (unrolled, vectorised); FT == 0 reads it at run time.
// out[i * out_stride + f] = interpolated features of sample i on one level, for i in [begin, end).
template <typename T, int FT, bool HASHED>
void level_forward(const T* __restrict x, const T* __restrict lt, T* __restrict out, int64_t begin, int64_t end,
                   int64_t out_stride, int64_t res, uint32_t mask, int64_t f_runtime) {
  const int64_t F = FT > 0 ? FT : f_runtime;
  const T r = T(res);
  const int32_t cmax = static_cast<int32_t>(res - 1);
  const uint32_t stride = static_cast<uint32_t>(res + 1);
  for (int64_t i = begin; i < end; ++i) {
    uint32_t c[3];
    T w1[3][2];
    locate(x + 3 * i, r, cmax, c, w1);
    T acc[FT > 0 ? FT : 64];
    for (int64_t f = 0; f < F; ++f) acc[f] = T(0);
#pragma GCC unroll 8
    for (int k = 0; k < 8; ++k) {
      const uint32_t row = corner_row<HASHED>(c, k, stride, mask);
      const T w = corner_weight(w1, k);
      for (int64_t f = 0; f < F; ++f) acc[f] += w * lt[row * F + f];
    }
    for (int64_t f = 0; f < F; ++f) out[i * out_stride + f] = acc[f];
  }
}

// Backward of one level. A vectorisable first loop finds every sample's corner rows and weights (kept in
// `rows`, `weights`) and, if WANT_X, adds d(sum_f go[i, f] * out[i, f]) / dx to gx[i - begin] (before the
// clamp mask); a scalar second loop adds the weighted output gradient into the level's table gradient `lg`
// (if WANT_TABLE): rows may repeat, so that part cannot be vectorised.
template <typename T, int FT, bool HASHED, bool WANT_TABLE, bool WANT_X>
void level_backward(const T* __restrict x, const T* __restrict lt, const T* __restrict go, T* __restrict lg,
                    T (*__restrict gx)[3], int64_t begin, int64_t end, int64_t go_stride, int64_t res, uint32_t mask,
                    int64_t f_runtime, uint32_t (*__restrict rows)[8], T (*__restrict weights)[8]) {
  const int64_t F = FT > 0 ? FT : f_runtime;
  const T r = T(res);
  const int32_t cmax = static_cast<int32_t>(res - 1);
  const uint32_t stride = static_cast<uint32_t>(res + 1);
  for (int64_t i = begin; i < end; ++i) {
    uint32_t c[3];
    T w1[3][2];
    locate(x + 3 * i, r, cmax, c, w1);
    T g0 = T(0), g1 = T(0), g2 = T(0);
#pragma GCC unroll 8
    for (int k = 0; k < 8; ++k) {
      const int b0 = k & 1, b1 = (k >> 1) & 1, b2 = (k >> 2) & 1;
      const uint32_t row = corner_row<HASHED>(c, k, stride, mask);
      if (WANT_TABLE) {
        rows[i - begin][k] = row;
        weights[i - begin][k] = corner_weight(w1, k);
      }
      if (WANT_X) {
        T s = T(0);
        for (int64_t f = 0; f < F; ++f) s += lt[row * F + f] * go[i * go_stride + f];
        // d w / d f_d = (+1 or -1) * product of the other two axis factors.
        g0 += (b0 ? s : -s) * (w1[1][b1] * w1[2][b2]);
        g1 += (b1 ? s : -s) * (w1[2][b2] * w1[0][b0]);
        g2 += (b2 ? s : -s) * (w1[0][b0] * w1[1][b1]);
      }
    }
    if (WANT_X) {
      gx[i - begin][0] += g0 * r;
      gx[i - begin][1] += g1 * r;
      gx[i - begin][2] += g2 * r;
    }
  }
  if (!WANT_TABLE) return;
  for (int64_t i = begin; i < end; ++i) {
    const T* g = go + i * go_stride;
    for (int k = 0; k < 8; ++k) {
      T* dst = lg + rows[i - begin][k] * F;
      const T w = weights[i - begin][k];
      for (int64_t f = 0; f < F; ++f) dst[f] += w * g[f];
    }
  }
}

template <typename T, int FT>
void forward_impl(const T* x, const T* table, T* out, int64_t n, int64_t f_runtime, const Grid& g, int threads) {
  const int64_t F = FT > 0 ? FT : f_runtime;
  const int64_t blocks = (n + kBlock - 1) / kBlock;
  threads = static_cast<int>(std::max<int64_t>(1, std::min<int64_t>(threads, blocks)));  // no idle wake-ups
#pragma omp parallel for schedule(static) num_threads(threads)
  for (int64_t blk = 0; blk < blocks; ++blk) {
    const int64_t begin = blk * kBlock, end = std::min(n, begin + kBlock);
    for (int64_t l = 0; l < g.levels; ++l) {
      const T* lt = table + g.offsets[l] * F;
      T* o = out + l * F;
      if (g.hashed[l]) level_forward<T, FT, true>(x, lt, o, begin, end, g.levels * F, g.res[l], g.hash_mask, F);
      else level_forward<T, FT, false>(x, lt, o, begin, end, g.levels * F, g.res[l], g.hash_mask, F);
    }
  }
}

// Per-thread gradient buffers, kept per calling thread so that repeated calls do not page-fault anew.
template <typename T>
std::vector<T>& scratch() {
  static thread_local std::vector<T> buffer;
  return buffer;
}

template <typename T, int FT>
void backward_impl(const T* x, const T* table, const T* grad_out, T* grad_table, T* grad_x, int64_t n,
                   int64_t f_runtime, int64_t rows, const Grid& g, int threads) {
  const int64_t F = FT > 0 ? FT : f_runtime;
  const int64_t size = rows * F;
  const int64_t blocks = (n + kBlock - 1) / kBlock;
  threads = static_cast<int>(std::max<int64_t>(1, std::min<int64_t>(threads, blocks)));
  std::vector<T>& buffer = scratch<T>();
  if (grad_table != nullptr && threads > 1 && buffer.size() < static_cast<size_t>((threads - 1) * size)) {
    buffer.assign(static_cast<size_t>((threads - 1) * size), T(0));
  }
  const int64_t go_stride = g.levels * F;
#pragma omp parallel num_threads(threads)
  {
    const int t = omp_get_thread_num();
    const int used = omp_get_num_threads();
    std::vector<uint32_t> rows_block(kBlock * 8);  // per-thread block scratch (on the heap: thread stacks
    std::vector<T> weights_block(kBlock * 8);      // may be small)
    std::vector<T> gx_block(kBlock * 3);
    auto rows = reinterpret_cast<uint32_t(*)[8]>(rows_block.data());
    auto w = reinterpret_cast<T(*)[8]>(weights_block.data());
    const uint32_t mask = g.hash_mask;
    auto gx = reinterpret_cast<T(*)[3]>(gx_block.data());
    T* my_grad = grad_table;
    if (grad_table != nullptr && t > 0) {
      my_grad = buffer.data() + (t - 1) * size;
      std::fill(my_grad, my_grad + size, T(0));
    }
#pragma omp for schedule(static)
    for (int64_t blk = 0; blk < blocks; ++blk) {
      const int64_t begin = blk * kBlock, end = std::min(n, begin + kBlock);
      std::fill(gx_block.begin(), gx_block.end(), T(0));
      for (int64_t l = 0; l < g.levels; ++l) {
        const int64_t res = g.res[l];
        const T* go = grad_out + l * F;
        const T* lt = table + g.offsets[l] * F;
        T* lg = grad_table != nullptr ? my_grad + g.offsets[l] * F : nullptr;
        const bool hashed = g.hashed[l] != 0;
        if (lg != nullptr && grad_x != nullptr) {
          if (hashed) level_backward<T, FT, true, true, true>(x, lt, go, lg, gx, begin, end, go_stride, res, mask, F, rows, w);
          else level_backward<T, FT, false, true, true>(x, lt, go, lg, gx, begin, end, go_stride, res, mask, F, rows, w);
        } else if (lg != nullptr) {
          if (hashed) level_backward<T, FT, true, true, false>(x, lt, go, lg, gx, begin, end, go_stride, res, mask, F, rows, w);
          else level_backward<T, FT, false, true, false>(x, lt, go, lg, gx, begin, end, go_stride, res, mask, F, rows, w);
        } else {
          if (hashed) level_backward<T, FT, true, false, true>(x, lt, go, lg, gx, begin, end, go_stride, res, mask, F, rows, w);
          else level_backward<T, FT, false, false, true>(x, lt, go, lg, gx, begin, end, go_stride, res, mask, F, rows, w);
        }
      }
      if (grad_x != nullptr) {
        for (int64_t i = begin; i < end; ++i) {
          for (int d = 0; d < 3; ++d) {
            const T xd = x[3 * i + d];
            grad_x[3 * i + d] = (xd >= T(0) && xd <= T(1)) ? gx[i - begin][d] : T(0);  // clamp's gradient
          }
        }
      }
    }
    if (grad_table != nullptr && used > 1) {
#pragma omp for schedule(static)
      for (int64_t j = 0; j < size; ++j) {
        T s = T(0);
        for (int u = 1; u < used; ++u) s += buffer[(u - 1) * size + j];
        grad_table[j] += s;
      }
    }
  }
}

template <typename T>
void forward_dispatch(const void* x, const void* table, void* out, int64_t n, int64_t F, const Grid& g, int th) {
  auto xs = static_cast<const T*>(x);
  auto ts = static_cast<const T*>(table);
  auto os = static_cast<T*>(out);
  // Only float32 with F = 2 (the training case) is specialised; float64 (tests) takes the generic path.
  if (std::is_same<T, float>::value && F == 2) forward_impl<T, 2>(xs, ts, os, n, F, g, th);
  else forward_impl<T, 0>(xs, ts, os, n, F, g, th);
}

template <typename T>
void backward_dispatch(const void* x, const void* table, const void* grad_out, void* grad_table, void* grad_x,
                       int64_t n, int64_t F, int64_t rows, const Grid& g, int th) {
  auto xs = static_cast<const T*>(x);
  auto ts = static_cast<const T*>(table);
  auto go = static_cast<const T*>(grad_out);
  auto gt = static_cast<T*>(grad_table);
  auto gx = static_cast<T*>(grad_x);
  if (std::is_same<T, float>::value && F == 2) backward_impl<T, 2>(xs, ts, go, gt, gx, n, F, rows, g, th);
  else backward_impl<T, 0>(xs, ts, go, gt, gx, n, F, rows, g, th);
}

}  // namespace

extern "C" {

// dtype: 0 float32, 1 float64. x (n, 3), table (rows, F), out (n, levels * F), all contiguous; F <= 64.
int avatarpose_hashgrid_forward(int dtype, const void* x, const void* table, void* out, int64_t n, int64_t F,
                                const int64_t* res, const int64_t* offsets, const uint8_t* hashed, int64_t levels,
                                int64_t hashmap_size, int threads) {
  if (F < 1 || F > 64) return 2;
  const Grid g{res, offsets, hashed, levels, static_cast<uint32_t>(hashmap_size - 1)};
  if (dtype == 0) forward_dispatch<float>(x, table, out, n, F, g, std::max(threads, 1));
  else if (dtype == 1) forward_dispatch<double>(x, table, out, n, F, g, std::max(threads, 1));
  else return 1;
  return 0;
}

// grad_out (n, levels * F); grad_table (rows, F) must be zeroed by the caller, or NULL; grad_x (n, 3) is
// written, or NULL.
int avatarpose_hashgrid_backward(int dtype, const void* x, const void* table, const void* grad_out,
                                 void* grad_table, void* grad_x, int64_t n, int64_t F, int64_t rows,
                                 const int64_t* res, const int64_t* offsets, const uint8_t* hashed, int64_t levels,
                                 int64_t hashmap_size, int threads) {
  if (F < 1 || F > 64) return 2;
  const Grid g{res, offsets, hashed, levels, static_cast<uint32_t>(hashmap_size - 1)};
  if (dtype == 0) backward_dispatch<float>(x, table, grad_out, grad_table, grad_x, n, F, rows, g, threads);
  else if (dtype == 1) backward_dispatch<double>(x, table, grad_out, grad_table, grad_x, n, F, rows, g, threads);
  else return 1;
  return 0;
}

}  // extern "C"
