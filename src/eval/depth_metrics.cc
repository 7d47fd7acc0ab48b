#include "eval/depth_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/check.h"
#include "core/geometry.h"

namespace gth::eval {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Cubic convolution kernel with A = -0.75 (PyTorch and OpenCV).
double CubicWeight(double x) {
  constexpr double a = -0.75;
  x = std::abs(x);
  if (x <= 1) return ((a + 2) * x - (a + 3)) * x * x + 1;
  if (x < 2) return ((a * x - 5 * a) * x + 8 * a) * x - 4 * a;
  return 0;
}

// Four taps and weights for output index `dst` (align_corners = False, no clamping of the
// source coordinate, clamped tap indices).
void CubicTaps(int dst, int in_size, int out_size, int idx[4], double w[4]) {
  const double scale = static_cast<double>(in_size) / out_size;
  const double src = (dst + 0.5) * scale - 0.5;
  const int x0 = static_cast<int>(std::floor(src));
  const double t = src - x0;
  for (int k = 0; k < 4; ++k) {
    idx[k] = std::clamp(x0 - 1 + k, 0, in_size - 1);
    w[k] = CubicWeight(t - (k - 1));
  }
}

void CheckMap(const DepthMap& m, const char* what) {
  GTH_CHECK(m.width > 0 && m.height > 0 &&
            m.values.size() == static_cast<size_t>(m.width) * m.height)
      << what << ": inconsistent depth map " << m.width << "x" << m.height;
}
}  // namespace

DepthMap ResizeBicubic(const DepthMap& src, int width, int height) {
  CheckMap(src, "ResizeBicubic");
  GTH_CHECK(width > 0 && height > 0);
  if (src.width == width && src.height == height) return src;
  // Separable: rows first into a width x src.height buffer, then columns.
  std::vector<double> tmp(static_cast<size_t>(width) * src.height);
  for (int x = 0; x < width; ++x) {
    int idx[4];
    double w[4];
    CubicTaps(x, src.width, width, idx, w);
    for (int y = 0; y < src.height; ++y) {
      double v = 0;
      for (int k = 0; k < 4; ++k) v += w[k] * src.at(y, idx[k]);
      tmp[static_cast<size_t>(y) * width + x] = v;
    }
  }
  DepthMap out;
  out.width = width;
  out.height = height;
  out.values.resize(static_cast<size_t>(width) * height);
  for (int y = 0; y < height; ++y) {
    int idx[4];
    double w[4];
    CubicTaps(y, src.height, height, idx, w);
    for (int x = 0; x < width; ++x) {
      double v = 0;
      for (int k = 0; k < 4; ++k) v += w[k] * tmp[static_cast<size_t>(idx[k]) * width + x];
      out.values[static_cast<size_t>(y) * width + x] = static_cast<float>(v);
    }
  }
  return out;
}

DepthMap ResizeNearest(const DepthMap& src, int width, int height) {
  CheckMap(src, "ResizeNearest");
  GTH_CHECK(width > 0 && height > 0);
  DepthMap out;
  out.width = width;
  out.height = height;
  out.values.resize(static_cast<size_t>(width) * height);
  const double sx = static_cast<double>(src.width) / width;
  const double sy = static_cast<double>(src.height) / height;
  for (int y = 0; y < height; ++y) {
    const int ys = std::min(src.height - 1, static_cast<int>(std::floor(y * sy)));
    for (int x = 0; x < width; ++x) {
      const int xs = std::min(src.width - 1, static_cast<int>(std::floor(x * sx)));
      out.values[static_cast<size_t>(y) * width + x] = src.at(ys, xs);
    }
  }
  return out;
}

const char* DepthAlignmentName(DepthAlignment a) {
  switch (a) {
    case DepthAlignment::kMedianScale:
      return "scale";
    case DepthAlignment::kScaleShift:
      return "scale&shift";
    case DepthAlignment::kNone:
      return "metric";
  }
  return "?";
}

DepthAlignment ParseDepthAlignment(const std::string& name) {
  if (name == "scale" || name == "median") return DepthAlignment::kMedianScale;
  if (name == "scale&shift" || name == "scale-shift") return DepthAlignment::kScaleShift;
  if (name == "metric" || name == "none") return DepthAlignment::kNone;
  GTH_FAIL() << "depth alignment '" << name << "': expected scale, scale&shift or metric";
}

void DepthEvalOptions::Check() const {
  GTH_USER_CHECK(!max_depth || *max_depth > 0)
      << "max_depth: must be > 0 (got " << *max_depth << ")";
  GTH_USER_CHECK(log_min_pred > 0) << "log_min_pred: must be > 0";
  GTH_USER_CHECK(adam_iterations >= 0) << "adam_iterations: must be >= 0";
  GTH_USER_CHECK(adam_lr > 0) << "adam_lr: must be > 0";
}

std::optional<double> DefaultMaxDepth(const std::string& dataset) {
  std::string d = dataset;
  std::transform(d.begin(), d.end(), d.begin(), [](unsigned char c) { return std::tolower(c); });
  if (d == "bonn" || d == "sintel") return 70.0;
  if (d == "7scenes" || d == "7-scenes" || d == "nrgbd" || d == "neural-rgbd") return 10.0;
  if (d == "kitti") return std::nullopt;
  return 80.0;
}

