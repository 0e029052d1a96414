// The hash-grid encoding on the CPU: forward, table backward and jets in one compiled pass.
//
// Same maths as recon/encoding.py (the reference twin) and recon/_encoding_fast.py; the layout
// and the design choices are in docs/encoding.md, "The compiled kernel". In short:
// - the table is read and its gradient summed row-major, [R, F] (a corner's features in one
//   cache line), converted from and to the parameter's feature-major [F, R] at the op's border;
// - the forward runs in parallel over points (or groups of points), every active level of a
//   point at once, so each output row is written once and whole;
// - the backward runs in parallel over levels (a free thread takes the next, finest first): the
//   levels own disjoint rows of the table, so no two threads ever add into the same entry, there
//   are no per-thread buffers, and the sum into each entry runs over the points in their order
//   whatever the thread count (the result is the same at 1, 2 or 16 threads);
// - `groups`: points g, g + N/G, g + 2N/G, ... (a sample and its finite-difference taps) are a
//   group; at every level where a point of the group lies in the first point's cell, its corner
//   rows and features are the ones already loaded, and in the backward its corner gradients are
//   summed locally and added to the table once per group;
// - hashing in uint32: the hash keeps the low log2 T <= 30 bits, and uint32 products wrap mod
//   2^32, so (i * P) & (T - 1) is exact (the reference computes it in int64).
// Inputs outside [0, 1]^3 are clamped (NaN becomes 0, so a bad point never reads out of bounds).

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

