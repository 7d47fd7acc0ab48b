#include "sfm/pi3_predictions.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "core/check.h"
#include "core/parallel.h"

namespace gth::sfm {

namespace {

constexpr int64_t kMinFitPixels = 16;

double Sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

// Focal length (pixels) of a field of view over `size` pixels, VGGT's convention (size / 2).
double FocalOfFov(double fov, int size) { return (size / 2.0) / std::tan(fov / 2.0); }

}  // namespace

void Pi3ConversionOptions::Check() const {
  GTH_USER_CHECK(fit_min_confidence >= 0 && fit_min_confidence < 1)
      << "Pi3 intrinsics fit: the minimum confidence must lie in [0, 1), got "
      << fit_min_confidence;
}

colmap::Rigid3d CamFromWorldOfPose(const float* m) {
  Eigen::Matrix3d r;
  Eigen::Vector3d t;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) r(i, j) = m[4 * i + j];
    t(i) = m[4 * i + 3];
  }
  GTH_USER_CHECK(r.allFinite() && t.allFinite())
      << "the network predicted a non-finite camera pose";
  // world_from_cam = [R | t]  ->  cam_from_world = [R^T | -R^T t].
  colmap::Rigid3d world_from_cam;
  world_from_cam.rotation = Eigen::Quaterniond(r).normalized();
  world_from_cam.translation = t;
  return world_from_cam.Inverse();
}

namespace {

// Calls fn(u, v, a, b) for every used pixel whose normalised ray (a, b) = (x / z, y / z) of the
// local point is finite.
template <typename Fn>
void ForEachRay(const float* lp, int width, int height, const std::vector<bool>* mask, Fn&& fn) {
  for (int v = 0; v < height; ++v)
    for (int u = 0; u < width; ++u) {
      const int64_t px = static_cast<int64_t>(v) * width + u;
      if (mask && !(*mask)[px]) continue;
      const float* p = lp + 3 * px;
      // ref: the official fit divides by |z| + 1e-10; Pi3's z = exp(.) > 0.
      const double z = std::abs(static_cast<double>(p[2])) + 1e-10;
      const double a = p[0] / z, b = p[1] / z;
      if (std::isfinite(a) && std::isfinite(b)) fn(u, v, a, b);
    }
}

}  // namespace

NetworkCamera FitPi3Intrinsics(const float* lp,
                               int width,
                               int height,
                               Pi3IntrinsicsModel model,
                               const std::vector<bool>* mask,
                               Pi3IntrinsicsFit* fit) {
  // Sums over the used pixels, per axis: n, sum a, sum a^2, sum u, sum a u (and the same for b, v).
  double n = 0, sa = 0, saa = 0, su = 0, sau = 0, sb = 0, sbb = 0, sv = 0, sbv = 0;
  const double ccx = (width - 1) / 2.0, ccy = (height - 1) / 2.0;
  double sauc = 0, sbvc = 0;  // sum a (u - cx0), sum b (v - cy0) for the centred model
  ForEachRay(lp, width, height, mask, [&](int u, int v, double a, double b) {
    n += 1;
    sa += a, saa += a * a, su += u, sau += a * u, sauc += a * (u - ccx);
    sb += b, sbb += b * b, sv += v, sbv += b * v, sbvc += b * (v - ccy);
  });
  NetworkCamera cam;
  if (model == Pi3IntrinsicsModel::kCentredPrincipalPoint) {
    cam.cx = ccx;
    cam.cy = ccy;
    cam.fx = sauc / saa;
    cam.fy = sbvc / sbb;
  } else {
    // Ordinary least squares u = fx a + cx: fx = cov(a, u) / var(a), cx = mean(u) - fx mean(a).
    cam.fx = (sau - sa * su / n) / (saa - sa * sa / n);
    cam.cx = (su - cam.fx * sa) / n;
    cam.fy = (sbv - sb * sv / n) / (sbb - sb * sb / n);
    cam.cy = (sv - cam.fy * sb) / n;
  }
  Pi3IntrinsicsFit local;
  Pi3IntrinsicsFit& f = fit ? *fit : local;
  f = Pi3IntrinsicsFit();
  f.pixels = static_cast<int64_t>(n);
  // A focal length outside a 1..179 degree field of view (or no fit at all) is clamped.
  auto clamp_focal = [&](double* focal, int size) {
    const double lo = FocalOfFov(kMaxFov, size), hi = FocalOfFov(kMinFov, size);
    if (*focal >= lo && *focal <= hi) return;
    f.clamped = true;
    *focal = std::isfinite(*focal) ? std::clamp(*focal, lo, hi) : FocalOfFov(kMaxFov / 2, size);
  };
  clamp_focal(&cam.fx, width);
  clamp_focal(&cam.fy, height);
  if (!std::isfinite(cam.cx) || !std::isfinite(cam.cy)) {
    cam.cx = ccx;
    cam.cy = ccy;
    f.clamped = true;
  }
  // RMS residual in pixels over the used pixels.
  double sq = 0;
  ForEachRay(lp, width, height, mask, [&](int u, int v, double a, double b) {
    const double du = cam.fx * a + cam.cx - u, dv = cam.fy * b + cam.cy - v;
    sq += du * du + dv * dv;
  });
  f.rms_px = n > 0 ? std::sqrt(sq / n) : 0;
  return cam;
}

