// A fused MLP on the CPU: hidden layers Linear + activation (softplus or ReLU), a linear output
// layer; forward and backward, the activations never leaving the cache.
//
// The fields' MLPs are narrow (the SDF's 19 -> 64 -> 16) and see 30-40k points a step. Through
// torch every layer's [N, 64] activations, their pre-activations and their gradients make a
// round trip to memory, and BLAS is slow on such thin matrices (docs/encoding.md, "The step
// around the kernel"). Here points go in blocks of kBlock = 32: a block's inputs, every layer's
// pre-activations z and activations a, and the gradients stay in per-thread buffers (tens of
// KB), and each layer is a small matrix product with a 4 x 16 register tile (GCC vector types:
// AVX2 in the x86-64-v3 clone, SSE pairs in the baseline one, the same bits in both since the
// sources are compiled without multiply-add contraction).
//
// A training forward keeps every hidden layer's z and a ([N, 64] each: one write and one read,
// cheaper than computing softplus again); the backward then goes per layer l, from the last:
// dW_l += d^T a_{l-1}, db_l += sum of d, d <- (d W_l) * act'(z_{l-1}).
// Weight gradients are summed per thread over a fixed split of the points into one range per
// thread and then added in thread order: the result is the same at a given thread count.
// Shapes: padded to multiples of 8 inside (zero weights), never outside.

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

#include "softplus_math.h"

