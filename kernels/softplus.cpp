// Softplus with torch's definition, vectorised: the SDF MLP's activation (beta = 100).
//
//   softplus(z) = z                          where beta z > threshold,
//               = log1p(exp(beta z)) / beta  elsewhere (torch.nn.functional.softplus),
//   d/dz        = 1 where beta z > threshold, else sigmoid(beta z).
//
// torch's CPU softplus ran at about 2 ns an element on 2 cores, a fifth of the SDF MLP's step
// (docs/encoding.md, "The step around the kernel"). Here exp and log1p are short polynomials
// that the compiler vectorises (no libm call in the loop), evaluated as
// log1p(exp(t)) = max(t, 0) + log1p(exp(-|t|)), so that exp only sees arguments <= 0 and log1p
// only arguments in (0, 1]:
// - exp(-a): Cephes' expf (round-to-nearest k = y / ln 2, r = y - k ln 2 in two parts, a degree-6
//   polynomial, times 2^k from the exponent bits), y clamped at -87 (below, softplus < 1e-39);
// - log1p(u) = 2 atanh(s), s = u / (2 + u) in (0, 1/3], by its series to s^13 (the next term is
//   below 2e-8 relative).
// Accuracy: within 3e-6 relative of float64 over t in [-90, 20], the same worst case as libm's
// float log1pf(expf(t)) (both are set by rounding t = beta z to float). The x86-64-v3 clone (AVX2)
// and the baseline one give the same bits: the file is compiled with -ffp-contract=off, so no
// multiply-add is fused in one clone and not in the other.

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include <cmath>
#include <cstdint>

#include "softplus_math.h"

namespace {

SURFBENCH_CLONES
void forward_range(const float* z, float* out, int64_t n, float beta, float threshold) {
#pragma omp simd
  for (int64_t i = 0; i < n; ++i) out[i] = surfbench::softplus(z[i], beta, threshold);
}

SURFBENCH_CLONES
void backward_range(const float* g, const float* z, float* out, int64_t n, float beta,
                    float threshold) {
#pragma omp simd
  for (int64_t i = 0; i < n; ++i) out[i] = g[i] * surfbench::softplus_slope(z[i], beta, threshold);
}

void check(const at::Tensor& z) {
  TORCH_CHECK(z.device().is_cpu() && z.scalar_type() == at::kFloat,
              "softplus: float32 CPU tensors only");
}

at::Tensor softplus_forward(const at::Tensor& z_, double beta, double threshold) {
  check(z_);
  auto z = z_.contiguous();
  auto out = at::empty_like(z);
  const float* zp = z.data_ptr<float>();
  float* op = out.data_ptr<float>();
  const float b = static_cast<float>(beta), th = static_cast<float>(threshold);
  at::parallel_for(0, z.numel(), 1 << 15, [&](int64_t begin, int64_t end) {
    forward_range(zp + begin, op + begin, end - begin, b, th);
  });
  return out;
}

at::Tensor softplus_backward(const at::Tensor& grad_, const at::Tensor& z_, double beta,
                             double threshold) {
  check(z_);
  check(grad_);
  auto z = z_.contiguous();
  auto grad = grad_.contiguous();
  TORCH_CHECK(grad.sizes() == z.sizes(), "softplus: gradient and input shapes differ");
  auto out = at::empty_like(z);
  const float* gp = grad.data_ptr<float>();
  const float* zp = z.data_ptr<float>();
  float* op = out.data_ptr<float>();
  const float b = static_cast<float>(beta), th = static_cast<float>(threshold);
  at::parallel_for(0, z.numel(), 1 << 15, [&](int64_t begin, int64_t end) {
    backward_range(gp + begin, zp + begin, op + begin, end - begin, b, th);
  });
  return out;
}

}  // namespace

TORCH_LIBRARY(surfbench_softplus, m) {
  m.def("forward", &softplus_forward);
  m.def("backward", &softplus_backward);
}