DepthMetrics ComputeDepthMetrics(const std::vector<double>& pred,
                                 const std::vector<double>& gt,
                                 double log_min_pred) {
  GTH_CHECK_EQ(pred.size(), gt.size());
  DepthMetrics m;
  m.valid_pixels = static_cast<int64_t>(gt.size());
  if (gt.empty()) {
    m.abs_rel = m.sq_rel = m.rmse = m.log_rmse = m.delta1 = m.delta2 = m.delta3 = kNaN;
    return m;
  }
  double abs_rel = 0, sq_rel = 0, sq = 0, log_sq = 0;
  int64_t d1 = 0, d2 = 0, d3 = 0;
  for (size_t i = 0; i < gt.size(); ++i) {
    const double p = pred[i], g = gt[i];
    const double diff = p - g;
    abs_rel += std::abs(diff) / g;
    sq_rel += diff * diff / g;
    sq += diff * diff;
    const double log_diff = std::log(std::max(p, log_min_pred)) - std::log(g);
    log_sq += log_diff * log_diff;
    const double ratio = std::max(p / g, g / p);
    // A non-positive p (possible after a shift) has no finite ratio: never within a threshold.
    const bool positive = p > 0;
    d1 += positive && ratio < 1.25;
    d2 += positive && ratio < 1.25 * 1.25;
    d3 += positive && ratio < 1.25 * 1.25 * 1.25;
  }
  const double n = static_cast<double>(gt.size());
  m.abs_rel = abs_rel / n;
  m.sq_rel = sq_rel / n;
  m.rmse = std::sqrt(sq / n);
  m.log_rmse = std::sqrt(log_sq / n);
  m.delta1 = d1 / n;
  m.delta2 = d2 / n;
  m.delta3 = d3 / n;
  return m;
}

void FitScaleShiftL1Adam(const std::vector<double>& pred,
                         const std::vector<double>& gt,
                         int iterations,
                         double lr,
                         double* scale,
                         double* shift) {
  GTH_CHECK_EQ(pred.size(), gt.size());
  if (pred.empty()) return;
  constexpr double kBeta1 = 0.9, kBeta2 = 0.999, kEps = 1e-8;  // torch.optim.Adam defaults
  double params[2] = {*scale, *shift};
  double m[2] = {0, 0}, v[2] = {0, 0};
  double b1t = 1, b2t = 1;
  const double n = static_cast<double>(pred.size());
  for (int it = 0; it < iterations; ++it) {
    double grad[2] = {0, 0};
    for (size_t i = 0; i < pred.size(); ++i) {
      const double r = params[0] * pred[i] + params[1] - gt[i];
      const double sign = (r > 0) - (r < 0);  // d|r|/dr, 0 at r = 0 (as autograd)
      grad[0] += sign * pred[i];
      grad[1] += sign;
    }
    b1t *= kBeta1;
    b2t *= kBeta2;
    for (int k = 0; k < 2; ++k) {
      const double g = grad[k] / n;
      m[k] = kBeta1 * m[k] + (1 - kBeta1) * g;
      v[k] = kBeta2 * v[k] + (1 - kBeta2) * g * g;
      const double m_hat = m[k] / (1 - b1t);
      const double v_hat = v[k] / (1 - b2t);
      params[k] -= lr * m_hat / (std::sqrt(v_hat) + kEps);
    }
  }
  *scale = params[0];
  *shift = params[1];
}

DepthMetrics EvaluateDepthSequence(const std::vector<DepthMap>& gt,
                                   const std::vector<DepthMap>& pred,
                                   const DepthEvalOptions& options) {
  options.Check();
  GTH_USER_CHECK(gt.size() == pred.size())
      << "depth evaluation: " << gt.size() << " GT frames but " << pred.size() << " predicted";
  std::vector<double> g, p;
  for (size_t f = 0; f < gt.size(); ++f) {
    CheckMap(gt[f], "GT depth");
    CheckMap(pred[f], "predicted depth");
    const DepthMap resized = ResizeBicubic(pred[f], gt[f].width, gt[f].height);
    for (size_t i = 0; i < gt[f].values.size(); ++i) {
      const double gv = gt[f].values[i], pv = resized.values[i];
      if (!std::isfinite(gv) || !std::isfinite(pv) || !(gv > 0) || !(pv > 0)) continue;
      if (options.max_depth && !(gv < *options.max_depth)) continue;
      g.push_back(gv);
      p.push_back(pv);
    }
  }
  double scale = 1, shift = 0;
  if (!g.empty() && options.alignment != DepthAlignment::kNone) {
    scale = Median(g) / Median(p);
    if (options.alignment == DepthAlignment::kScaleShift) {
      FitScaleShiftL1Adam(p, g, options.adam_iterations, options.adam_lr, &scale, &shift);
    }
  }
  for (double& v : p) v = scale * v + shift;
  DepthMetrics m = ComputeDepthMetrics(p, g, options.log_min_pred);
  m.scale = scale;
  m.shift = shift;
  return m;
}

DepthMetrics AggregateDepthMetrics(const std::vector<DepthMetrics>& sequences) {
  DepthMetrics out;
  out.scale = 0;
  int64_t total = 0;
  for (const DepthMetrics& s : sequences) {
    if (s.valid_pixels == 0) continue;
    const double w = static_cast<double>(s.valid_pixels);
    out.abs_rel += w * s.abs_rel;
    out.sq_rel += w * s.sq_rel;
    out.rmse += w * s.rmse;
    out.log_rmse += w * s.log_rmse;
    out.delta1 += w * s.delta1;
    out.delta2 += w * s.delta2;
    out.delta3 += w * s.delta3;
    total += s.valid_pixels;
  }
  out.valid_pixels = total;
  for (double* v : {&out.abs_rel, &out.sq_rel, &out.rmse, &out.log_rmse, &out.delta1, &out.delta2,
                    &out.delta3}) {
    *v = total > 0 ? *v / static_cast<double>(total) : kNaN;
  }
  return out;
}

}  // namespace gth::eval