namespace {

constexpr uint32_t kPrimeY = 2654435761u;
constexpr uint32_t kPrimeZ = 805459861u;
constexpr int kMaxFeatures = 32;

struct Level {
  int32_t res;
  bool dense;
  uint32_t mask;   // T - 1 (hashed levels)
  int64_t offset;  // first row of the level in the flat table
  int64_t s1, s2;  // dense strides: res + 1, (res + 1)^2
};

// meta: int64 [L, 4] rows (resolution, dense, size, offset), one per active level.
std::vector<Level> levels_of(const at::Tensor& meta) {
  TORCH_CHECK(meta.dim() == 2 && meta.size(1) == 4 && meta.scalar_type() == at::kLong,
              "hashgrid: meta must be int64 [L, 4]");
  auto m = meta.contiguous();
  const int64_t* p = m.data_ptr<int64_t>();
  std::vector<Level> out;
  for (int64_t l = 0; l < m.size(0); ++l) {
    const int64_t res = p[4 * l], dense = p[4 * l + 1], size = p[4 * l + 2];
    TORCH_CHECK(res >= 1 && res < (1 << 30), "hashgrid: bad resolution");
    TORCH_CHECK(dense || (size & (size - 1)) == 0, "hashgrid: hashed size must be 2^k");
    out.push_back({static_cast<int32_t>(res), dense != 0, static_cast<uint32_t>(size - 1),
                   p[4 * l + 3], res + 1, (res + 1) * (res + 1)});
  }
  return out;
}

template <typename T>
inline T clamp01(T v) {
  return v > T(0) ? (v < T(1) ? v : T(1)) : T(0);  // NaN -> 0
}

// One point at one level: its cell, the trilinear factors per axis and the 8 corner rows.
template <typename T>
struct Cell {
  int32_t i[3];
  T a[3][2];  // a[axis][bit]: 1 - beta (bit 0), beta (bit 1)
};

// x_l = x * res, i0 = min(floor(x_l), res - 1), beta = x_l - i0, as the reference. x_l >= 0
// (x is clamped), so floor is the integer conversion's truncation (no libm call without SSE4.1).
template <typename T>
inline void locate(const Level& L, const T* xc, Cell<T>& c) {
  const T res = static_cast<T>(L.res);
  for (int d = 0; d < 3; ++d) {
    const T xl = xc[d] * res;
    int32_t i = static_cast<int32_t>(xl);
    if (i > L.res - 1) i = L.res - 1;
    c.i[d] = i;
    const T b = xl - static_cast<T>(i);
    c.a[d][0] = T(1) - b;
    c.a[d][1] = b;
  }
}

inline bool same_cell(const int32_t* a, const int32_t* b) {
  return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
}

// Corner c = (bx << 2) | (by << 1) | bz, the product order of the reference.
inline void corner_rows(const Level& L, const int32_t* i, int64_t* rows) {
  if (L.dense) {
    const int64_t x[2] = {i[0], i[0] + 1};
    const int64_t y[2] = {i[1] * L.s1, (i[1] + 1) * L.s1};
    const int64_t z[2] = {i[2] * L.s2, (i[2] + 1) * L.s2};
    for (int c = 0; c < 8; ++c) rows[c] = L.offset + x[c >> 2] + y[(c >> 1) & 1] + z[c & 1];
  } else {
    const uint32_t ix = static_cast<uint32_t>(i[0]), iy = static_cast<uint32_t>(i[1]),
                   iz = static_cast<uint32_t>(i[2]);
    const uint32_t x[2] = {ix, ix + 1u};
    const uint32_t y[2] = {iy * kPrimeY, (iy + 1u) * kPrimeY};
    const uint32_t z[2] = {iz * kPrimeZ, (iz + 1u) * kPrimeZ};
    for (int c = 0; c < 8; ++c)
      rows[c] = L.offset + static_cast<int64_t>((x[c >> 2] ^ y[(c >> 1) & 1] ^ z[c & 1]) & L.mask);
  }
}

template <typename T>
inline void weights(const Cell<T>& c, T* w) {
  for (int k = 0; k < 8; ++k) w[k] = (c.a[0][k >> 2] * c.a[1][(k >> 1) & 1]) * c.a[2][k & 1];
}

// dw/dx_a = res * w_a'(beta_a) * (the other two factors), w_0' = -1, w_1' = +1; zero where the
// point was clamped along axis a (as autograd gives through clamp).
template <typename T>
inline void weight_jacobian(const Level& L, const Cell<T>& c, const T* inside, T (*dw)[8]) {
  const T res = static_cast<T>(L.res);
  for (int k = 0; k < 8; ++k) {
    const int bx = k >> 2, by = (k >> 1) & 1, bz = k & 1;
    const T sx = bx ? res : -res, sy = by ? res : -res, sz = bz ? res : -res;
    dw[0][k] = (sx * c.a[1][by]) * c.a[2][bz] * inside[0];
    dw[1][k] = (c.a[0][bx] * sy) * c.a[2][bz] * inside[1];
    dw[2][k] = (c.a[0][bx] * c.a[1][by]) * sz * inside[2];
  }
}

template <typename T>
inline void load_clamped(const T* x, T* xc) {
  for (int d = 0; d < 3; ++d) xc[d] = clamp01(x[d]);
}

// body(l) for every level, each level on one thread, taken in turn from the finest (the dearest:
// its table is the largest) by whichever thread is free. Levels own disjoint table rows and each
// sums over the points in order, so the result is the same at any thread count.
template <typename Body>
void over_levels(int64_t levels, const Body& body) {
  const int threads = static_cast<int>(std::min<int64_t>(at::get_num_threads(), levels));
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
  for (int64_t k = 0; k < levels; ++k) body(levels - 1 - k);
}

// FT > 0: the feature count as a compile-time constant (unrolled); FT = 0: F at run time.
template <typename T, int FT>
void forward_impl(const T* x, const T* table, T* out, const std::vector<Level>& levels,
                  int64_t rows_total, int64_t n, int64_t groups, int64_t f_rt, int64_t width) {
  const int64_t F = FT > 0 ? FT : f_rt;
  const int64_t per = n / groups;  // points per member of a group
  at::parallel_for(0, per, 256, [&](int64_t begin, int64_t end) {
    T vals[8 * kMaxFeatures], other[8 * kMaxFeatures], w[8];
    int64_t rows[8];
    for (int64_t g = begin; g < end; ++g) {
      for (size_t l = 0; l < levels.size(); ++l) {
        const Level& L = levels[l];
        Cell<T> first;
        for (int64_t k = 0; k < groups; ++k) {
          const int64_t p = g + k * per;
          T xc[3];
          load_clamped(x + 3 * p, xc);
          Cell<T> c;
          locate(L, xc, c);
          const T* v = vals;
          if (k == 0 || !same_cell(c.i, first.i)) {
            T* dst = k == 0 ? vals : other;
            corner_rows(L, c.i, rows);
            for (int q = 0; q < 8; ++q)
              for (int64_t f = 0; f < F; ++f) dst[f * 8 + q] = table[rows[q] * F + f];
            if (k == 0) first = c;
            v = dst;
          }
          weights(c, w);
          T* o = out + p * width + static_cast<int64_t>(l) * F;
          for (int64_t f = 0; f < F; ++f) {
            T s = T(0);
            for (int q = 0; q < 8; ++q) s += w[q] * v[f * 8 + q];
            o[f] = s;
          }
        }
      }
    }
  });
}

template <typename T, int FT>
void backward_impl(const T* x, const T* gout, T* grad, const std::vector<Level>& levels,
                   int64_t rows_total, int64_t n, int64_t groups, int64_t f_rt, int64_t width) {
  const int64_t F = FT > 0 ? FT : f_rt;
  const int64_t per = n / groups;
  const int64_t nl = static_cast<int64_t>(levels.size());
  over_levels(nl, [&](int64_t l) {
    T acc[8 * kMaxFeatures], w[8];
    int64_t rows[8];
    const Level& L = levels[l];
    for (int64_t g = 0; g < per; ++g) {
      Cell<T> first;
      for (int64_t k = 0; k < groups; ++k) {
        const int64_t p = g + k * per;
        T xc[3];
        load_clamped(x + 3 * p, xc);
        Cell<T> c;
        locate(L, xc, c);
        weights(c, w);
        const T* go = gout + p * width + l * F;
        if (k == 0) {
          first = c;
          for (int64_t f = 0; f < F; ++f)
            for (int q = 0; q < 8; ++q) acc[f * 8 + q] = w[q] * go[f];
        } else if (same_cell(c.i, first.i)) {
          for (int64_t f = 0; f < F; ++f)
            for (int q = 0; q < 8; ++q) acc[f * 8 + q] += w[q] * go[f];
        } else {
          corner_rows(L, c.i, rows);
          for (int q = 0; q < 8; ++q)
            for (int64_t f = 0; f < F; ++f) grad[rows[q] * F + f] += w[q] * go[f];
        }
      }
      corner_rows(L, first.i, rows);
      for (int q = 0; q < 8; ++q)
        for (int64_t f = 0; f < F; ++f) grad[rows[q] * F + f] += acc[f * 8 + q];
    }
  });
}

template <typename T, int FT>
void jet_forward_impl(const T* x, const T* table, T* val, T* jac, const std::vector<Level>& levels,
                      int64_t rows_total, int64_t n, int64_t f_rt, int64_t width) {
  const int64_t F = FT > 0 ? FT : f_rt;
  at::parallel_for(0, n, 256, [&](int64_t begin, int64_t end) {
    T v[8 * kMaxFeatures], w[8], dw[3][8];
    int64_t rows[8];
    for (int64_t p = begin; p < end; ++p) {
      T xc[3], inside[3];
      for (int d = 0; d < 3; ++d) {
        xc[d] = clamp01(x[3 * p + d]);
        inside[d] = (x[3 * p + d] >= T(0) && x[3 * p + d] <= T(1)) ? T(1) : T(0);
      }
      for (size_t l = 0; l < levels.size(); ++l) {
        const Level& L = levels[l];
        Cell<T> c;
        locate(L, xc, c);
        corner_rows(L, c.i, rows);
        for (int q = 0; q < 8; ++q)
          for (int64_t f = 0; f < F; ++f) v[f * 8 + q] = table[rows[q] * F + f];
        weights(c, w);
        weight_jacobian(L, c, inside, dw);
        const int64_t col = p * width + static_cast<int64_t>(l) * F;
        for (int64_t f = 0; f < F; ++f) {
          T s = T(0), sx = T(0), sy = T(0), sz = T(0);
          for (int q = 0; q < 8; ++q) {
            const T t = v[f * 8 + q];
            s += w[q] * t;
            sx += dw[0][q] * t;
            sy += dw[1][q] * t;
            sz += dw[2][q] * t;
          }
          val[col + f] = s;
          jac[col + f] = sx;
          jac[n * width + col + f] = sy;
          jac[2 * n * width + col + f] = sz;
        }
      }
    }
  });
}

template <typename T, int FT>
void jet_backward_impl(const T* x, const T* gval, const T* gjac, T* grad,
                       const std::vector<Level>& levels, int64_t rows_total, int64_t n,
                       int64_t f_rt, int64_t width) {
  const int64_t F = FT > 0 ? FT : f_rt;
  const int64_t nl = static_cast<int64_t>(levels.size());
  over_levels(nl, [&](int64_t l) {
    T w[8], dw[3][8];
    int64_t rows[8];
    const Level& L = levels[l];
    for (int64_t p = 0; p < n; ++p) {
      T xc[3], inside[3];
      for (int d = 0; d < 3; ++d) {
        xc[d] = clamp01(x[3 * p + d]);
        inside[d] = (x[3 * p + d] >= T(0) && x[3 * p + d] <= T(1)) ? T(1) : T(0);
      }
      Cell<T> c;
      locate(L, xc, c);
      corner_rows(L, c.i, rows);
      weights(c, w);
      weight_jacobian(L, c, inside, dw);
      const int64_t col = p * width + l * F;
      for (int64_t f = 0; f < F; ++f) {
        const T gv = gval[col + f], gx = gjac[col + f], gy = gjac[n * width + col + f],
                gz = gjac[2 * n * width + col + f];
        for (int q = 0; q < 8; ++q)
          grad[rows[q] * F + f] += w[q] * gv + (dw[0][q] * gx + dw[1][q] * gy + dw[2][q] * gz);
      }
    }
  });
}

// The kernels index the table row-major, [R, F]: a corner's F features in one cache line (the
// parameter is feature-major [F, R], which the PyTorch path needs). These convert at the op's
// border; with F = 1 both layouts are the same and nothing is copied.
at::Tensor row_major(const at::Tensor& table) {
  return table.size(0) == 1 ? table.contiguous() : table.t().contiguous();
}

at::Tensor feature_major(const at::Tensor& grad_rf) {
  return grad_rf.size(1) == 1 ? grad_rf.reshape({1, grad_rf.size(0)})
                              : grad_rf.t().contiguous();
}

void check_inputs(const at::Tensor& x, const at::Tensor& table) {
  TORCH_CHECK(x.device().is_cpu() && table.device().is_cpu(), "hashgrid: CPU tensors only");
  TORCH_CHECK(x.dim() == 2 && x.size(1) == 3, "hashgrid: x must be [N, 3]");
  TORCH_CHECK(table.dim() == 2 && table.size(0) <= kMaxFeatures,
              "hashgrid: table must be [F, R] with F <= 32");
  TORCH_CHECK(x.scalar_type() == table.scalar_type(), "hashgrid: x and table dtypes differ");
}

// Dispatches to the kernel instantiated for the feature count F.
#define HASHGRID_DISPATCH_F(F, KERNEL, ...) \
  switch (F) {                              \
    case 1: KERNEL<scalar_t, 1>(__VA_ARGS__); break; \
    case 2: KERNEL<scalar_t, 2>(__VA_ARGS__); break; \
    case 4: KERNEL<scalar_t, 4>(__VA_ARGS__); break; \
    default: KERNEL<scalar_t, 0>(__VA_ARGS__); break; \
  }

// out [N, out_levels * F]: the active levels' features, zeros in the inactive levels' columns.
at::Tensor encode_forward(const at::Tensor& x_, const at::Tensor& table_, const at::Tensor& meta,
                          int64_t out_levels, int64_t groups) {
  check_inputs(x_, table_);
  const auto levels = levels_of(meta);
  const int64_t n = x_.size(0), F = table_.size(0), R = table_.size(1);
  TORCH_CHECK(groups >= 1 && n % groups == 0, "hashgrid: N must be a multiple of groups");
  TORCH_CHECK(out_levels >= static_cast<int64_t>(levels.size()), "hashgrid: out_levels");
  auto x = x_.contiguous();
  auto table = row_major(table_);
  const int64_t width = out_levels * F;
  auto out = levels.size() == static_cast<size_t>(out_levels) ? at::empty({n, width}, x.options())
                                                              : at::zeros({n, width}, x.options());
  if (n == 0 || levels.empty()) return out;
  AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "hashgrid_forward", [&] {
    HASHGRID_DISPATCH_F(F, forward_impl, x.data_ptr<scalar_t>(), table.data_ptr<scalar_t>(),
                        out.data_ptr<scalar_t>(), levels, R, n, groups, F, width);
  });
  return out;
}

