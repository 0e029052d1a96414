// Analytic CSG scenes on the CPU: the signed distance of a scene's shape tree, and sphere tracing
// against it, a ray at a time.
//
// The torch twin is synthetic/sdf.py and synthetic/shapes.py (every formula below is theirs, in
// the same order of operations) and synthetic/trace.py's sphere_trace. A scene's tree arrives as
// a program (synthetic/csg_program.py): pairs (opcode, offset into `consts`) in postfix order, so
// that evaluating a point is a loop over the pairs with a stack of values and a stack of local
// frames, W = 8 points at once (one vector lane each). Why it exists: a sphere-traced ray evaluates
// the SDF 30 times on average, and in torch every evaluation is about 120 small ops over the batch;
// here 8 rays stay in registers from their first step to their last, and a lane whose ray is done
// takes the next ray (docs/scenes.md, "The compiled tracer").

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/library.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "softplus_math.h"  // SURFBENCH_CLONES

namespace {

enum Op : int32_t {
  kPush = 0,  // enter a node's frame: q = ((p - t) R) / s  (consts: t[3], R[9], s, flags)
  kPop = 1,   // leave it: value *= s                        (consts: s)
  kSphere = 10,
  kBox = 11,         // half size [3]
  kRoundedBox = 12,  // inner half size [3] (b - r), r
  kTorus = 13,       // major, minor
  kCapsule = 14,     // a [3], b [3], r
  kCylinder = 15,    // r, half height
  kCone = 16,        // r bottom, r top, half height, r2 - r1, 2 h, (r2 - r1)^2 + (2 h)^2
  kPlane = 17,       // normal [3] (normalised here, as torch does in the points' dtype), offset
  kMin = 20,
  kMax = 21,
  kSub = 22,     // max(a, -b)
  kSmooth = 23,  // k
};

constexpr int kMaxDepth = 64;
constexpr int W = 8;  // lanes: points (or rays) evaluated together, one vector register each

// One value per lane. Every operation below is a loop over the W lanes that the compiler turns
// into vector instructions (sqrt and division included: -fno-math-errno), in the x86-64-v3 clone
// AVX2, in the baseline SSE2: the same operations, so the same bits, in every lane and clone.
template <typename T>
struct V {
  T v[W];
};

#define LANES _Pragma("omp simd") for (int l = 0; l < W; ++l)
// inlined into each clone of evaluate, they take its target (a call from the AVX2 clone to an
// out-of-line baseline copy would run every lane one at a time)
#define INLINE __attribute__((always_inline)) inline

template <typename T>
INLINE V<T> len2(const V<T>& x, const V<T>& y) {
  V<T> r;
  LANES r.v[l] = std::sqrt(std::max(x.v[l] * x.v[l] + y.v[l] * y.v[l], static_cast<T>(1e-24)));
  return r;
}

template <typename T>
INLINE V<T> len3(const V<T>& x, const V<T>& y, const V<T>& z) {
  V<T> r;
  LANES r.v[l] = std::sqrt(
      std::max(x.v[l] * x.v[l] + y.v[l] * y.v[l] + z.v[l] * z.v[l], static_cast<T>(1e-24)));
  return r;
}

template <typename T>
INLINE V<T> box(const V<T>* p, const T* b) {
  V<T> qx, qy, qz, r;
  LANES {
    qx.v[l] = std::fabs(p[0].v[l]) - b[0];
    qy.v[l] = std::fabs(p[1].v[l]) - b[1];
    qz.v[l] = std::fabs(p[2].v[l]) - b[2];
  }
  V<T> cx, cy, cz;
  LANES {
    cx.v[l] = std::max(qx.v[l], T(0));
    cy.v[l] = std::max(qy.v[l], T(0));
    cz.v[l] = std::max(qz.v[l], T(0));
  }
  const V<T> outside = len3(cx, cy, cz);
  LANES r.v[l] = outside.v[l] + std::min(std::max(std::max(qx.v[l], qy.v[l]), qz.v[l]), T(0));
  return r;
}

// k: r1, r2, h, then k2x = r2 - r1, k2y = 2 h and |k2|^2, which the twin computes in float64
template <typename T>
INLINE V<T> cone(const V<T>* p, const T* k) {
  const T r1 = k[0], r2 = k[1], h = k[2], k1x = r2, k1y = h, k2x = k[3], k2y = k[4];
  const V<T> qx = len2(p[0], p[1]);
  V<T> r;
  LANES {
    const T qy = p[2].v[l];
    const T r_cap = qy < T(0) ? r1 : r2;
    const T ca_x = qx.v[l] - std::min(qx.v[l], r_cap);
    const T ca_y = std::fabs(qy) - h;
    T t = ((k1x - qx.v[l]) * k2x + (k1y - qy) * k2y) / k[5];
    t = std::min(std::max(t, T(0)), T(1));
    const T cb_x = qx.v[l] - k1x + k2x * t, cb_y = qy - k1y + k2y * t;
    const T d2 = std::min(ca_x * ca_x + ca_y * ca_y, cb_x * cb_x + cb_y * cb_y);
    const T dist = std::sqrt(std::max(d2, static_cast<T>(1e-24)));
    r.v[l] = (cb_x < T(0) && ca_y < T(0)) ? -dist : dist;
  }
  return r;
}

// The program with its constants in T.
template <typename T>
struct Program {
  const int32_t* code;  // [n, 2]: opcode, offset
  int64_t n;
  std::vector<T> c;
};

template <typename T>
SURFBENCH_CLONES void evaluate(const Program<T>& prog, const V<T>* point, V<T>& result) {
  V<T> frames[kMaxDepth][3];
  V<T> values[kMaxDepth];
  int fd = 0, vd = 0;
  frames[0][0] = point[0];
  frames[0][1] = point[1];
  frames[0][2] = point[2];
  for (int64_t i = 0; i < prog.n; ++i) {
    const int32_t op = prog.code[2 * i];
    const T* k = prog.c.data() + prog.code[2 * i + 1];
    const V<T>* p = frames[fd];
    V<T>& top = values[vd];  // where a leaf writes
    switch (op) {
      case kPush: {
        const bool has_t = k[13] != T(0), has_r = k[14] != T(0), has_s = k[12] != T(1);
        V<T> q[3] = {p[0], p[1], p[2]};
        if (has_t) {
          for (int d = 0; d < 3; ++d) LANES q[d].v[l] -= k[d];
        }
        V<T>* out = frames[fd + 1];
        if (has_r) {  // row vector times R: out_j = sum_i q_i R_ij
          for (int j = 0; j < 3; ++j)
            LANES out[j].v[l] = q[0].v[l] * k[3 + j] + q[1].v[l] * k[6 + j] + q[2].v[l] * k[9 + j];
        } else {
          for (int d = 0; d < 3; ++d) out[d] = q[d];
        }
        if (has_s) {
          for (int d = 0; d < 3; ++d) LANES out[d].v[l] /= k[12];
        }
        ++fd;
        break;
      }
      case kPop:
        --fd;
        if (k[0] != T(1)) LANES values[vd - 1].v[l] = k[0] * values[vd - 1].v[l];
        break;
      case kSphere: {
        const V<T> n = len3(p[0], p[1], p[2]);
        LANES top.v[l] = n.v[l] - k[0];
        ++vd;
        break;
      }
      case kBox:
        top = box(p, k);
        ++vd;
        break;
      case kRoundedBox: {
        const V<T> b = box(p, k);
        LANES top.v[l] = b.v[l] - k[3];
        ++vd;
        break;
      }
      case kTorus: {
        V<T> q = len2(p[0], p[1]);
        LANES q.v[l] -= k[0];
        const V<T> n = len2(q, p[2]);
        LANES top.v[l] = n.v[l] - k[1];
        ++vd;
        break;
      }
      case kCapsule: {
        const T ba[3] = {k[3] - k[0], k[4] - k[1], k[5] - k[2]};
        const T bb = ba[0] * ba[0] + ba[1] * ba[1] + ba[2] * ba[2];
        V<T> ex, ey, ez;
        LANES {
          const T pa0 = p[0].v[l] - k[0], pa1 = p[1].v[l] - k[1], pa2 = p[2].v[l] - k[2];
          T h = (pa0 * ba[0] + pa1 * ba[1] + pa2 * ba[2]) / bb;
          h = std::min(std::max(h, T(0)), T(1));
          ex.v[l] = pa0 - h * ba[0];
          ey.v[l] = pa1 - h * ba[1];
          ez.v[l] = pa2 - h * ba[2];
        }
        const V<T> n = len3(ex, ey, ez);
        LANES top.v[l] = n.v[l] - k[6];
        ++vd;
        break;
      }
      case kCylinder: {
        V<T> d0 = len2(p[0], p[1]), d1, c0, c1;
        LANES {
          d0.v[l] -= k[0];
          d1.v[l] = std::fabs(p[2].v[l]) - k[1];
          c0.v[l] = std::max(d0.v[l], T(0));
          c1.v[l] = std::max(d1.v[l], T(0));
        }
        const V<T> outside = len2(c0, c1);
        LANES top.v[l] = outside.v[l] + std::min(std::max(d0.v[l], d1.v[l]), T(0));
        ++vd;
        break;
      }
      case kCone:
        top = cone(p, k);
        ++vd;
        break;
      case kPlane: {
        const T norm = std::sqrt(k[0] * k[0] + k[1] * k[1] + k[2] * k[2]);
        const T nx = k[0] / norm, ny = k[1] / norm, nz = k[2] / norm;
        LANES top.v[l] = (p[0].v[l] * nx + p[1].v[l] * ny + p[2].v[l] * nz) - k[3];
        ++vd;
        break;
      }
      case kMin:
        --vd;
        LANES values[vd - 1].v[l] = std::min(values[vd - 1].v[l], values[vd].v[l]);
        break;
      case kMax:
        --vd;
        LANES values[vd - 1].v[l] = std::max(values[vd - 1].v[l], values[vd].v[l]);
        break;
      case kSub:
        --vd;
        LANES values[vd - 1].v[l] = std::max(values[vd - 1].v[l], -values[vd].v[l]);
        break;
      case kSmooth: {
        --vd;
        const T kk = k[0];
        LANES {
          const T a = values[vd - 1].v[l], b = values[vd].v[l];
          T h = T(0.5) + T(0.5) * (b - a) / kk;
          h = std::min(std::max(h, T(0)), T(1));
          values[vd - 1].v[l] = b * (T(1) - h) + a * h - kk * h * (T(1) - h);
        }
        break;
      }
      default:
        break;  // checked in make_program
    }
  }
  result = values[0];
}

template <typename T>
Program<T> make_program(const at::Tensor& code, const at::Tensor& consts) {
  TORCH_CHECK(code.scalar_type() == at::kInt && code.dim() == 2 && code.size(1) == 2 &&
                  code.is_contiguous(),
              "csg: code must be contiguous int32 [n, 2]");
  auto c64 = consts.to(at::kDouble).contiguous();
  Program<T> prog{code.data_ptr<int32_t>(), code.size(0), {}};
  const double* cp = c64.data_ptr<double>();
  prog.c.assign(cp, cp + c64.numel());
  // the stacks' depth, checked once (synthetic/csg_program.py builds valid programs)
  int fd = 0, vd = 0, max_fd = 0, max_vd = 0;
  for (int64_t i = 0; i < prog.n; ++i) {
    const int32_t op = prog.code[2 * i];
    TORCH_CHECK(prog.code[2 * i + 1] >= 0 && prog.code[2 * i + 1] <= c64.numel(),
                "csg: constant offset out of range");
    if (op == kPush) ++fd;
    else if (op == kPop) --fd;
    else if (op >= kSphere && op <= kPlane) ++vd;
    else if (op >= kMin && op <= kSmooth) --vd;
    else TORCH_CHECK(false, "csg: unknown opcode ", op);
    TORCH_CHECK(fd >= 0 && vd >= (op >= kMin ? 1 : 0), "csg: malformed program");
    max_fd = std::max(max_fd, fd);
    max_vd = std::max(max_vd, vd);
  }
  TORCH_CHECK(fd == 0 && vd == 1, "csg: the program must leave one value and no frame");
  TORCH_CHECK(max_fd < kMaxDepth && max_vd < kMaxDepth, "csg: the shape tree is too deep");
  return prog;
}

// f(points) [N] for points [N, 3].
at::Tensor csg_sdf(const at::Tensor& points_, const at::Tensor& code, const at::Tensor& consts) {
  TORCH_CHECK(points_.dim() == 2 && points_.size(1) == 3 && points_.device().is_cpu(),
              "csg: points must be CPU [N, 3]");
  auto points = points_.contiguous();
  const int64_t n = points.size(0);
  auto out = at::empty({n}, points.options());
  AT_DISPATCH_FLOATING_TYPES(points.scalar_type(), "csg_sdf", [&] {
    const auto prog = make_program<scalar_t>(code, consts);
    const scalar_t* p = points.data_ptr<scalar_t>();
    scalar_t* o = out.data_ptr<scalar_t>();
    const int64_t packets = (n + W - 1) / W;
    at::parallel_for(0, packets, 128, [&](int64_t b, int64_t e) {
      V<scalar_t> pt[3], f;
      for (int64_t k = b; k < e; ++k) {
        const int64_t i0 = k * W;
        LANES {  // a short last packet repeats its last point
          const int64_t i = std::min(i0 + l, n - 1);
          for (int d = 0; d < 3; ++d) pt[d].v[l] = p[3 * i + d];
        }
        evaluate(prog, pt, f);
        for (int l = 0; l < W && i0 + l < n; ++l) o[i0 + l] = f.v[l];
      }
    });
  });
  return out;
}

// Sphere tracing as synthetic.trace.sphere_trace, for the rays [begin, end) of a source: from
// t0, hit where f < eps, step by step_scale * f, miss past t_far or after max_steps. The rays go
// through W lanes, and a lane whose ray is done takes the next one. `src.ray(i, o, d, t0, tf)`
// sets ray i up (false: no ray to trace, e.g. it misses the box); `src.done(i, traced, hit, t,
// steps)` takes the result.
template <typename T, typename Source>
void trace_lanes(const Program<T>& prog, int64_t begin, int64_t end, T eps, int64_t max_steps,
                 T step_scale, Source& src) {
  int64_t ray[W];
  T org[W][3], dir[W][3], ti[W], tf[W];
  int32_t steps[W];
  int64_t next = begin;
  auto take = [&](int l) {  // the next ray to trace into lane l (-1: none left)
    ray[l] = -1;
    while (next < end) {
      const int64_t i = next++;
      if (src.ray(i, org[l], dir[l], ti[l], tf[l])) {
        ray[l] = i;
        steps[l] = 0;
        return;
      }
      src.done(i, false, false, T(0), 0);
    }
  };
  for (int l = 0; l < W; ++l) take(l);
  V<T> pt[3], f;
  while (true) {
    bool any = false;
    for (int l = 0; l < W; ++l) {  // an idle lane evaluates its last point again
      any |= ray[l] >= 0;
      for (int d = 0; d < 3; ++d) pt[d].v[l] = org[l][d] + ti[l] * dir[l][d];
    }
    if (!any) break;
    evaluate(prog, pt, f);
    for (int l = 0; l < W; ++l) {
      if (ray[l] < 0) continue;
      ++steps[l];
      bool done = false, hit = false;
      if (f.v[l] < eps) {
        done = hit = true;
      } else {
        ti[l] = ti[l] + step_scale * f.v[l];
        done = !(ti[l] <= tf[l]) || steps[l] >= max_steps;
      }
      if (done) {
        src.done(ray[l], true, hit, ti[l], steps[l]);
        take(l);
      }
    }
  }
}

// The rays of csg_trace: given origins, directions and [t_near, t_far].
template <typename T>
struct GivenRays {
  const T *o, *d, *tn, *tf;
  T* t;
  bool* hit;
  int32_t* evals;
  bool ray(int64_t i, T* org, T* dir, T& t0, T& t_far) const {
    for (int k = 0; k < 3; ++k) {
      org[k] = o[3 * i + k];
      dir[k] = d[3 * i + k];
    }
    t0 = tn[i];
    t_far = tf[i];
    return tn[i] < tf[i];  // else outside the box: a miss without a step
  }
  void done(int64_t i, bool, bool h, T ti, int32_t steps) const {
    t[i] = h ? ti : std::max(tf[i], T(0));
    hit[i] = h;
    evals[i] = steps;
  }
};

// Returns (t [N], hit [N] bool, evaluations of each ray [N] int32); t = max(t_far, 0) on a miss.
std::tuple<at::Tensor, at::Tensor, at::Tensor> csg_trace(
    const at::Tensor& origins_, const at::Tensor& dirs_, const at::Tensor& t_near_,
    const at::Tensor& t_far_, const at::Tensor& code, const at::Tensor& consts, double eps,
    int64_t max_steps, double step_scale) {
  auto origins = origins_.contiguous();
  auto dirs = dirs_.contiguous();
  auto t_near = t_near_.contiguous();
  auto t_far = t_far_.contiguous();
  const int64_t n = origins.size(0);
  TORCH_CHECK(origins.dim() == 2 && origins.size(1) == 3 && dirs.sizes() == origins.sizes() &&
                  t_near.numel() == n && t_far.numel() == n && origins.device().is_cpu() &&
                  dirs.scalar_type() == origins.scalar_type() &&
                  t_near.scalar_type() == origins.scalar_type() &&
                  t_far.scalar_type() == origins.scalar_type(),
              "csg: rays must be CPU origins, dirs [N, 3] and t_near, t_far [N] of one dtype");
  auto t = at::empty({n}, origins.options());
  auto hit = at::zeros({n}, origins.options().dtype(at::kBool));
  auto evals = at::zeros({n}, origins.options().dtype(at::kInt));
  AT_DISPATCH_FLOATING_TYPES(origins.scalar_type(), "csg_trace", [&] {
    const auto prog = make_program<scalar_t>(code, consts);
    GivenRays<scalar_t> src{origins.data_ptr<scalar_t>(), dirs.data_ptr<scalar_t>(),
                            t_near.data_ptr<scalar_t>(), t_far.data_ptr<scalar_t>(),
                            t.data_ptr<scalar_t>(), hit.data_ptr<bool>(), evals.data_ptr<int32_t>()};
    at::parallel_for(0, n, 256, [&](int64_t b, int64_t e) {
      trace_lanes(prog, b, e, static_cast<scalar_t>(eps), max_steps,
                  static_cast<scalar_t>(step_scale), src);
    });
  });
  return {t, hit, evals};
}

// The rays of csg_seen: from each GT point towards one camera (synthetic/visibility.py's
// point_camera_counts and _unoccluded, the same arithmetic: projection in float64, the segment in
// float32), for the points that project inside the image.
struct PointToCamera {
  const double* p;  // [N, 3]
  const double *K, *c2w;  // [3, 3], [4, 4] of this camera
  int64_t h, w;
  float offset;
  const float* bbox;  // [2, 3]
  int32_t* counts;
  bool ray(int64_t i, float* org, float* dir, float& t0, float& t_far) const {
    const double* x = p + 3 * i;
    double q[3], cam[3];
    for (int k = 0; k < 3; ++k) q[k] = x[k] - c2w[4 * k + 3];
    for (int j = 0; j < 3; ++j) cam[j] = q[0] * c2w[j] + q[1] * c2w[4 + j] + q[2] * c2w[8 + j];
    const double z = cam[2], safe = z > 0 ? z : 1.0;
    const double u = K[0] * cam[0] / safe + K[2], v = K[4] * cam[1] / safe + K[5];
    if (!(z > 0 && u >= 0 && u < w && v >= 0 && v < h)) return false;
    float to_eye[3], pf[3];
    for (int k = 0; k < 3; ++k) {
      pf[k] = static_cast<float>(x[k]);
      to_eye[k] = static_cast<float>(c2w[4 * k + 3]) - pf[k];
    }
    const float length =
        std::sqrt(to_eye[0] * to_eye[0] + to_eye[1] * to_eye[1] + to_eye[2] * to_eye[2]);
    float box_far = std::numeric_limits<float>::infinity();
    for (int k = 0; k < 3; ++k) {
      dir[k] = to_eye[k] / length;
      org[k] = pf[k] + offset * dir[k];
    }
    for (int k = 0; k < 3; ++k) {  // synthetic.trace.ray_box's far end
      const float inv = 1.0f / (std::fabs(dir[k]) < 1e-12f ? 1e-12f : dir[k]);
      const float lo = (bbox[k] - org[k]) * inv, hi = (bbox[3 + k] - org[k]) * inv;
      box_far = std::min(box_far, std::max(lo, hi));
    }
    t0 = 0.0f;
    t_far = std::min(box_far, length - offset);
    return true;
  }
  void done(int64_t i, bool traced, bool hit, float, int32_t) const {
    if (traced && !hit) counts[i] += 1;  // one lane owns point i at a time
  }
};

// How many of the cameras see each point: its segment towards the camera, from `offset` off the
// point, is free of surface (float32 tracing). points [N, 3], K [V, 3, 3], c2w [V, 4, 4] float64.
at::Tensor csg_seen(const at::Tensor& points_, const at::Tensor& K_, const at::Tensor& c2w_,
                    int64_t h, int64_t w, double offset, const at::Tensor& bbox_,
                    const at::Tensor& code, const at::Tensor& consts, double eps,
                    int64_t max_steps, double step_scale) {
  auto points = points_.to(at::kDouble).contiguous();
  auto K = K_.to(at::kDouble).contiguous();
  auto c2w = c2w_.to(at::kDouble).contiguous();
  auto bbox = bbox_.to(at::kFloat).contiguous();
  TORCH_CHECK(points.dim() == 2 && points.size(1) == 3 && K.dim() == 3 && c2w.dim() == 3 &&
                  K.size(0) == c2w.size(0) && bbox.numel() == 6,
              "csg: points [N, 3], K [V, 3, 3], c2w [V, 4, 4], bbox [2, 3]");
  const int64_t n = points.size(0);
  auto counts = at::zeros({n}, points.options().dtype(at::kInt));
  const auto prog = make_program<float>(code, consts);
  for (int64_t v = 0; v < K.size(0); ++v) {
    PointToCamera src{points.data_ptr<double>(),
                      K.data_ptr<double>() + 9 * v,
                      c2w.data_ptr<double>() + 16 * v,
                      h,
                      w,
                      static_cast<float>(offset),
                      bbox.data_ptr<float>(),
                      counts.data_ptr<int32_t>()};
    at::parallel_for(0, n, 256, [&](int64_t b, int64_t e) {
      trace_lanes(prog, b, e, static_cast<float>(eps), max_steps,
                  static_cast<float>(step_scale), src);
    });
  }
  return counts;
}

}  // namespace

TORCH_LIBRARY(surfbench_csg, m) {
  m.def("sdf", &csg_sdf);
  m.def("trace", &csg_trace);
  m.def("seen", &csg_seen);
}
