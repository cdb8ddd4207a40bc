// Fused multiresolution hash-grid encoding on CPU: forward and backward, OpenMP over samples.
//
// Plain C ABI (called through ctypes), no torch headers: the whole file compiles in about a second.
// Conventions are those of avatarpose_core/avatar/hash_kernels.py. The backward avoids atomics: thread 0
// accumulates into the output gradient, every other thread into a private buffer of the table's size,
// and the buffers are summed into the output at the end (in parallel over rows).
#include <omp.h>

#include <cmath>
#include <cstdint>
#include <vector>

namespace {

struct Grid {
  const int64_t* res;      // (L,) cells per axis
  const int64_t* offsets;  // (L,) first table row of each level
  const uint8_t* hashed;   // (L,) 1 if the level is hashed
  int64_t levels;
  uint32_t hash_mask;      // hashmap_size - 1 (a power of two)
};

// The 8 corner rows of one point on one level and its per-axis factors w1[d] = {1 - f_d, f_d}.
template <typename T>
struct Corners {
  int64_t rows[8];
  T w1[3][2];
};

template <typename T>
inline void locate(const Grid& g, int64_t level, const T* x, Corners<T>& c) {
  const int64_t res = g.res[level];
  int64_t cell[3];
  for (int d = 0; d < 3; ++d) {
    T xd = x[d] > T(0) ? x[d] : T(0);  // clamp to [0, 1]; NaN reads as 0, so rows stay in range
    xd = xd < T(1) ? xd : T(1);
    const T pos = xd * T(res);
    int64_t ci = static_cast<int64_t>(std::floor(pos));
    ci = ci < res - 1 ? ci : res - 1;
    cell[d] = ci;
    const T f = pos - T(ci);
    c.w1[d][0] = T(1) - f;
    c.w1[d][1] = f;
  }
  const int64_t off = g.offsets[level];
  if (g.hashed[level]) {
    for (int k = 0; k < 8; ++k) {
      const uint32_t h = static_cast<uint32_t>(cell[0] + (k & 1)) ^
                         static_cast<uint32_t>(cell[1] + ((k >> 1) & 1)) * 2654435761u ^
                         static_cast<uint32_t>(cell[2] + ((k >> 2) & 1)) * 805459861u;
      c.rows[k] = off + (h & g.hash_mask);
    }
  } else {
    const int64_t s = res + 1;
    for (int k = 0; k < 8; ++k) {
      c.rows[k] = off + (cell[0] + (k & 1)) + s * ((cell[1] + ((k >> 1) & 1)) + s * (cell[2] + ((k >> 2) & 1)));
    }
  }
}

// FT > 0 fixes the feature count at compile time (unrolled inner loops); FT == 0 reads it at run time.
template <typename T, int FT>
void forward_impl(const T* x, const T* table, T* out, int64_t n, int64_t f_runtime, const Grid& g, int threads) {
  const int64_t F = FT > 0 ? FT : f_runtime;
#pragma omp parallel for schedule(static) num_threads(threads)
  for (int64_t i = 0; i < n; ++i) {
    const T* xi = x + 3 * i;
    T* oi = out + i * g.levels * F;
    Corners<T> c;
    for (int64_t l = 0; l < g.levels; ++l) {
      locate(g, l, xi, c);
      T* o = oi + l * F;
      for (int64_t f = 0; f < F; ++f) o[f] = T(0);
      for (int k = 0; k < 8; ++k) {
        const T w = c.w1[0][k & 1] * c.w1[1][(k >> 1) & 1] * c.w1[2][(k >> 2) & 1];
        const T* row = table + c.rows[k] * F;
        for (int64_t f = 0; f < F; ++f) o[f] += w * row[f];
      }
    }
  }
}

template <typename T, int FT>
void backward_impl(const T* x, const T* table, const T* grad_out, T* grad_table, T* grad_x, int64_t n,
                   int64_t f_runtime, int64_t rows, const Grid& g, int threads) {
  const int64_t F = FT > 0 ? FT : f_runtime;
  const int64_t size = rows * F;
  std::vector<std::vector<T>> private_grads(threads > 1 ? threads - 1 : 0);
  std::vector<T*> grads(threads, grad_table);
  int used_threads = 1;
#pragma omp parallel num_threads(threads)
  {
    const int t = omp_get_thread_num();
#pragma omp single
    used_threads = omp_get_num_threads();
    if (grad_table != nullptr && t > 0) {
      private_grads[t - 1].assign(size, T(0));  // first touch by its owner thread
      grads[t] = private_grads[t - 1].data();
    }
    T* my_grad = grads[t];
#pragma omp for schedule(static)
    for (int64_t i = 0; i < n; ++i) {
      const T* xi = x + 3 * i;
      T gx[3] = {T(0), T(0), T(0)};
      Corners<T> c;
      for (int64_t l = 0; l < g.levels; ++l) {
        locate(g, l, xi, c);
        const T* go = grad_out + (i * g.levels + l) * F;
        T gf[3] = {T(0), T(0), T(0)};  // d loss / d fraction on this level
        for (int k = 0; k < 8; ++k) {
          const int b0 = k & 1, b1 = (k >> 1) & 1, b2 = (k >> 2) & 1;
          if (my_grad != nullptr) {
            const T w = c.w1[0][b0] * c.w1[1][b1] * c.w1[2][b2];
            T* gr = my_grad + c.rows[k] * F;
            for (int64_t f = 0; f < F; ++f) gr[f] += w * go[f];
          }
          if (grad_x != nullptr) {
            const T* row = table + c.rows[k] * F;
            T s = T(0);
            for (int64_t f = 0; f < F; ++f) s += row[f] * go[f];
            // d w / d f_d = (+1 or -1) * product of the other two axis factors.
            gf[0] += (b0 ? T(1) : T(-1)) * c.w1[1][b1] * c.w1[2][b2] * s;
            gf[1] += (b1 ? T(1) : T(-1)) * c.w1[2][b2] * c.w1[0][b0] * s;
            gf[2] += (b2 ? T(1) : T(-1)) * c.w1[0][b0] * c.w1[1][b1] * s;
          }
        }
        const T res = T(g.res[l]);
        for (int d = 0; d < 3; ++d) gx[d] += gf[d] * res;
      }
      if (grad_x != nullptr) {
        for (int d = 0; d < 3; ++d) {
          const bool inside = xi[d] >= T(0) && xi[d] <= T(1);  // clamp passes no gradient outside
          grad_x[3 * i + d] = inside ? gx[d] : T(0);
        }
      }
    }
    if (grad_table != nullptr && used_threads > 1) {
#pragma omp for schedule(static)
      for (int64_t j = 0; j < size; ++j) {
        T s = T(0);
        for (int u = 1; u < used_threads; ++u) s += grads[u][j];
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
  switch (F) {
    case 1: forward_impl<T, 1>(xs, ts, os, n, F, g, th); break;
    case 2: forward_impl<T, 2>(xs, ts, os, n, F, g, th); break;
    case 4: forward_impl<T, 4>(xs, ts, os, n, F, g, th); break;
    default: forward_impl<T, 0>(xs, ts, os, n, F, g, th); break;
  }
}

template <typename T>
void backward_dispatch(const void* x, const void* table, const void* grad_out, void* grad_table, void* grad_x,
                       int64_t n, int64_t F, int64_t rows, const Grid& g, int th) {
  auto xs = static_cast<const T*>(x);
  auto ts = static_cast<const T*>(table);
  auto go = static_cast<const T*>(grad_out);
  auto gt = static_cast<T*>(grad_table);
  auto gx = static_cast<T*>(grad_x);
  switch (F) {
    case 1: backward_impl<T, 1>(xs, ts, go, gt, gx, n, F, rows, g, th); break;
    case 2: backward_impl<T, 2>(xs, ts, go, gt, gx, n, F, rows, g, th); break;
    case 4: backward_impl<T, 4>(xs, ts, go, gt, gx, n, F, rows, g, th); break;
    default: backward_impl<T, 0>(xs, ts, go, gt, gx, n, F, rows, g, th); break;
  }
}

}  // namespace

extern "C" {

// dtype: 0 float32, 1 float64. x (n, 3), table (rows, F), out (n, levels * F), all contiguous.
int avatarpose_hashgrid_forward(int dtype, const void* x, const void* table, void* out, int64_t n, int64_t F,
                                const int64_t* res, const int64_t* offsets, const uint8_t* hashed, int64_t levels,
                                int64_t hashmap_size, int threads) {
  const Grid g{res, offsets, hashed, levels, static_cast<uint32_t>(hashmap_size - 1)};
  if (dtype == 0) forward_dispatch<float>(x, table, out, n, F, g, threads);
  else if (dtype == 1) forward_dispatch<double>(x, table, out, n, F, g, threads);
  else return 1;
  return 0;
}

// grad_table (rows, F) must be zeroed by the caller, or NULL; grad_x (n, 3) is written, or NULL.
int avatarpose_hashgrid_backward(int dtype, const void* x, const void* table, const void* grad_out,
                                 void* grad_table, void* grad_x, int64_t n, int64_t F, int64_t rows,
                                 const int64_t* res, const int64_t* offsets, const uint8_t* hashed, int64_t levels,
                                 int64_t hashmap_size, int threads) {
  const Grid g{res, offsets, hashed, levels, static_cast<uint32_t>(hashmap_size - 1)};
  if (threads < 1) threads = 1;
  if (dtype == 0) backward_dispatch<float>(x, table, grad_out, grad_table, grad_x, n, F, rows, g, threads);
  else if (dtype == 1) backward_dispatch<double>(x, table, grad_out, grad_table, grad_x, n, F, rows, g, threads);
  else return 1;
  return 0;
}

}  // extern "C"
