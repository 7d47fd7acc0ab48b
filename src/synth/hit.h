// The two per-ray operations that the brute-force Intersect and the renderer's culled loop
// share, so that they agree bit for bit.
#pragma once

#include <algorithm>
#include <cmath>

#include "synth/scene.h"

namespace gth::synth::internal {

// Replaces *hit by `rect`'s hit along center + t ray when there is one with 0 < t < hit->t.
inline void HitIfNearer(const TexturedRectangle& rect,
                        const Eigen::Vector3d& center,
                        const Eigen::Vector3d& ray,
                        RayHit* hit) {
  const double denom = rect.normal.dot(ray);
  if (std::abs(denom) < 1e-12) return;
  const double t = rect.normal.dot(rect.origin - center) / denom;
  if (t <= 0 || t >= hit->t) return;
  const Eigen::Vector3d q = center + t * ray - rect.origin;
  const double a = q.dot(rect.u) / rect.u.squaredNorm();
  const double b = q.dot(rect.v) / rect.v.squaredNorm();
  if (a < 0 || a > 1 || b < 0 || b > 1) return;
  *hit = {&rect, t, a, b};
}

// Bilinear lookup at (a, b) in [0, 1]^2, texel centres at integer positions; 3 bytes into `out`.
inline void SampleTexture(const Texture& tex, double a, double b, uint8_t* out) {
  const double tx = a * (tex.width - 1), ty = b * (tex.height - 1);
  const int x0 = std::min(static_cast<int>(tx), tex.width - 2);
  const int y0 = std::min(static_cast<int>(ty), tex.height - 2);
  const double fx = tx - x0, fy = ty - y0;
  const uint8_t* p00 = &tex.bgr[3 * (static_cast<size_t>(y0) * tex.width + x0)];
  const uint8_t* p01 = p00 + 3;
  const uint8_t* p10 = p00 + 3 * static_cast<size_t>(tex.width);
  const uint8_t* p11 = p10 + 3;
  for (int k = 0; k < 3; ++k) {
    const double value =
        (1 - fy) * ((1 - fx) * p00[k] + fx * p01[k]) + fy * ((1 - fx) * p10[k] + fx * p11[k]);
    out[k] = static_cast<uint8_t>(std::clamp(value + 0.5, 0.0, 255.0));
  }
}

}  // namespace gth::synth::internal
