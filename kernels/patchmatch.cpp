// The PatchMatch plane cost on the CPU: 1 - NCC (plain or bilateral) between a reference patch
// and its plane-induced warps into the source views, aggregated as the mean of the best k.
//
// The twin is recon/prior/patchmatch.py's torch_plane_cost (batched torch) and plane_cost_plain
// (loops): the same formulas per hypothesis, to a float rounding. Both searches call it,
// MegaSurf's light growth and the heavy baseline, so their speed compares algorithms, not
// implementations. The design (a hypothesis per thread, the reference patch's statistics once,
// one homography per source from per-source constants, zero-padded sources, vector lanes) is in docs/encoding.md, "The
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

// b[q] = sample_padded(img, pitch, su[q], sv[q]) for q < Q, the same values bit for bit: the
// corners' offsets and weights of eight samples at once in AVX2 lanes where the CPU has them
// (the compiler leaves this loop scalar), then the four taps by plain loads (they beat AVX2
// gathers on the machines measured, docs/findings.md); the scalar loop elsewhere.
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
    alignas(32) int id[8];
    alignas(32) float w00[8], w01[8], w10[8], w11[8];
    _mm256_store_si256(reinterpret_cast<__m256i*>(id), idx);
    _mm256_store_ps(w00, _mm256_mul_ps(ux, uy));
    _mm256_store_ps(w01, _mm256_mul_ps(tx, uy));
    _mm256_store_ps(w10, _mm256_mul_ps(ux, ty));
    _mm256_store_ps(w11, _mm256_mul_ps(tx, ty));
    for (int j = 0; j < 8; ++j) {
      const float* p = img + id[j];
      b[q + j] = (p[0] * w00[j] + p[1] * w01[j]) + (p[pitch] * w10[j] + p[pitch + 1] * w11[j]);
    }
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

// The sum of f(q) over q < Q in 8 interleaved partial sums combined in a fixed order: the
// compiler fills vector lanes with them (a single running sum is a chain of dependent adds, which
// it may not reorder), and every clone gives the same bits.
template <class F>
inline float sum8(int Q, F f) {
  float acc[8] = {0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f};
  int q = 0;
  for (; q + 8 <= Q; q += 8)
    for (int j = 0; j < 8; ++j) acc[j] += f(q + j);
  for (int j = 0; q + j < Q; ++j) acc[j] += f(q + j);
  return ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
}

// mean of x [Q]: weighted (w sums to 1) or plain
template <bool W>
inline float mean_of(const float* x, const float* w, int Q) {
  if (W) return sum8(Q, [&](int q) { return w[q] * x[q]; });
  return sum8(Q, [&](int q) { return x[q]; }) / static_cast<float>(Q);
}

// the plain variance (is there texture?), used beside the weighted one with bilateral weights
inline float plain_var(const float* x, int Q) {
  const float m = mean_of<false>(x, nullptr, Q);
  return sum8(Q, [&](int q) { return (x[q] - m) * (x[q] - m); }) / static_cast<float>(Q);
}

template <bool W>
inline void ref_patch(const float* a, const float* w, int Q, const Settings& s, RefPatch& r) {
  const float ma = mean_of<W>(a, w, Q);
  for (int q = 0; q < Q; ++q) r.da[q] = a[q] - ma;
  r.va = W ? sum8(Q, [&](int q) { return w[q] * (r.da[q] * r.da[q]); })
           : sum8(Q, [&](int q) { return r.da[q] * r.da[q]; }) / static_cast<float>(Q);
  r.flat = W ? !(plain_var(a, Q) > s.min_texture && r.va > s.min_weighted_var)
             : !(r.va > s.min_texture);
}

// 1 - NCC of the reference patch and a source's samples b [Q]; 1 where either patch is flat.
template <bool W>
inline float ncc_cost(const RefPatch& r, const float* b, const float* w, int Q, const Settings& s) {
  const float mb = mean_of<W>(b, w, Q);
  float vb, cr;
  if (W) {
    vb = sum8(Q, [&](int q) { return w[q] * ((b[q] - mb) * (b[q] - mb)); });
    cr = sum8(Q, [&](int q) { return w[q] * (r.da[q] * (b[q] - mb)); });
  } else {
    vb = sum8(Q, [&](int q) { return (b[q] - mb) * (b[q] - mb); }) / static_cast<float>(Q);
    cr = sum8(Q, [&](int q) { return r.da[q] * (b[q] - mb); }) / static_cast<float>(Q);
  }
  const float ncc = cr / std::max(std::sqrt(r.va * vb), 1e-12f);
  const bool textured = W ? plain_var(b, Q) > s.min_texture && vb > s.min_weighted_var
                          : vb > s.min_texture;
  return !r.flat && textured ? 1.0f - std::min(std::max(ncc, -1.0f), 1.0f) : 1.0f;
}

