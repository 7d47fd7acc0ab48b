// Video-depth metrics (docs/evaluation.md §4, the ZipMap / StreamVGGT protocol):
//
//   1. The predicted depth (z in the camera frame) is resized to the GT resolution with bicubic
//      interpolation (PyTorch's: a = -0.75, half-pixel centres, edge clamping); all frames of
//      the sequence are stacked.
//   2. Valid pixels: gt > 0, gt < max_depth (when set) and pred > 0, all finite.
//   3. Alignment over every valid pixel of the sequence: one median-ratio scale
//      s = median(gt) / median(pred) (the default); or scale and shift fitted to L1 with Adam
//      (lr 1e-4, 1000 steps, s from the median ratio, t = 0; the protocol's optimiser, which moves
//      each parameter by at most lr per step); or none (metric depth).
//   4. Per sequence, over valid pixels with p the aligned prediction and g the GT:
//      AbsRel = mean |p - g| / g, SqRel = mean (p - g)^2 / g, RMSE = sqrt(mean (p - g)^2),
//      LogRMSE = sqrt(mean (log max(p, 1e-5) - log g)^2), delta_k = fraction of
//      max(p / g, g / p) < 1.25^k, k = 1, 2, 3.
//   5. Across sequences: the mean weighted by each sequence's valid-pixel count.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace gth::eval {

// A single-channel float image, row-major.
struct DepthMap {
  int width = 0, height = 0;
  std::vector<float> values;
  float at(int row, int col) const { return values[static_cast<size_t>(row) * width + col]; }
};

DepthMap ResizeBicubic(const DepthMap& src, int width, int height);
// floor(dst * in / out) lookup (PyTorch mode="nearest").
DepthMap ResizeNearest(const DepthMap& src, int width, int height);

enum class DepthAlignment { kMedianScale, kScaleShift, kNone };
const char* DepthAlignmentName(DepthAlignment a);  // "scale", "scale&shift", "metric"
// Parses the names above (and "median", "none", "scale-shift"); gth::Error otherwise.
DepthAlignment ParseDepthAlignment(const std::string& name);

struct DepthEvalOptions {
  DepthAlignment alignment = DepthAlignment::kMedianScale;
  // GT depths at or beyond this are invalid; nullopt = no cap. Protocol: 70 for Bonn and Sintel,
  // 10 for 7-Scenes and NRGBD, none for KITTI, 80 otherwise (DefaultMaxDepth).
  std::optional<double> max_depth = 80.0;
  double log_min_pred = 1e-5;
  int adam_iterations = 1000;
  double adam_lr = 1e-4;
  void Check() const;
};

// The protocol's cap for a dataset name ("bonn", "sintel", "7scenes", "nrgbd", "kitti", ...).
std::optional<double> DefaultMaxDepth(const std::string& dataset);

struct DepthMetrics {
  int64_t valid_pixels = 0;
  double scale = 1, shift = 0;  // the alignment applied: p = scale * pred + shift
  double abs_rel = 0, sq_rel = 0, rmse = 0, log_rmse = 0;
  double delta1 = 0, delta2 = 0, delta3 = 0;
};

// One sequence. gt[i] and pred[i] are frame i; pred is resized to gt's size where they differ.
// A sequence with no valid pixel gives valid_pixels = 0 and NaN metrics.
DepthMetrics EvaluateDepthSequence(const std::vector<DepthMap>& gt,
                                   const std::vector<DepthMap>& pred,
                                   const DepthEvalOptions& options = {});

// Step 4 on already aligned, already masked values (exposed for tests).
DepthMetrics ComputeDepthMetrics(const std::vector<double>& pred,
                                 const std::vector<double>& gt,
                                 double log_min_pred = 1e-5);

// Step 5: the valid-pixel-weighted mean of per-sequence metrics (scale and shift are left 0).
DepthMetrics AggregateDepthMetrics(const std::vector<DepthMetrics>& sequences);

// The Adam L1 fit of step 3 on masked values (exposed for tests): minimises
// mean |s * pred + t - gt| from (s0, t0).
void FitScaleShiftL1Adam(const std::vector<double>& pred,
                         const std::vector<double>& gt,
                         int iterations,
                         double lr,
                         double* scale,
                         double* shift);

}  // namespace gth::eval
