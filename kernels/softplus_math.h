// exp(-a) and log1p(u) as short polynomials the compiler vectorises, for softplus (softplus.cpp
// has the derivation and the accuracy) and the fused MLP (mlp.cpp); SURFBENCH_CLONES, the
// x86-64-v3 (AVX2) and baseline clones of a loop, chosen when the library loads.
#pragma once

#include <cstdint>
#include <cstring>

#if defined(__x86_64__) && defined(__linux__)
#define SURFBENCH_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define SURFBENCH_CLONES
#endif

namespace surfbench {

inline float exp_neg(float a) {  // exp(-a) for a >= 0
  float y = -a;
  y = y < -87.0f ? -87.0f : y;
  const float k = (y * 1.44269504088896341f + 12582912.0f) - 12582912.0f;  // round(y / ln 2)
  float r = y - k * 0.693359375f;
  r = r - k * (-2.12194440e-4f);
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  const float e = p * r * r + r + 1.0f;
  const int32_t bits = (static_cast<int32_t>(k) + 127) << 23;  // 2^k, k in [-126, 0]
  float scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return e * scale;
}

inline float log1p_unit(float u) {  // log1p(u) for u in [0, 1]
  const float s = u / (2.0f + u);
  const float s2 = s * s;
  float p = 1.0f / 13.0f;
  p = p * s2 + 1.0f / 11.0f;
  p = p * s2 + 1.0f / 9.0f;
  p = p * s2 + 1.0f / 7.0f;
  p = p * s2 + 1.0f / 5.0f;
  p = p * s2 + 1.0f / 3.0f;
  p = p * s2 + 1.0f;
  return 2.0f * s * p;
}

// torch's softplus: z where beta z > threshold, else log1p(exp(beta z)) / beta
inline float softplus(float z, float beta, float threshold) {
  const float t = z * beta;
  const float m = t > 0.0f ? t : 0.0f;
  const float v = (m + log1p_unit(exp_neg(t < 0.0f ? -t : t))) / beta;
  return t > threshold ? z : v;
}

// its derivative: 1 where beta z > threshold, else sigmoid(beta z)
inline float softplus_slope(float z, float beta, float threshold) {
  const float t = z * beta;
  const float u = exp_neg(t < 0.0f ? -t : t);
  const float sig = (t >= 0.0f ? 1.0f : u) / (1.0f + u);
  return t > threshold ? 1.0f : sig;
}

}  // namespace surfbench