FramePredictions Pi3ToFramePredictions(const Tensor& local_points,
                                       const Tensor& points,
                                       const Tensor& conf_logits,
                                       const Tensor& camera_poses,
                                       const Pi3ConversionOptions& options,
                                       std::vector<Notice>* warnings,
                                       std::vector<Pi3IntrinsicsFit>* fits) {
  options.Check();
  GTH_USER_CHECK(options.content.empty() || static_cast<int64_t>(options.content.size()) == local_points.dim(0))
      << "Pi3 conversion: " << options.content.size() << " image geometries for " << local_points.dim(0) << " frames";
  GTH_USER_CHECK(local_points.ndim() == 4 && local_points.dim(3) == 3)
      << "Pi3 local_points must be [S, H, W, 3], got " << ShapeToString(local_points.shape());
  const int64_t s = local_points.dim(0), h = local_points.dim(1), w = local_points.dim(2);
  GTH_USER_CHECK(s > 0 && h > 0 && w > 0) << "Pi3 local_points are empty";
  GTH_USER_CHECK(points.shape() == local_points.shape())
      << "Pi3 points have shape " << ShapeToString(points.shape()) << ", expected "
      << ShapeToString(local_points.shape());
  GTH_USER_CHECK(conf_logits.shape() == (Shape{s, h, w}) ||
                 conf_logits.shape() == (Shape{s, h, w, 1}))
      << "Pi3 conf has shape " << ShapeToString(conf_logits.shape()) << ", expected [" << s << ", "
      << h << ", " << w << "(, 1)]";
  GTH_USER_CHECK(camera_poses.shape() == (Shape{s, 4, 4}))
      << "Pi3 camera_poses have shape " << ShapeToString(camera_poses.shape()) << ", expected ["
      << s << ", 4, 4]";
  FramePredictions fp;
  fp.width = static_cast<int>(w);
  fp.height = static_cast<int>(h);
  const int64_t hw = h * w;
  // Depth = z of the local points; confidence = sigmoid(logit).
  fp.depth = Tensor::Empty({s, h, w});
  fp.depth_conf = Tensor::Empty({s, h, w});
  ParallelFor(s * hw, 4096, [&](int64_t i0, int64_t i1) {
    for (int64_t i = i0; i < i1; ++i) {
      fp.depth[i] = local_points[3 * i + 2];
      fp.depth_conf[i] = static_cast<float>(Sigmoid(conf_logits[i]));
    }
  });
  fp.world_points = points;
  fp.points_conf = fp.depth_conf;
  if (fits) fits->clear();
  for (int64_t f = 0; f < s; ++f) {
    const float* lp = local_points.data() + f * hw * 3;
    std::vector<bool> mask;
    if (options.fit_min_confidence > 0 || !options.content.empty()) {
      mask.resize(hw);
      int64_t kept = 0;
      for (int64_t i = 0; i < hw; ++i) {
        const bool on_content = options.content.empty() || options.content[f].Contains(i % w + 0.5, i / w + 0.5);
        mask[i] = on_content && fp.depth_conf[f * hw + i] >= options.fit_min_confidence;
        kept += mask[i] ? 1 : 0;
      }
      if (kept < kMinFitPixels) mask.clear();
    }
    Pi3IntrinsicsFit fit;
    NetworkCamera cam = FitPi3Intrinsics(lp, fp.width, fp.height, options.intrinsics,
                                         mask.empty() ? nullptr : &mask, &fit);
    if (fit.clamped && warnings) {
      const std::string frame = "frame " + std::to_string(options.first_frame + f);
      warnings->push_back({"frames whose focal length fitted to Pi3's local points lies outside a [1, 179] "
                           "degree field of view (clamped)",
                           frame,
                           frame + ": the focal length fitted to Pi3's local points lies outside a [1, 179] "
                                   "degree field of view; clamped to fx " +
                               std::to_string(cam.fx) + ", fy " + std::to_string(cam.fy)});
    }
    cam.cam_from_world = CamFromWorldOfPose(camera_poses.data() + 16 * f);
    fp.cameras.push_back(cam);
    if (fits) fits->push_back(fit);
  }
  return fp;
}

FramePredictions Pi3ToFramePredictions(const models::Pi3Outputs& o,
                                       const Pi3ConversionOptions& options,
                                       std::vector<Notice>* warnings,
                                       std::vector<Pi3IntrinsicsFit>* fits) {
  GTH_USER_CHECK(o.local_points.numel() && o.points.numel() && o.conf.numel() &&
                 o.camera_poses.numel())
      << "Pi3 predictions need the point, confidence and camera heads";
  return Pi3ToFramePredictions(o.local_points, o.points, o.conf, o.camera_poses, options, warnings,
                               fits);
}

}  // namespace gth::sfm