// The reference camera's frame in a source's: A = R_s^T R_ref, b = R_s^T (c_ref - c_s); and
// the parts of a plane's homography into the source that do not depend on the plane,
// G = K_s A Kinv and e = K_s b (hypothesis_cost)
struct Relative {
  float A[9], b[3], G[9], e[3];
};

// What every cost of one reference view needs: its cameras, images and settings. It holds the
// contiguous tensors its pointers read.
struct Scene {
  at::Tensor ref_grey, src_grey, ref_cam, src_cam;
  Camera ref;
  std::vector<Camera> srcs;
  std::vector<Relative> rel;
  Settings set;
  const float *rg, *sg;
  int h, w, sh, sw, Q;
  int64_t S;
  std::vector<int> du, dv;
  float sigma_s;
};

// ref_cam [4, 3, 3]: K, Kinv, R and (t, 0, 0); src_cam [S, 4, 3, 3] likewise; greys float32,
// the sources zero-padded by one pixel on every side (sample_padded)
Scene make_scene(const at::Tensor& ref_grey_, const at::Tensor& ref_cam_,
                 const at::Tensor& src_grey_, const at::Tensor& src_cam_, int64_t patch,
                 int64_t dilation, int64_t best_k, double min_texture, double sigma_color,
                 double min_weighted_var) {
  Scene sc;
  sc.ref_grey = ref_grey_.contiguous();
  sc.src_grey = src_grey_.contiguous();
  sc.ref_cam = ref_cam_.contiguous();
  sc.src_cam = src_cam_.contiguous();
  TORCH_CHECK(sc.ref_grey.scalar_type() == at::kFloat && sc.src_grey.scalar_type() == at::kFloat &&
                  sc.ref_cam.scalar_type() == at::kFloat && sc.src_cam.scalar_type() == at::kFloat,
              "patchmatch: float32 tensors only");
  TORCH_CHECK(sc.ref_grey.dim() == 2 && sc.src_grey.dim() == 3 && sc.ref_cam.numel() == 36 &&
                  sc.src_cam.size(0) == sc.src_grey.size(0) &&
                  sc.src_cam.numel() == 36 * sc.src_grey.size(0),
              "patchmatch: ref [H, W] and cameras [4, 3, 3], padded sources [S, H' + 2, W' + 2] and [S, 4, 3, 3]");
  sc.S = sc.src_grey.size(0);
  sc.Q = static_cast<int>(patch * patch);
  TORCH_CHECK(sc.Q <= kMaxQ && sc.S >= 1 && sc.S <= kMaxSources, "patchmatch: patch <= 11, 1-32 sources");
  sc.h = static_cast<int>(sc.ref_grey.size(0));
  sc.w = static_cast<int>(sc.ref_grey.size(1));
  sc.sh = static_cast<int>(sc.src_grey.size(1)) - 2;
  sc.sw = static_cast<int>(sc.src_grey.size(2)) - 2;
  TORCH_CHECK(sc.sh >= 1 && sc.sw >= 1, "patchmatch: padded sources [S, H' + 2, W' + 2]");
  sc.rg = sc.ref_grey.data_ptr<float>();
  sc.sg = sc.src_grey.data_ptr<float>();
  const float* rc = sc.ref_cam.data_ptr<float>();
  const float* cams = sc.src_cam.data_ptr<float>();
  sc.ref = Camera{rc, rc + 9, rc + 18, rc + 27};
  for (int64_t s = 0; s < sc.S; ++s) {
    const float* c = cams + 36 * s;
    sc.srcs.push_back({c, c + 9, c + 18, c + 27});
  }
  // per source: A = R_s^T R_ref and b = R_s^T (c_ref - c_s), the reference camera's frame in
  // the source's
  const Camera& ref = sc.ref;
  sc.rel.resize(sc.S);
  for (int64_t s = 0; s < sc.S; ++s) {
    const Camera& c = sc.srcs[s];
    for (int r = 0; r < 3; ++r) {
      for (int k = 0; k < 3; ++k)
        sc.rel[s].A[3 * r + k] = c.R[r] * ref.R[k] + c.R[3 + r] * ref.R[3 + k] + c.R[6 + r] * ref.R[6 + k];
      sc.rel[s].b[r] = c.R[r] * (ref.t[0] - c.t[0]) + c.R[3 + r] * (ref.t[1] - c.t[1]) +
                       c.R[6 + r] * (ref.t[2] - c.t[2]);
    }
    Relative& rl = sc.rel[s];
    float KA[9];
    for (int r = 0; r < 3; ++r) {
      for (int k = 0; k < 3; ++k)
        KA[3 * r + k] = c.K[3 * r] * rl.A[k] + c.K[3 * r + 1] * rl.A[3 + k] + c.K[3 * r + 2] * rl.A[6 + k];
      rl.e[r] = c.K[3 * r] * rl.b[0] + c.K[3 * r + 1] * rl.b[1] + c.K[3 * r + 2] * rl.b[2];
    }
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k)
        rl.G[3 * r + k] = KA[3 * r] * ref.Kinv[k] + KA[3 * r + 1] * ref.Kinv[3 + k] +
                          KA[3 * r + 2] * ref.Kinv[6 + k];
  }
  sc.set = Settings{static_cast<int>(best_k), static_cast<float>(min_texture),
                    static_cast<float>(sigma_color), static_cast<float>(min_weighted_var)};
  // patch offsets in the order of patch_offsets (dv outer, du inner)
  const int r = static_cast<int>(patch / 2 * dilation);
  for (int y = -r; y <= r; y += static_cast<int>(dilation))
    for (int x = -r; x <= r; x += static_cast<int>(dilation)) {
      sc.dv.push_back(y);
      sc.du.push_back(x);
    }
  sc.sigma_s = std::max(1.0f, static_cast<float>(r));
  return sc;
}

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
inline void load_pixel(const Scene& sc, int u, int v, PixelPatch& pp) {
  const int Q = sc.Q, h = sc.h, w = sc.w;
  const Settings& set = sc.set;
  pp.u = u;
  pp.v = v;
  ray(sc.ref, static_cast<float>(u), static_cast<float>(v), pp.q0);
  for (int q = 0; q < Q; ++q) {
    const int pu = std::min(std::max(u + sc.du[q], 0), w - 1);
    const int pv = std::min(std::max(v + sc.dv[q], 0), h - 1);
    pp.a[q] = sc.rg[pv * w + pu];
    pp.px[q] = static_cast<float>(pu) + 0.5f;
    pp.py[q] = static_cast<float>(pv) + 0.5f;
  }
  if (W) {  // bilateral weights from the reference patch
    const float centre = pp.a[Q / 2];
    const float sco = set.sigma_color, ss = sc.sigma_s;
    float sum = 0.0f;
    for (int q = 0; q < Q; ++q) {
      const float r2 = static_cast<float>(sc.du[q] * sc.du[q] + sc.dv[q] * sc.dv[q]);
      const float dc = pp.a[q] - centre;
      pp.wts[q] = std::exp(-(dc * dc) / (2.0f * sco * sco) - r2 / (2.0f * ss * ss));
      sum += pp.wts[q];
    }
    for (int q = 0; q < Q; ++q) pp.wts[q] /= sum;
  }
  ref_patch<W>(pp.a, pp.wts, Q, set, pp.rp);
}

