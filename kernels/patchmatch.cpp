// The PatchMatch plane cost on the CPU: 1 - NCC (plain or bilateral) between a reference patch
// and its plane-induced warps into the source views, aggregated as the mean of the best k.
//
// The twin is recon/prior/patchmatch.py's torch_plane_cost (batched torch) and plane_cost_plain
// (loops): the same formulas per hypothesis, to a float rounding. Both searches call it,
// MegaSurf's light growth and the heavy baseline, so their speed compares algorithms, not
// implementations. The design (a hypothesis per thread, the reference patch's statistics once,
// one homography per source, zero-padded sources, AVX2 gathers) is in docs/encoding.md, "The
// PatchMatch kernel"; its speed in docs/findings.md, "MegaSurf's prior at the floor".

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "softplus_math.h"  // SURFBENCH_CLONES

namespace {

constexpr int kMaxQ = 121;      // patch samples (11 x 11)
constexpr int kMaxSources = 32;

struct Camera {
  const float *K, *Kinv, *R, *t;  // [3, 3], [3, 3], [3, 3] camera-to-world, [3] centre
};

// Kinv (u + 0.5, v + 0.5, 1), as patchmatch._rays (row vector times Kinv^T).
inline void ray(const Camera& c, float u, float v, float* q) {
  const float p[3] = {u + 0.5f, v + 0.5f, 1.0f};
  for (int j = 0; j < 3; ++j) q[j] = p[0] * c.Kinv[3 * j] + p[1] * c.Kinv[3 * j + 1] + p[2] * c.Kinv[3 * j + 2];
}

// floor for |x| < 2^31 without a libm call (x86-64's baseline has no rounding instruction)
inline int floor_int(float x) {
  const int i = static_cast<int>(x);
  return x < static_cast<float>(i) ? i - 1 : i;
}

// torch.grid_sample (bilinear, zeros padding, align_corners=False) of img at continuous pixel
// (u, v) in [0, w] x [0, h]: img is the source zero-padded by one pixel on every side (pitch
// w + 2), so the corners of any such (u, v) lie inside it and their zeros are grid_sample's
// padding. The twin's normalised coordinate u / w * 2 - 1 maps back to the pixel index u - 0.5,
// which is taken directly here (the same value to a float rounding, two divisions less).
inline float sample_padded(const float* img, int pitch, float u, float v) {
  const float ix = u - 0.5f, iy = v - 0.5f;
  const int x0 = floor_int(ix), y0 = floor_int(iy);
  const float tx = ix - static_cast<float>(x0), ty = iy - static_cast<float>(y0);
  const float* p = img + (y0 + 1) * pitch + (x0 + 1);
  return (p[0] * ((1.0f - tx) * (1.0f - ty)) + p[1] * (tx * (1.0f - ty))) +
         (p[pitch] * ((1.0f - tx) * ty) + p[pitch + 1] * (tx * ty));
}

// b[q] = sample_padded(img, pitch, su[q], sv[q]) for q < Q, the same values bit for bit: eight
// samples at once with AVX2 gathers where the CPU has them (the compiler leaves this loop
// scalar), the scalar loop elsewhere.
#if defined(__x86_64__) && defined(__GNUC__)
__attribute__((target("avx2"))) void sample_lanes_avx2(const float* img, int pitch,
                                                      const float* su, const float* sv, float* b,
                                                      int Q) {
  const __m256 half = _mm256_set1_ps(0.5f), one = _mm256_set1_ps(1.0f);
  const __m256i vpitch = _mm256_set1_epi32(pitch), vone = _mm256_set1_epi32(1);
  int q = 0;
  for (; q + 8 <= Q; q += 8) {
    const __m256 ix = _mm256_sub_ps(_mm256_loadu_ps(su + q), half);
    const __m256 iy = _mm256_sub_ps(_mm256_loadu_ps(sv + q), half);
    const __m256 fx = _mm256_floor_ps(ix), fy = _mm256_floor_ps(iy);
    const __m256 tx = _mm256_sub_ps(ix, fx), ty = _mm256_sub_ps(iy, fy);
    const __m256 ux = _mm256_sub_ps(one, tx), uy = _mm256_sub_ps(one, ty);
    const __m256i x0 = _mm256_add_epi32(_mm256_cvttps_epi32(fx), vone);
    const __m256i y0 = _mm256_add_epi32(_mm256_cvttps_epi32(fy), vone);
    const __m256i idx = _mm256_add_epi32(_mm256_mullo_epi32(y0, vpitch), x0);
    const __m256 p00 = _mm256_i32gather_ps(img, idx, 4);
    const __m256 p01 = _mm256_i32gather_ps(img + 1, idx, 4);
    const __m256 p10 = _mm256_i32gather_ps(img + pitch, idx, 4);
    const __m256 p11 = _mm256_i32gather_ps(img + pitch + 1, idx, 4);
    const __m256 top = _mm256_add_ps(_mm256_mul_ps(p00, _mm256_mul_ps(ux, uy)),
                                     _mm256_mul_ps(p01, _mm256_mul_ps(tx, uy)));
    const __m256 bot = _mm256_add_ps(_mm256_mul_ps(p10, _mm256_mul_ps(ux, ty)),
                                     _mm256_mul_ps(p11, _mm256_mul_ps(tx, ty)));
    _mm256_storeu_ps(b + q, _mm256_add_ps(top, bot));
  }
  for (; q < Q; ++q) b[q] = sample_padded(img, pitch, su[q], sv[q]);
}
const bool kHasAvx2 = __builtin_cpu_supports("avx2");
#else
void sample_lanes_avx2(const float*, int, const float*, const float*, float*, int) {}
const bool kHasAvx2 = false;
#endif

inline void sample_lanes(const float* img, int pitch, const float* su, const float* sv, float* b,
                         int Q) {
  if (kHasAvx2) return sample_lanes_avx2(img, pitch, su, sv, b, Q);
  for (int q = 0; q < Q; ++q) b[q] = sample_padded(img, pitch, su[q], sv[q]);
}

struct Settings {  // the cost's settings (the patch's offsets are Context::du, dv)
  int best_k;
  float min_texture, sigma_color, min_weighted_var;
};

// The reference patch of one hypothesis, the half of the NCC that all sources share: its
// deviations from its (weighted) mean, its (weighted) variance, and whether it has texture.
struct RefPatch {
  float da[kMaxQ];
  float va;
  bool flat;
};

// mean of x [Q]: weighted (w sums to 1) or plain
template <bool W>
inline float mean_of(const float* x, const float* w, int Q) {
  float acc = 0.0f;
  if (W) {
    for (int q = 0; q < Q; ++q) acc += w[q] * x[q];
    return acc;
  }
  for (int q = 0; q < Q; ++q) acc += x[q];
  return acc / static_cast<float>(Q);
}

// the plain variance (is there texture?), used beside the weighted one with bilateral weights
inline float plain_var(const float* x, int Q) {
  const float m = mean_of<false>(x, nullptr, Q);
  float acc = 0.0f;
  for (int q = 0; q < Q; ++q) acc += (x[q] - m) * (x[q] - m);
  return acc / static_cast<float>(Q);
}

template <bool W>
inline void ref_patch(const float* a, const float* w, int Q, const Settings& s, RefPatch& r) {
  const float ma = mean_of<W>(a, w, Q);
  float sq[kMaxQ];
  for (int q = 0; q < Q; ++q) {
    r.da[q] = a[q] - ma;
    sq[q] = r.da[q] * r.da[q];
  }
  r.va = mean_of<W>(sq, w, Q);
  r.flat = W ? !(plain_var(a, Q) > s.min_texture && r.va > s.min_weighted_var)
             : !(r.va > s.min_texture);
}

// 1 - NCC of the reference patch and a source's samples b [Q]; 1 where either patch is flat.
template <bool W>
inline float ncc_cost(const RefPatch& r, const float* b, const float* w, int Q, const Settings& s) {
  const float mb = mean_of<W>(b, w, Q);
  float sq[kMaxQ], cr[kMaxQ];
  for (int q = 0; q < Q; ++q) {
    const float db = b[q] - mb;
    sq[q] = db * db;
    cr[q] = r.da[q] * db;
  }
  const float vb = mean_of<W>(sq, w, Q);
  const float ncc = mean_of<W>(cr, w, Q) / std::max(std::sqrt(r.va * vb), 1e-12f);
  const bool textured = W ? plain_var(b, Q) > s.min_texture && vb > s.min_weighted_var
                          : vb > s.min_texture;
  return !r.flat && textured ? 1.0f - std::min(std::max(ncc, -1.0f), 1.0f) : 1.0f;
}

struct Relative {
  float A[9], b[3];  // the reference camera's frame in a source's: A = R_s^T R_ref, b
};

struct Context {
  Camera ref;
  const std::vector<Camera>& srcs;
  const std::vector<Relative>& rel;
  Settings set;
  const float *rg, *sg;
  const int64_t* up;
  const float *dp, *np_;
  float* op;
  int h, w, sh, sw, Q;
  int64_t S;
  const std::vector<int>&du, &dv;
  float sigma_s;
};

// What a hypothesis's cost needs of its reference pixel alone: the patch's samples, their pixel
// centres, the bilateral weights and the patch's statistics. Consecutive hypotheses of one pixel
// (the proposals and perturbations of a candidate arrive together) share it.
struct PixelPatch {
  int u = -1, v = -1;
  float q0[3];
  float a[kMaxQ], px[kMaxQ], py[kMaxQ], wts[kMaxQ];
  RefPatch rp;
};

template <bool W>
inline void load_pixel(const Context& ctx, int u, int v, PixelPatch& pp) {
  const int Q = ctx.Q, h = ctx.h, w = ctx.w;
  const Settings& set = ctx.set;
  pp.u = u;
  pp.v = v;
  ray(ctx.ref, static_cast<float>(u), static_cast<float>(v), pp.q0);
  for (int q = 0; q < Q; ++q) {
    const int pu = std::min(std::max(u + ctx.du[q], 0), w - 1);
    const int pv = std::min(std::max(v + ctx.dv[q], 0), h - 1);
    pp.a[q] = ctx.rg[pv * w + pu];
    pp.px[q] = static_cast<float>(pu) + 0.5f;
    pp.py[q] = static_cast<float>(pv) + 0.5f;
  }
  if (W) {  // bilateral weights from the reference patch
    const float centre = pp.a[Q / 2];
    const float sc = set.sigma_color, ss = ctx.sigma_s;
    float sum = 0.0f;
    for (int q = 0; q < Q; ++q) {
      const float r2 = static_cast<float>(ctx.du[q] * ctx.du[q] + ctx.dv[q] * ctx.dv[q]);
      const float dc = pp.a[q] - centre;
      pp.wts[q] = std::exp(-(dc * dc) / (2.0f * sc * sc) - r2 / (2.0f * ss * ss));
      sum += pp.wts[q];
    }
    for (int q = 0; q < Q; ++q) pp.wts[q] /= sum;
  }
  ref_patch<W>(pp.a, pp.wts, Q, set, pp.rp);
}

// The cost of hypothesis i (W: bilateral weights), inlined into each clone of cost_range.
template <bool W>
inline float hypothesis_cost(const Context& ctx, int64_t i, PixelPatch& pp) {
  const Camera& ref = ctx.ref;
  const Settings& set = ctx.set;
  const int Q = ctx.Q, sh = ctx.sh, sw = ctx.sw;
  const float d0 = ctx.dp[i];
  const float nx = ctx.np_[3 * i], ny = ctx.np_[3 * i + 1], nz = ctx.np_[3 * i + 2];
  if (!(std::isfinite(d0) && std::isfinite(nx) && std::isfinite(ny) && std::isfinite(nz)))
    return std::numeric_limits<float>::infinity();
  float b[kMaxQ], inv_den[kMaxQ], su[kMaxQ], sv[kMaxQ];
  float costs[kMaxSources];
  const int u = static_cast<int>(ctx.up[2 * i]), v = static_cast<int>(ctx.up[2 * i + 1]);
  if (u != pp.u || v != pp.v) load_pixel<W>(ctx, u, v, pp);
  const float *px = pp.px, *py = pp.py, *wts = pp.wts, *q0 = pp.q0;
  const RefPatch& rp = pp.rp;
  // the plane n . X = cpl (X in the reference camera); a pixel p's ray meets it at
  // X = t Kinv p, t = cpl / (m . p), m = Kinv^T n
  const float cpl = (nx * q0[0] + ny * q0[1] + nz * q0[2]) * d0;
  const float n3[3] = {nx, ny, nz};
  float m[3];
  for (int k = 0; k < 3; ++k)
    m[k] = n3[0] * ref.Kinv[k] + n3[1] * ref.Kinv[3 + k] + n3[2] * ref.Kinv[6 + k];
  bool finite = true;  // every sample's ray meets the plane in front of the camera
  for (int q = 0; q < Q; ++q) {
    const float den = m[0] * px[q] + m[1] * py[q] + m[2];
    const float t = cpl / den;
    inv_den[q] = 1.0f / den;
    finite = finite && std::fabs(den) >= 1e-6f && t > 0.0f && std::isfinite(t);
  }
  const int pitch = sw + 2;
  for (int64_t s = 0; s < ctx.S; ++s) {
    const float* img = ctx.sg + s * (sh + 2) * pitch;
    const Relative& rel = ctx.rel[s];
    // the plane's homography into source s: H = K_s (cpl A + b n^T) Kinv, A = R_s^T R_ref,
    // b = R_s^T (c_ref - c_s); H p = (n . Kinv p) x, x the point's source pixel times depth
    float M[9], H[9], KM[9];
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) M[3 * r + k] = cpl * rel.A[3 * r + k] + rel.b[r] * n3[k];
    const float* Ks = ctx.srcs[s].K;
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k)
        KM[3 * r + k] = Ks[3 * r] * M[k] + Ks[3 * r + 1] * M[3 + k] + Ks[3 * r + 2] * M[6 + k];
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k)
        H[3 * r + k] = KM[3 * r] * ref.Kinv[k] + KM[3 * r + 1] * ref.Kinv[3 + k] +
                       KM[3 * r + 2] * ref.Kinv[6 + k];
    // every sample's pixel in the source (vector lanes), then the samples if all are inside
    int outside = !finite;