namespace {

constexpr int kBlock = 32;
constexpr int64_t kSoftplus = 0, kRelu = 1;

typedef float v8 __attribute__((vector_size(32), aligned(4)));  // unaligned loads allowed

inline int pad8(int n) { return (n + 7) & ~7; }

inline v8 load8(const float* p) {
  v8 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void store8(float* p, v8 v) { std::memcpy(p, &v, sizeof v); }

// C[m][n] = (ACC ? C[m][n] : bias[n] or 0) + sum_k A(m, k) B[k][n], A(m, k) = A[m * sam + k * sak],
// B row-major [K][ldb], C row-major [M][ldc]; N a multiple of 8. Tiles of MR rows x NV vectors
// of 8 columns: MR * NV accumulators in registers, each A element broadcast once per tile row.
// always_inline: inlined into each clone of gemm, they take its target (AVX2 registers); a call
// from the AVX2 clone to an out-of-line baseline copy would split every vector into SSE halves.
template <bool ACC, int MR, int NV>
__attribute__((always_inline)) inline void tile(int m, int n, int K, const float* A, int sam, int sak, const float* B, int ldb,
                 float* C, int ldc, const float* bias) {
  v8 acc[MR][NV];
  for (int i = 0; i < MR; ++i)
    for (int j = 0; j < NV; ++j)
      acc[i][j] = ACC ? load8(C + (m + i) * ldc + n + 8 * j) : (bias ? load8(bias + n + 8 * j) : v8{});
  for (int k = 0; k < K; ++k) {
    v8 b[NV];
    for (int j = 0; j < NV; ++j) b[j] = load8(B + k * ldb + n + 8 * j);
    for (int i = 0; i < MR; ++i) {
      const float a = A[(m + i) * sam + k * sak];
      // vector times scalar: GCC broadcasts the scalar (vbroadcastss)
      for (int j = 0; j < NV; ++j) acc[i][j] += b[j] * a;
    }
  }
  for (int i = 0; i < MR; ++i)
    for (int j = 0; j < NV; ++j) store8(C + (m + i) * ldc + n + 8 * j, acc[i][j]);
}

template <bool ACC, int MR>
__attribute__((always_inline)) inline void row_tiles(int m, int N, int K, const float* A, int sam, int sak, const float* B,
                      int ldb, float* C, int ldc, const float* bias) {
  int n = 0;
  for (; n + 16 <= N; n += 16) tile<ACC, MR, 2>(m, n, K, A, sam, sak, B, ldb, C, ldc, bias);
  if (n < N) tile<ACC, MR, 1>(m, n, K, A, sam, sak, B, ldb, C, ldc, bias);
}

template <bool ACC>
SURFBENCH_CLONES void gemm(int M, int N, int K, const float* A, int sam, int sak, const float* B,
                           int ldb, float* C, int ldc, const float* bias) {
  int m = 0;
  for (; m + 4 <= M; m += 4) row_tiles<ACC, 4>(m, N, K, A, sam, sak, B, ldb, C, ldc, bias);
  for (; m < M; ++m) row_tiles<ACC, 1>(m, N, K, A, sam, sak, B, ldb, C, ldc, bias);
}

SURFBENCH_CLONES void activate(const float* z, float* a, int n, int64_t kind, float beta,
                               float threshold) {
  if (kind == kRelu) {
#pragma omp simd
    for (int i = 0; i < n; ++i) a[i] = z[i] > 0.0f ? z[i] : 0.0f;
  } else {
#pragma omp simd
    for (int i = 0; i < n; ++i) a[i] = surfbench::softplus(z[i], beta, threshold);
  }
}

// d *= act'(z)
SURFBENCH_CLONES void times_slope(float* d, const float* z, int n, int64_t kind, float beta,
                                  float threshold) {
  if (kind == kRelu) {
#pragma omp simd
    for (int i = 0; i < n; ++i) d[i] = z[i] > 0.0f ? d[i] : 0.0f;
  } else {
#pragma omp simd
    for (int i = 0; i < n; ++i) d[i] *= surfbench::softplus_slope(z[i], beta, threshold);
  }
}

struct Net {
  int layers;
  std::vector<int> in, out, in_p, out_p;  // per layer, and padded to 8
  std::vector<std::vector<float>> wt;     // W^T [in][out_p], zero-padded (forward)
  std::vector<std::vector<float>> w;      // W [out][in_p], zero-padded (backward)
  std::vector<std::vector<float>> b;      // [out_p]
  int64_t act;
  float beta, threshold;
};

Net make_net(const std::vector<at::Tensor>& weights, const std::vector<at::Tensor>& biases,
             int64_t act, double beta, double threshold) {
  TORCH_CHECK(!weights.empty() && weights.size() == biases.size(), "mlp: weights and biases");
  TORCH_CHECK(act == kSoftplus || act == kRelu, "mlp: activation 0 (softplus) or 1 (relu)");
  Net net;
  net.layers = static_cast<int>(weights.size());
  net.act = act;
  net.beta = static_cast<float>(beta);
  net.threshold = static_cast<float>(threshold);
  for (int l = 0; l < net.layers; ++l) {
    auto W = weights[l].contiguous();
    auto B = biases[l].contiguous();
    TORCH_CHECK(W.dim() == 2 && W.scalar_type() == at::kFloat && W.device().is_cpu(),
                "mlp: float32 CPU weights [out, in]");
    const int o = static_cast<int>(W.size(0)), i = static_cast<int>(W.size(1));
    TORCH_CHECK(B.numel() == o, "mlp: a bias per output");
    TORCH_CHECK(l == 0 || i == net.out[l - 1], "mlp: layer sizes do not chain");
    net.in.push_back(i);
    net.out.push_back(o);
    net.in_p.push_back(pad8(i));
    net.out_p.push_back(pad8(o));
    const float* wp = W.data_ptr<float>();
    std::vector<float> wt(static_cast<size_t>(i) * pad8(o), 0.0f), w(static_cast<size_t>(o) * pad8(i), 0.0f),
        b(pad8(o), 0.0f);
    for (int r = 0; r < o; ++r)
      for (int c = 0; c < i; ++c) {
        wt[c * pad8(o) + r] = wp[r * i + c];
        w[r * pad8(i) + c] = wp[r * i + c];
      }
    std::memcpy(b.data(), B.data_ptr<float>(), sizeof(float) * o);
    net.wt.push_back(std::move(wt));
    net.w.push_back(std::move(w));
    net.b.push_back(std::move(b));
  }
  return net;
}

// The inputs as column blocks of one [N, in_0] matrix.
struct Parts {
  std::vector<at::Tensor> t;
  std::vector<int> width, col;
  int64_t n = 0;
};

Parts make_parts(const std::vector<at::Tensor>& parts, int in0) {
  Parts p;
  int col = 0;
  for (const auto& t : parts) {
    TORCH_CHECK(t.dim() == 2 && t.scalar_type() == at::kFloat && t.device().is_cpu(),
                "mlp: float32 CPU inputs [N, k]");
    p.t.push_back(t.contiguous());
    p.width.push_back(static_cast<int>(t.size(1)));
    p.col.push_back(col);
    col += static_cast<int>(t.size(1));
  }
  TORCH_CHECK(!parts.empty() && col == in0, "mlp: the inputs' widths must sum to in_0");
  p.n = parts[0].size(0);
  for (const auto& t : parts) TORCH_CHECK(t.size(0) == p.n, "mlp: inputs of different N");
  return p;
}

// Per-thread buffers of one block: the input, per layer z [kBlock][out_p] and a (hidden), and
// two gradient buffers as wide as the widest layer.
struct Block {
  std::vector<float> a0;
  std::vector<std::vector<float>> z, a;
  std::vector<float> d, dprev;
  explicit Block(const Net& net) {
    a0.assign(static_cast<size_t>(kBlock) * net.in_p[0], 0.0f);
    int widest = net.in_p[0];
    for (int l = 0; l < net.layers; ++l) {
      z.emplace_back(static_cast<size_t>(kBlock) * net.out_p[l], 0.0f);
      a.emplace_back(static_cast<size_t>(kBlock) * net.out_p[l], 0.0f);
      widest = std::max(widest, net.out_p[l]);
    }
    d.assign(static_cast<size_t>(kBlock) * widest, 0.0f);
    dprev.assign(static_cast<size_t>(kBlock) * widest, 0.0f);
  }
};

void load_block(const Parts& parts, const Net& net, int64_t p0, int rows, Block& blk) {
  const int ld = net.in_p[0];
  for (size_t j = 0; j < parts.t.size(); ++j) {
    const float* src = parts.t[j].data_ptr<float>() + p0 * parts.width[j];
    for (int r = 0; r < rows; ++r)
      std::memcpy(&blk.a0[r * ld + parts.col[j]], src + r * parts.width[j],
                  sizeof(float) * parts.width[j]);
  }
}

// z_l and a_l of every layer for `rows` points (the output layer's z is the output), into z[l]
// and a[l] ([rows][out_p_l] each, row-major): the block's buffers, or rows of the tensors a
// training forward keeps for the backward.
void forward_block(const Net& net, int rows, const float* a0, float* const* z, float* const* a) {
  const float* prev = a0;
  int ld_prev = net.in_p[0];
  for (int l = 0; l < net.layers; ++l) {
    gemm<false>(rows, net.out_p[l], net.in[l], prev, ld_prev, 1, net.wt[l].data(), net.out_p[l],
                z[l], net.out_p[l], net.b[l].data());
    if (l + 1 < net.layers) {
      activate(z[l], a[l], rows * net.out_p[l], net.act, net.beta, net.threshold);
      prev = a[l];
      ld_prev = net.out_p[l];
    }
  }
}

// out [N, out]; with `keep`, also z and a of every hidden layer ([N, out_p] each, padded), for
// the backward (the activations' round trip to memory costs less than computing them again).
std::tuple<at::Tensor, std::vector<at::Tensor>> run_forward(
    const std::vector<at::Tensor>& parts_, const std::vector<at::Tensor>& weights,
    const std::vector<at::Tensor>& biases, int64_t act, double beta, double threshold,
    bool keep) {
  const Net net = make_net(weights, biases, act, beta, threshold);
  const Parts parts = make_parts(parts_, net.in[0]);
  const int last = net.layers - 1, out_w = net.out[last], out_p = net.out_p[last];
  auto opts = parts.t[0].options();
  auto out = at::empty({parts.n, out_w}, opts);
  std::vector<at::Tensor> kept;  // z_0, a_0, z_1, a_1, ... of the hidden layers
  if (keep)
    for (int l = 0; l < last; ++l)
      for (int k = 0; k < 2; ++k) kept.push_back(at::empty({parts.n, net.out_p[l]}, opts));
  float* op = out.data_ptr<float>();
  const int64_t blocks = (parts.n + kBlock - 1) / kBlock;
  at::parallel_for(0, blocks, 8, [&](int64_t b0, int64_t b1) {
    Block blk(net);
    std::vector<float*> z(net.layers), a(net.layers);
    for (int64_t b = b0; b < b1; ++b) {
      const int64_t p0 = b * kBlock;
      const int rows = static_cast<int>(std::min<int64_t>(kBlock, parts.n - p0));
      for (int l = 0; l < net.layers; ++l) {
        const bool k = keep && l < last;
        z[l] = k ? kept[2 * l].data_ptr<float>() + p0 * net.out_p[l] : blk.z[l].data();
        a[l] = k ? kept[2 * l + 1].data_ptr<float>() + p0 * net.out_p[l] : blk.a[l].data();
      }
      load_block(parts, net, p0, rows, blk);
      forward_block(net, rows, blk.a0.data(), z.data(), a.data());
      for (int r = 0; r < rows; ++r)
        std::memcpy(op + (p0 + r) * out_w, z[last] + r * out_p, sizeof(float) * out_w);
    }
  });
  return {out, kept};
}

at::Tensor mlp_forward(const std::vector<at::Tensor>& parts, const std::vector<at::Tensor>& weights,
                       const std::vector<at::Tensor>& biases, int64_t act, double beta,
                       double threshold) {
  return std::get<0>(run_forward(parts, weights, biases, act, beta, threshold, false));
}

std::tuple<at::Tensor, std::vector<at::Tensor>> mlp_forward_train(
    const std::vector<at::Tensor>& parts, const std::vector<at::Tensor>& weights,
    const std::vector<at::Tensor>& biases, int64_t act, double beta, double threshold) {
  return run_forward(parts, weights, biases, act, beta, threshold, true);
}

// From the output gradient and what mlp_forward_train kept: (d inputs, one per part, empty where
// its bit in `need` is 0; dW per layer; db per layer).
std::tuple<std::vector<at::Tensor>, std::vector<at::Tensor>, std::vector<at::Tensor>> mlp_backward(
    const std::vector<at::Tensor>& parts_, const at::Tensor& grad_out_,
    const std::vector<at::Tensor>& weights, const std::vector<at::Tensor>& biases, int64_t act,
    double beta, double threshold, int64_t need, const std::vector<at::Tensor>& kept) {
  const Net net = make_net(weights, biases, act, beta, threshold);
  const Parts parts = make_parts(parts_, net.in[0]);
  const int L = net.layers, last = L - 1;
  TORCH_CHECK(static_cast<int>(kept.size()) == 2 * last, "mlp: z and a of every hidden layer");
  for (int l = 0; l < last; ++l)
    for (int k = 0; k < 2; ++k)
      TORCH_CHECK(kept[2 * l + k].is_contiguous() && kept[2 * l + k].size(0) == parts.n &&
                      kept[2 * l + k].size(1) == net.out_p[l],
                  "mlp: kept activations of another shape");
  auto grad_out = grad_out_.contiguous();
  TORCH_CHECK(grad_out.size(0) == parts.n && grad_out.size(1) == net.out[last],
              "mlp: grad_out must be [N, out]");
  const float* gp = grad_out.data_ptr<float>();
  std::vector<at::Tensor> d_parts;
  std::vector<float*> dpp;
  for (size_t j = 0; j < parts.t.size(); ++j) {
    const bool want = (need >> j) & 1;
    d_parts.push_back(want ? at::empty_like(parts.t[j]) : at::empty({0}, parts.t[j].options()));
    dpp.push_back(want ? d_parts.back().data_ptr<float>() : nullptr);
  }
  // one accumulator set per thread range: dW^T [in_p][out_p] and db [out_p] per layer (the
  // padded rows make every tile 4 rows high; they are never read)
  const int threads = std::max(1, at::get_num_threads());
  std::vector<std::vector<std::vector<float>>> acc_w(threads), acc_b(threads);
  for (int t = 0; t < threads; ++t)
    for (int l = 0; l < L; ++l) {
      acc_w[t].emplace_back(static_cast<size_t>(net.in_p[l]) * net.out_p[l], 0.0f);
      acc_b[t].emplace_back(net.out_p[l], 0.0f);
    }
  at::parallel_for(0, threads, 1, [&](int64_t t0, int64_t t1) {
    Block blk(net);
    for (int64_t t = t0; t < t1; ++t) {
      const int64_t begin = parts.n * t / threads, end = parts.n * (t + 1) / threads;
      for (int64_t p0 = begin; p0 < end; p0 += kBlock) {
        const int rows = static_cast<int>(std::min<int64_t>(kBlock, end - p0));
        load_block(parts, net, p0, rows, blk);
        // d = dL/dz of the output layer, zero-padded
        const int op = net.out_p[last];
        std::fill(blk.d.begin(), blk.d.begin() + rows * op, 0.0f);
        for (int r = 0; r < rows; ++r)
          std::memcpy(&blk.d[r * op], gp + (p0 + r) * net.out[last], sizeof(float) * net.out[last]);
        for (int l = last; l >= 0; --l) {
          const int o = net.out_p[l], ip = net.in_p[l];
          const float* a_prev = l == 0 ? blk.a0.data()
                                       : kept[2 * (l - 1) + 1].data_ptr<float>() + p0 * ip;
          // dW^T[k][n] += sum_r a_prev[r][k] d[r][n]
          gemm<true>(ip, o, rows, a_prev, 1, ip, blk.d.data(), o, acc_w[t][l].data(), o, nullptr);
          float* db = acc_b[t][l].data();
          for (int r = 0; r < rows; ++r)
            for (int n = 0; n < o; ++n) db[n] += blk.d[r * o + n];
          if (l == 0 && need == 0) break;
          // dprev[r][k] = sum_n d[r][n] W[n][k], then times act'(z_{l-1})
          gemm<false>(rows, ip, net.out[l], blk.d.data(), o, 1, net.w[l].data(), ip,
                      blk.dprev.data(), ip, nullptr);
          if (l > 0)
            times_slope(blk.dprev.data(), kept[2 * (l - 1)].data_ptr<float>() + p0 * ip,
                        rows * ip, net.act, net.beta, net.threshold);
          std::swap(blk.d, blk.dprev);
        }
        if (need != 0) {  // blk.d holds dL/d input [rows][in_p0]
          const int ld = net.in_p[0];
          for (size_t j = 0; j < parts.t.size(); ++j) {
            if (!dpp[j]) continue;
            for (int r = 0; r < rows; ++r)
              std::memcpy(dpp[j] + (p0 + r) * parts.width[j], &blk.d[r * ld + parts.col[j]],
                          sizeof(float) * parts.width[j]);
          }
        }
      }
    }
  });
  std::vector<at::Tensor> dW, db;
  for (int l = 0; l < L; ++l) {
    const int i = net.in[l], o = net.out[l], op = net.out_p[l];
    auto gw = at::zeros({o, i}, grad_out.options());
    auto gb = at::zeros({o}, grad_out.options());
    float* w = gw.data_ptr<float>();
    float* b = gb.data_ptr<float>();
    for (int t = 0; t < threads; ++t) {  // in thread order: the same sums at a thread count
      const float* aw = acc_w[t][l].data();
      for (int k = 0; k < i; ++k)
        for (int n = 0; n < o; ++n) w[n * i + k] += aw[k * op + n];
      for (int n = 0; n < o; ++n) b[n] += acc_b[t][l][n];
    }
    dW.push_back(gw);
    db.push_back(gb);
  }
  return {d_parts, dW, db};
}

}  // namespace

TORCH_LIBRARY(surfbench_mlp, m) {
  m.def("forward", &mlp_forward);
  m.def("forward_train", &mlp_forward_train);
  m.def("backward", &mlp_backward);
}