// The cost of the plane hypothesis (z-depth d0 at pixel (u, v), camera-frame normal n), inlined
// into each clone of cost_range and grow_range.
template <bool W>
inline float hypothesis_cost(const Scene& sc, int u, int v, float d0, const float* n3,
                             PixelPatch& pp) {
  const Camera& ref = sc.ref;
  const Settings& set = sc.set;
  const int Q = sc.Q, sh = sc.sh, sw = sc.sw;
  const float nx = n3[0], ny = n3[1], nz = n3[2];
  if (!(std::isfinite(d0) && std::isfinite(nx) && std::isfinite(ny) && std::isfinite(nz)))
    return std::numeric_limits<float>::infinity();
  float b[kMaxQ], inv_den[kMaxQ], su[kMaxQ], sv[kMaxQ];
  float costs[kMaxSources];
  if (u != pp.u || v != pp.v) load_pixel<W>(sc, u, v, pp);
  const float *px = pp.px, *py = pp.py, *wts = pp.wts, *q0 = pp.q0;
  const RefPatch& rp = pp.rp;
  // the plane n . X = cpl (X in the reference camera); a pixel p's ray meets it at
  // X = t Kinv p, t = cpl / (m . p), m = Kinv^T n
  const float cpl = (nx * q0[0] + ny * q0[1] + nz * q0[2]) * d0;
  float m[3];
  for (int k = 0; k < 3; ++k)
    m[k] = n3[0] * ref.Kinv[k] + n3[1] * ref.Kinv[3 + k] + n3[2] * ref.Kinv[6 + k];
  int bad = 0;  // a sample's ray misses the plane, or meets it behind the camera
#pragma omp simd reduction(| : bad)
  for (int q = 0; q < Q; ++q) {
    const float den = m[0] * px[q] + m[1] * py[q] + m[2];
    const float t = cpl / den;
    inv_den[q] = 1.0f / den;
    bad |= !(std::fabs(den) >= 1e-6f && t > 0.0f && t <= std::numeric_limits<float>::max());
  }
  const bool finite = !bad;
  const int pitch = sw + 2;
  for (int64_t s = 0; s < sc.S; ++s) {
    const float* img = sc.sg + s * (sh + 2) * pitch;
    const Relative& rel = sc.rel[s];
    // the plane's homography into source s: H = K_s (cpl A + b n^T) Kinv = cpl G + e m^T;
    // H p = (n . Kinv p) x, x the point's source pixel times depth
    float H[9];
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) H[3 * r + k] = cpl * rel.G[3 * r + k] + rel.e[r] * m[k];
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
    if (rp.flat) {  // ncc_cost's answer for a flat reference patch, whatever the samples
      costs[s] = 1.0f;
      continue;
    }
    sample_lanes(img, pitch, su, sv, b, Q);
    costs[s] = ncc_cost<W>(rp, b, wts, Q, set);
  }
  // the mean of the best k, summed cheapest first (as the twin's sort)
  const int k = static_cast<int>(std::min<int64_t>(set.best_k, sc.S));
  float best[kMaxSources];
  int n = 0;
  for (int64_t s = 0; s < sc.S; ++s) {
    const float x = costs[s];
    if (n == k && !(x < best[k - 1])) continue;
    int j = n < k ? n++ : k - 1;
    for (; j > 0 && x < best[j - 1]; --j) best[j] = best[j - 1];
    best[j] = x;
  }
  float total = 0.0f;
  for (int j = 0; j < k; ++j) total += best[j];
  return total / static_cast<float>(k);
}