#pragma omp simd reduction(| : outside)
    for (int q = 0; q < Q; ++q) {
      const float x0 = H[0] * px[q] + H[1] * py[q] + H[2];
      const float x1 = H[3] * px[q] + H[4] * py[q] + H[5];
      const float x2 = H[6] * px[q] + H[7] * py[q] + H[8];
      const float z = x2 * inv_den[q];  // the point's depth in source s
      const float inv = 1.0f / x2;
      su[q] = x0 * inv;
      sv[q] = x1 * inv;
      outside |= !(z > 1e-6f && su[q] >= 0.0f && su[q] <= sw && sv[q] >= 0.0f && sv[q] <= sh);
    }
    if (outside) {
      costs[s] = 2.0f;
      continue;
    }
    sample_lanes(img, pitch, su, sv, b, Q);
    costs[s] = ncc_cost<W>(rp, b, wts, Q, set);
  }
  std::sort(costs, costs + ctx.S);
  const int k = static_cast<int>(std::min<int64_t>(set.best_k, ctx.S));
  float total = 0.0f;
  for (int j = 0; j < k; ++j) total += costs[j];
  return total / static_cast<float>(k);
}

// The costs of hypotheses [begin, end) (the AVX2 clone vectorises the per-sample loops).
SURFBENCH_CLONES __attribute__((flatten)) void cost_range(const Context& ctx, int64_t begin, int64_t end) {
  if (ctx.set.sigma_color > 0.0f) {
    PixelPatch pp;
    for (int64_t i = begin; i < end; ++i) ctx.op[i] = hypothesis_cost<true>(ctx, i, pp);
  } else {
    PixelPatch pp;
    for (int64_t i = begin; i < end; ++i) ctx.op[i] = hypothesis_cost<false>(ctx, i, pp);
  }
}