// d loss / d table [F, R] from d loss / d out [N, out_levels * F].
at::Tensor encode_backward(const at::Tensor& x_, const at::Tensor& gout_, const at::Tensor& meta,
                           int64_t groups, int64_t features, int64_t rows_total) {
  const auto levels = levels_of(meta);
  auto x = x_.contiguous();
  auto gout = gout_.contiguous();
  const int64_t n = x.size(0);
  auto grad = at::zeros({rows_total, features}, gout.options());  // row-major
  if (n == 0 || levels.empty()) return feature_major(grad);
  const int64_t width = gout.size(1);
  AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "hashgrid_backward", [&] {
    HASHGRID_DISPATCH_F(features, backward_impl, x.data_ptr<scalar_t>(),
                        gout.data_ptr<scalar_t>(), grad.data_ptr<scalar_t>(), levels, rows_total,
                        n, groups, features, width);
  });
  return feature_major(grad);
}

// (gamma [N, out_levels * F], d gamma / d x_a [3, N, out_levels * F]).
std::tuple<at::Tensor, at::Tensor> jet_forward(const at::Tensor& x_, const at::Tensor& table_,
                                               const at::Tensor& meta, int64_t out_levels) {
  check_inputs(x_, table_);
  const auto levels = levels_of(meta);
  auto x = x_.contiguous();
  const int64_t n = x.size(0), F = table_.size(0), R = table_.size(1), width = out_levels * F;
  auto table = row_major(table_);
  const bool full = levels.size() == static_cast<size_t>(out_levels);
  auto val = full ? at::empty({n, width}, x.options()) : at::zeros({n, width}, x.options());
  auto jac = full ? at::empty({3, n, width}, x.options()) : at::zeros({3, n, width}, x.options());
  if (n == 0 || levels.empty()) return {val, jac};
  AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "hashgrid_jet_forward", [&] {
    HASHGRID_DISPATCH_F(F, jet_forward_impl, x.data_ptr<scalar_t>(), table.data_ptr<scalar_t>(),
                        val.data_ptr<scalar_t>(), jac.data_ptr<scalar_t>(), levels, R, n, F,
                        width);
  });
  return {val, jac};
}

at::Tensor jet_backward(const at::Tensor& x_, const at::Tensor& gval_, const at::Tensor& gjac_,
                        const at::Tensor& meta, int64_t features, int64_t rows_total) {
  const auto levels = levels_of(meta);
  auto x = x_.contiguous();
  auto gval = gval_.contiguous();
  auto gjac = gjac_.contiguous();
  const int64_t n = x.size(0);
  auto grad = at::zeros({rows_total, features}, gval.options());  // row-major
  if (n == 0 || levels.empty()) return feature_major(grad);
  const int64_t width = gval.size(1);
  AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "hashgrid_jet_backward", [&] {
    HASHGRID_DISPATCH_F(features, jet_backward_impl, x.data_ptr<scalar_t>(),
                        gval.data_ptr<scalar_t>(), gjac.data_ptr<scalar_t>(),
                        grad.data_ptr<scalar_t>(), levels, rows_total, n, features, width);
  });
  return feature_major(grad);
}

}  // namespace

TORCH_LIBRARY(surfbench_hashgrid, m) {
  m.def("forward", &encode_forward);
  m.def("backward", &encode_backward);
  m.def("jet_forward", &jet_forward);
  m.def("jet_backward", &jet_backward);
}