struct Batch {  // the hypotheses of a plane_cost call: uv [n, 2], depth [n], normal [n, 3]
  const int64_t* up;
  const float *dp, *np_;
  float* op;
};

// The costs of hypotheses [begin, end) (the AVX2 clone vectorises the per-sample loops).
template <bool W>
inline void cost_batch(const Scene& sc, const Batch& bt, int64_t begin, int64_t end) {
  PixelPatch pp;
  for (int64_t i = begin; i < end; ++i)
    bt.op[i] = hypothesis_cost<W>(sc, static_cast<int>(bt.up[2 * i]),
                                  static_cast<int>(bt.up[2 * i + 1]), bt.dp[i], bt.np_ + 3 * i, pp);
}

SURFBENCH_CLONES __attribute__((flatten)) void cost_range(const Scene& sc, const Batch& bt,
                                                          int64_t begin, int64_t end) {
  if (sc.set.sigma_color > 0.0f)
    cost_batch<true>(sc, bt, begin, end);
  else
    cost_batch<false>(sc, bt, begin, end);
}

at::Tensor plane_cost(const at::Tensor& ref_grey, const at::Tensor& ref_cam,
                      const at::Tensor& src_grey, const at::Tensor& src_cam,
                      const at::Tensor& uv_, const at::Tensor& depth_, const at::Tensor& normal_,
                      int64_t patch, int64_t dilation, int64_t best_k, double min_texture,
                      double sigma_color, double min_weighted_var) {
  const Scene sc = make_scene(ref_grey, ref_cam, src_grey, src_cam, patch, dilation, best_k,
                              min_texture, sigma_color, min_weighted_var);
  auto uv = uv_.to(at::kLong).contiguous();
  auto depth = depth_.contiguous();
  auto normal = normal_.contiguous();
  TORCH_CHECK(depth.scalar_type() == at::kFloat && normal.scalar_type() == at::kFloat,
              "patchmatch: float32 tensors only");
  const int64_t n = uv.size(0);
  auto out = at::empty({n}, depth.options());
  const Batch bt{uv.data_ptr<int64_t>(), depth.data_ptr<float>(), normal.data_ptr<float>(),
                 out.data_ptr<float>()};
  at::parallel_for(0, n, 64, [&](int64_t begin, int64_t end) { cost_range(sc, bt, begin, end); });
  return out;
}

// ---- one growth round of the light search (recon/prior/patchmatch.py's _grow, its twin) ----

constexpr int kMaxOffsets = 64;  // proposers per candidate
constexpr int kMaxRefine = 64;   // random perturbations per candidate
constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

// plane_depth: the z-depth where the ray q (z = 1) meets the plane through d0 q0 with normal n;
// nan where it is non-positive or grazing
inline float plane_depth(const float* q, float d0, const float* n, const float* q0) {
  const float num = (n[0] * q0[0] + n[1] * q0[1] + n[2] * q0[2]) * d0;
  const float den = n[0] * q[0] + n[1] * q[1] + n[2] * q[2];
  const float t = num / den;
  return (std::fabs(den) < 1e-6f || !(t > 0.0f)) ? kNan : t;
}