at::Tensor plane_cost(const at::Tensor& ref_grey_, const at::Tensor& ref_cam_,
                      const at::Tensor& src_grey_, const at::Tensor& src_cam_,
                      const at::Tensor& uv_, const at::Tensor& depth_, const at::Tensor& normal_,
                      int64_t patch, int64_t dilation, int64_t best_k, double min_texture,
                      double sigma_color, double min_weighted_var) {
  // ref_cam [4, 3, 3]: K, Kinv, R and (t, 0, 0); src_cam [S, 4, 3, 3] likewise; greys float32
  auto ref_grey = ref_grey_.contiguous();
  auto src_grey = src_grey_.contiguous();
  auto ref_cam = ref_cam_.contiguous();
  auto src_cam = src_cam_.contiguous();
  auto uv = uv_.to(at::kLong).contiguous();
  auto depth = depth_.contiguous();
  auto normal = normal_.contiguous();
  TORCH_CHECK(ref_grey.scalar_type() == at::kFloat && src_grey.scalar_type() == at::kFloat &&
                  depth.scalar_type() == at::kFloat && normal.scalar_type() == at::kFloat &&
                  ref_cam.scalar_type() == at::kFloat && src_cam.scalar_type() == at::kFloat,
              "patchmatch: float32 tensors only");
  TORCH_CHECK(ref_grey.dim() == 2 && src_grey.dim() == 3 && ref_cam.numel() == 36 &&
                  src_cam.size(0) == src_grey.size(0) && src_cam.numel() == 36 * src_grey.size(0),
              "patchmatch: ref [H, W] and cameras [4, 3, 3], padded sources [S, H' + 2, W' + 2] and [S, 4, 3, 3]");
  const int64_t n = uv.size(0), S = src_grey.size(0);
  const int Q = static_cast<int>(patch * patch);
  TORCH_CHECK(Q <= kMaxQ && S >= 1 && S <= kMaxSources, "patchmatch: patch <= 11, 1-32 sources");
  const int h = static_cast<int>(ref_grey.size(0)), w = static_cast<int>(ref_grey.size(1));
  // the sources arrive zero-padded by one pixel on every side (sample_padded)
  const int sh = static_cast<int>(src_grey.size(1)) - 2, sw = static_cast<int>(src_grey.size(2)) - 2;
  TORCH_CHECK(sh >= 1 && sw >= 1, "patchmatch: padded sources [S, H' + 2, W' + 2]");
  const float* rg = ref_grey.data_ptr<float>();
  const float* sg = src_grey.data_ptr<float>();
  const float* rc = ref_cam.data_ptr<float>();
  const float* sc = src_cam.data_ptr<float>();
  const Camera ref{rc, rc + 9, rc + 18, rc + 27};
  std::vector<Camera> srcs;
  for (int64_t s = 0; s < S; ++s) {
    const float* c = sc + 36 * s;
    srcs.push_back({c, c + 9, c + 18, c + 27});
  }
  // per source: A = R_s^T R_ref and b = R_s^T (c_ref - c_s), the reference camera's frame in
  // the source's
  std::vector<Relative> rel(S);
  for (int64_t s = 0; s < S; ++s) {
    const Camera& c = srcs[s];
    for (int r = 0; r < 3; ++r) {
      for (int k = 0; k < 3; ++k)
        rel[s].A[3 * r + k] = c.R[r] * ref.R[k] + c.R[3 + r] * ref.R[3 + k] + c.R[6 + r] * ref.R[6 + k];
      rel[s].b[r] = c.R[r] * (ref.t[0] - c.t[0]) + c.R[3 + r] * (ref.t[1] - c.t[1]) +
                    c.R[6 + r] * (ref.t[2] - c.t[2]);
    }
  }
  const Settings set{static_cast<int>(best_k), static_cast<float>(min_texture),
                     static_cast<float>(sigma_color), static_cast<float>(min_weighted_var)};
  // patch offsets in the order of patch_offsets (dv outer, du inner), and their squared radii
  const int r = static_cast<int>(patch / 2 * dilation);
  std::vector<int> du, dv;
  for (int y = -r; y <= r; y += static_cast<int>(dilation))
    for (int x = -r; x <= r; x += static_cast<int>(dilation)) {
      dv.push_back(y);
      du.push_back(x);
    }
  const float sigma_s = std::max(1.0f, static_cast<float>(r));
  auto out = at::empty({n}, depth.options());
  const int64_t* up = uv.data_ptr<int64_t>();
  const float* dp = depth.data_ptr<float>();
  const float* np_ = normal.data_ptr<float>();
  float* op = out.data_ptr<float>();
  const Context ctx{ref, srcs, rel, set, rg, sg, up, dp, np_, op, h, w, sh, sw, Q, S, du, dv,
                    sigma_s};
  at::parallel_for(0, n, 64, [&](int64_t begin, int64_t end) { cost_range(ctx, begin, end); });
  return out;
}

}  // namespace

TORCH_LIBRARY(surfbench_patchmatch, m) { m.def("plane_cost", &plane_cost); }