struct Growth {  // the state a round reads and the settings of _grow
  const int64_t* cand;      // [P, 2] candidate pixels (u, v)
  const bool* active;       // [H, W]
  const float *depth, *normal;  // [H, W], [H, W, 3]
  const int64_t* offs;      // [O, 2] proposer offsets
  int O;
  const float *rnd, *rndn;  // [P, R] uniform, [P, R, 3] normal draws (the twin's, in its order)
  int R;
  float accuracy, tilt_sigma, max_cost;
  int neighbour_px;
  float distinct_range, distinct_margin;
  bool* ok;
  float *best_d, *best_n, *best_c;
  int32_t* evaluated;  // [P] the hypotheses whose cost was evaluated (what the time follows)
};

// the twin's _facing(normal + sigma * noise, q0): normalised, turned to face the camera
inline void tilted(const float* n, const float* noise, float sigma, const float* q0, float* out) {
  float x[3];
  for (int k = 0; k < 3; ++k) x[k] = n[k] + noise[k] * sigma;
  const float norm = std::max(std::sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]), 1e-12f);
  for (int k = 0; k < 3; ++k) x[k] /= norm;
  const float s = (x[0] * q0[0] + x[1] * q0[1] + x[2] * q0[2]) > 0.0f ? -1.0f : 1.0f;
  for (int k = 0; k < 3; ++k) out[k] = s * x[k];
}

// MegaSurf's planarity test of a candidate that passed the cost threshold (the twin's _planar):
// the 4 pixels neighbour_px away, each choosing the cheapest among the candidate's winner and
// its 3 cheapest proposed planes, land within accuracy (mean absolute depth difference) of the
// winner's plane.
template <bool W>
bool planar(const Scene& sc, const Growth& g, int u, int v, const float* q0, const float* c,
            const float* d_hyp, const float* n_prop, float bd, const float* bn, PixelPatch& pp,
            int& evaluated) {
  // the 3 cheapest proposals, cheapest first (ties: the lower index, as a stable sort)
  int idx[3];
  const int top = std::min(3, g.O);
  bool taken[kMaxOffsets] = {};
  for (int j = 0; j < top; ++j) {
    int arg = -1;
    for (int o = 0; o < g.O; ++o)
      if (!taken[o] && (arg < 0 || c[o] < c[arg])) arg = o;
    idx[j] = arg;
    taken[arg] = true;
  }
  const int nh = 1 + top;
  float pd[4], pn[4][3];
  bool pok[4];
  pd[0] = bd;
  std::copy(bn, bn + 3, pn[0]);
  pok[0] = true;
  for (int j = 0; j < top; ++j) {
    pd[1 + j] = d_hyp[idx[j]];
    std::copy(n_prop + 3 * idx[j], n_prop + 3 * idx[j] + 3, pn[1 + j]);
    pok[1 + j] = std::isfinite(c[idx[j]]);
  }
  static const int kNbr[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
  float sum = 0.0f;
  int counted = 0;
  for (const auto& nb : kNbr) {
    const int nu = u + nb[0] * g.neighbour_px, nv = v + nb[1] * g.neighbour_px;
    if (nu < 0 || nu >= sc.w || nv < 0 || nv >= sc.h) continue;
    float qn[3];
    ray(sc.ref, static_cast<float>(nu), static_cast<float>(nv), qn);
    float dn[4], best = kInf;
    int choice = 0;
    for (int j = 0; j < nh; ++j) {
      dn[j] = plane_depth(qn, pd[j], pn[j], q0);
      float cn = kInf;
      if (pok[j] && std::isfinite(dn[j])) {
        cn = hypothesis_cost<W>(sc, nu, nv, dn[j], pn[j], pp);
        ++evaluated;
      }
      if (cn < best) {
        best = cn;
        choice = j;
      }
    }
    if (!std::isfinite(best)) continue;
    sum += std::fabs(dn[choice] - dn[0]);
    ++counted;
  }
  return counted > 0 && sum / static_cast<float>(counted) < g.accuracy;
}

template <bool W>
void grow_candidate(const Scene& sc, const Growth& g, int64_t i, PixelPatch& pp) {
  const int u = static_cast<int>(g.cand[2 * i]), v = static_cast<int>(g.cand[2 * i + 1]);
  const int h = sc.h, w = sc.w;
  float q0[3];
  ray(sc.ref, static_cast<float>(u), static_cast<float>(v), q0);
  // the proposers' planes, extrapolated to the candidate's ray
  float c[kMaxOffsets], d_hyp[kMaxOffsets], n_prop[3 * kMaxOffsets];
  int best_i = 0, evaluated = 0;
  for (int o = 0; o < g.O; ++o) {
    const int pu = u + static_cast<int>(g.offs[2 * o]), pv = v + static_cast<int>(g.offs[2 * o + 1]);
    const bool inside = pu >= 0 && pu < w && pv >= 0 && pv < h;
    const int cu = std::min(std::max(pu, 0), w - 1), cv = std::min(std::max(pv, 0), h - 1);
    const int64_t at = static_cast<int64_t>(cv) * w + cu;
    std::copy(g.normal + 3 * at, g.normal + 3 * at + 3, n_prop + 3 * o);
    float qp[3];
    ray(sc.ref, static_cast<float>(pu), static_cast<float>(pv), qp);
    d_hyp[o] = plane_depth(q0, g.depth[at], n_prop + 3 * o, qp);
    c[o] = kInf;
    if (inside && g.active[at]) {
      c[o] = hypothesis_cost<W>(sc, u, v, d_hyp[o], n_prop + 3 * o, pp);
      ++evaluated;
    }
    if (c[o] < c[best_i]) best_i = o;
  }
  float bc = c[best_i], bd = d_hyp[best_i], bn[3];
  std::copy(n_prop + 3 * best_i, n_prop + 3 * best_i + 3, bn);
  // random refinement of the winner: depth within +-accuracy, tilted normals
  if (g.R > 0) {
    float rc_best = kInf, rd = kNan, rn[3] = {kNan, kNan, kNan};
    bool first = true;
    for (int j = 0; j < g.R; ++j) {
      const float dd = bd + (g.rnd[i * g.R + j] * 2.0f - 1.0f) * g.accuracy;
      float nn[3];
      tilted(bn, g.rndn + 3 * (i * g.R + j), g.tilt_sigma, q0, nn);
      const float cc = hypothesis_cost<W>(sc, u, v, dd, nn, pp);
      ++evaluated;
      if (first || cc < rc_best) {
        rc_best = cc;
        rd = dd;
        std::copy(nn, nn + 3, rn);
        first = false;
      }
    }
    if (rc_best < bc) {
      bc = rc_best;
      bd = rd;
      std::copy(rn, rn + 3, bn);
    }
  }
  bool ok = std::isfinite(bc) && bc < g.max_cost;
  ok = ok && planar<W>(sc, g, u, v, q0, c, d_hyp, n_prop, bd, bn, pp, evaluated);
  if (ok && g.distinct_range > 0.0f) {  // the depth-uniqueness test (MVSConfig.distinct_range)
    const float step = g.distinct_range * g.accuracy;
    const float lo = hypothesis_cost<W>(sc, u, v, bd - step, bn, pp);
    const float hi = hypothesis_cost<W>(sc, u, v, bd + step, bn, pp);
    ok = std::min(lo, hi) - bc >= g.distinct_margin;
    evaluated += 2;
  }
  g.evaluated[i] = evaluated;
  g.ok[i] = ok;
  g.best_d[i] = bd;
  std::copy(bn, bn + 3, g.best_n + 3 * i);
  g.best_c[i] = bc;
}

SURFBENCH_CLONES __attribute__((flatten)) void grow_range(const Scene& sc, const Growth& g,
                                                          int64_t begin, int64_t end) {
  PixelPatch pp;
  for (int64_t i = begin; i < end; ++i) {
    if (sc.set.sigma_color > 0.0f)
      grow_candidate<true>(sc, g, i, pp);
    else
      grow_candidate<false>(sc, g, i, pp);
  }
}

std::vector<at::Tensor> grow_round(
    const at::Tensor& ref_grey, const at::Tensor& ref_cam, const at::Tensor& src_grey,
    const at::Tensor& src_cam, const at::Tensor& cand_, const at::Tensor& active_,
    const at::Tensor& depth_, const at::Tensor& normal_, const at::Tensor& offsets_,
    const at::Tensor& rnd_, const at::Tensor& rndn_, double accuracy, double tilt_sigma,
    double max_cost, int64_t neighbour_px, double distinct_range, double distinct_margin,
    int64_t patch, int64_t dilation, int64_t best_k, double min_texture, double sigma_color,
    double min_weighted_var) {
  const Scene sc = make_scene(ref_grey, ref_cam, src_grey, src_cam, patch, dilation, best_k,
                              min_texture, sigma_color, min_weighted_var);
  auto cand = cand_.to(at::kLong).contiguous();
  auto active = active_.to(at::kBool).contiguous();
  auto depth = depth_.contiguous();
  auto normal = normal_.contiguous();
  auto offsets = offsets_.to(at::kLong).contiguous();
  auto rnd = rnd_.contiguous();
  auto rndn = rndn_.contiguous();
  const int64_t P = cand.size(0);
  TORCH_CHECK(depth.scalar_type() == at::kFloat && normal.scalar_type() == at::kFloat &&
                  rnd.scalar_type() == at::kFloat && rndn.scalar_type() == at::kFloat,
              "patchmatch: float32 tensors only");
  TORCH_CHECK(active.dim() == 2 && active.size(0) == sc.h && active.size(1) == sc.w &&
                  depth.numel() == sc.h * sc.w && normal.numel() == 3 * sc.h * sc.w,
              "patchmatch: active, depth [H, W] and normal [H, W, 3] of the reference view");
  TORCH_CHECK(offsets.size(0) >= 1 && offsets.size(0) <= kMaxOffsets, "patchmatch: 1-64 proposer offsets");
  TORCH_CHECK(rnd.dim() == 2 && rnd.size(0) == P && rnd.size(1) <= kMaxRefine &&
                  rndn.numel() == 3 * rnd.numel(),
              "patchmatch: draws [P, R] and [P, R, 3], R <= 64");
  auto ok = at::zeros({P}, cand.options().dtype(at::kBool));
  auto best_d = at::empty({P}, depth.options());
  auto best_n = at::empty({P, 3}, depth.options());
  auto best_c = at::empty({P}, depth.options());
  auto evaluated = at::empty({P}, cand.options().dtype(at::kInt));
  const Growth g{cand.data_ptr<int64_t>(), active.data_ptr<bool>(), depth.data_ptr<float>(),
                 normal.data_ptr<float>(), offsets.data_ptr<int64_t>(),
                 static_cast<int>(offsets.size(0)), rnd.data_ptr<float>(), rndn.data_ptr<float>(),
                 static_cast<int>(rnd.size(1)), static_cast<float>(accuracy),
                 static_cast<float>(tilt_sigma), static_cast<float>(max_cost),
                 static_cast<int>(neighbour_px), static_cast<float>(distinct_range),
                 static_cast<float>(distinct_margin), ok.data_ptr<bool>(), best_d.data_ptr<float>(),
                 best_n.data_ptr<float>(), best_c.data_ptr<float>(), evaluated.data_ptr<int32_t>()};
  // a candidate is one thread's work, start to end: the round's result does not depend on the
  // thread count
  at::parallel_for(0, P, 8, [&](int64_t begin, int64_t end) { grow_range(sc, g, begin, end); });
  return {ok, best_d, best_n, best_c, evaluated};
}


// ---- one refinement sweep of the light search (recon/prior/patchmatch.py's _sweep, its twin) --

struct Sweep {  // the state a sweep reads, its draws and its outputs
  const int64_t* pix;           // [P, 2] the active pixels (u, v), in the twin's order
  const bool* active;           // [H, W]
  const float *depth, *normal;  // [H, W], [H, W, 3]
  const float* cost;            // [H, W]
  const float *rnd, *rndn;      // [P, R] uniform, [P, R, 3] normal draws (the twin's order)
  int R;
  float step, tilt_sigma;
  bool* better;                 // [P] outputs: whether the pixel's plane changed, and the plane
  float *out_d, *out_n, *out_c;
  int32_t* evaluated;           // [P] the hypotheses whose cost was evaluated
};

// Each active pixel tries the planes of its 8 active neighbours (1 px), extrapolated to its ray,
// and R perturbations of its own (depth within +-step, tilts of tilt_sigma); it keeps the
// cheapest where it costs less than its current plane (first of equals, as the twin's min).
template <bool W>
void sweep_pixel(const Scene& sc, const Sweep& g, int64_t i, PixelPatch& pp) {
  static const int kDirs[8][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1},
                                  {1, 1}, {1, -1}, {-1, 1}, {-1, -1}};
  const int u = static_cast<int>(g.pix[2 * i]), v = static_cast<int>(g.pix[2 * i + 1]);
  const int h = sc.h, w = sc.w;
  const int64_t at = static_cast<int64_t>(v) * w + u;
  float q0[3];
  ray(sc.ref, static_cast<float>(u), static_cast<float>(v), q0);
  float best_c = kInf, best_d = kNan, best_n[3] = {kNan, kNan, kNan};
  bool first = true;
  int evaluated = 0;
  auto consider = [&](float d, const float* n, bool ok) {
    const bool use = ok && std::isfinite(d);
    evaluated += use;
    const float c = use ? hypothesis_cost<W>(sc, u, v, d, n, pp) : kInf;
    if (first || c < best_c) {
      best_c = c;
      best_d = d;
      std::copy(n, n + 3, best_n);
      first = false;
    }
  };
  for (const auto& dir : kDirs) {
    const int nu = u + dir[0], nv = v + dir[1];
    const bool inside = nu >= 0 && nu < w && nv >= 0 && nv < h;
    const int cu = std::min(std::max(nu, 0), w - 1), cv = std::min(std::max(nv, 0), h - 1);
    const int64_t nat = static_cast<int64_t>(cv) * w + cu;
    float qn[3];
    ray(sc.ref, static_cast<float>(nu), static_cast<float>(nv), qn);
    const float* n_nb = g.normal + 3 * nat;
    consider(plane_depth(q0, g.depth[nat], n_nb, qn), n_nb, inside && g.active[nat]);
  }
  const float d_own = g.depth[at];
  const float* n_own = g.normal + 3 * at;
  for (int j = 0; j < g.R; ++j) {
    const float d = d_own + (g.rnd[i * g.R + j] * 2.0f - 1.0f) * g.step;
    float n[3];
    tilted(n_own, g.rndn + 3 * (i * g.R + j), g.tilt_sigma, q0, n);
    consider(d, n, true);
  }
  const bool b = best_c < g.cost[at];
  g.evaluated[i] = evaluated;
  g.better[i] = b;
  g.out_d[i] = b ? best_d : d_own;
  g.out_c[i] = b ? best_c : g.cost[at];
  for (int k = 0; k < 3; ++k) g.out_n[3 * i + k] = b ? best_n[k] : n_own[k];
}

SURFBENCH_CLONES __attribute__((flatten)) void sweep_range(const Scene& sc, const Sweep& g,
                                                           int64_t begin, int64_t end) {
  PixelPatch pp;
  for (int64_t i = begin; i < end; ++i) {
    if (sc.set.sigma_color > 0.0f)
      sweep_pixel<true>(sc, g, i, pp);
    else
      sweep_pixel<false>(sc, g, i, pp);
  }
}

std::vector<at::Tensor> sweep_round(
    const at::Tensor& ref_grey, const at::Tensor& ref_cam, const at::Tensor& src_grey,
    const at::Tensor& src_cam, const at::Tensor& pix_, const at::Tensor& active_,
    const at::Tensor& depth_, const at::Tensor& normal_, const at::Tensor& cost_,
    const at::Tensor& rnd_, const at::Tensor& rndn_, double step, double tilt_sigma,
    int64_t patch, int64_t dilation, int64_t best_k, double min_texture, double sigma_color,
    double min_weighted_var) {
  const Scene sc = make_scene(ref_grey, ref_cam, src_grey, src_cam, patch, dilation, best_k,
                              min_texture, sigma_color, min_weighted_var);
  auto pix = pix_.to(at::kLong).contiguous();
  auto active = active_.to(at::kBool).contiguous();
  auto depth = depth_.contiguous();
  auto normal = normal_.contiguous();
  auto cost = cost_.contiguous();
  auto rnd = rnd_.contiguous();
  auto rndn = rndn_.contiguous();
  const int64_t P = pix.size(0);
  TORCH_CHECK(depth.scalar_type() == at::kFloat && normal.scalar_type() == at::kFloat &&
                  cost.scalar_type() == at::kFloat && rnd.scalar_type() == at::kFloat &&
                  rndn.scalar_type() == at::kFloat,
              "patchmatch: float32 tensors only");
  TORCH_CHECK(active.dim() == 2 && active.size(0) == sc.h && active.size(1) == sc.w &&
                  depth.numel() == sc.h * sc.w && cost.numel() == sc.h * sc.w &&
                  normal.numel() == 3 * sc.h * sc.w,
              "patchmatch: active, depth, cost [H, W] and normal [H, W, 3] of the reference view");
  TORCH_CHECK(rnd.dim() == 2 && rnd.size(0) == P && rnd.size(1) <= kMaxRefine &&
                  rndn.numel() == 3 * rnd.numel(),
              "patchmatch: draws [P, R] and [P, R, 3], R <= 64");
  auto better = at::zeros({P}, pix.options().dtype(at::kBool));
  auto out_d = at::empty({P}, depth.options());
  auto out_n = at::empty({P, 3}, depth.options());
  auto out_c = at::empty({P}, depth.options());
  auto evaluated = at::empty({P}, pix.options().dtype(at::kInt));
  const Sweep g{pix.data_ptr<int64_t>(), active.data_ptr<bool>(), depth.data_ptr<float>(),
                normal.data_ptr<float>(), cost.data_ptr<float>(), rnd.data_ptr<float>(),
                rndn.data_ptr<float>(), static_cast<int>(rnd.size(1)), static_cast<float>(step),
                static_cast<float>(tilt_sigma), better.data_ptr<bool>(), out_d.data_ptr<float>(),
                out_n.data_ptr<float>(), out_c.data_ptr<float>(), evaluated.data_ptr<int32_t>()};
  at::parallel_for(0, P, 16, [&](int64_t begin, int64_t end) { sweep_range(sc, g, begin, end); });
  return {better, out_d, out_n, out_c, evaluated};
}

}  // namespace

TORCH_LIBRARY(surfbench_patchmatch, m) {
  m.def("plane_cost", &plane_cost);
  m.def("grow_round", &grow_round);
  m.def("sweep_round", &sweep_round);
}
