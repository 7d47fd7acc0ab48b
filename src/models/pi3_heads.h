// Pi3's heads (ref: pi3/models/layers/transformer_head.py, camera_head.py; docs/pi3.md §4):
// the per-frame TransformerDecoder stacks, the pixel-shuffle dense head (LinearPts3d) and the
// camera head with its SVD orthogonalisation.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/tensor.h"
#include "models/blocks.h"
#include "models/pi3_config.h"
#include "models/weights.h"
#include "nn/transformer.h"

namespace gth::models {

struct Pi3HeadDecoderWeights {
  Tensor projects_w, projects_b;  // [D, 2C], [D]
  std::vector<nn::BlockWeights> blocks;
  Tensor linear_out_w, linear_out_b;  // [out, D], [out]
};

struct Pi3CameraHeadWeights {
  struct ResConv {
    Tensor w1, b1, w2, b2, w3, b3;  // each Linear dim -> dim
  };
  std::vector<ResConv> res_conv;          // 2
  Tensor mlp0_w, mlp0_b, mlp2_w, mlp2_b;  // more_mlps.0 / .2
  Tensor fc_t_w, fc_t_b;                  // [3, dim]
  Tensor fc_rot_w, fc_rot_b;              // [9, dim]
};

Pi3HeadDecoderWeights BindPi3HeadDecoder(WeightBinder* b,
                                         const std::string& prefix,
                                         const Pi3Config::HeadDecoder& c,
                                         int64_t in_dim);
Pi3CameraHeadWeights BindPi3CameraHead(WeightBinder* b, const std::string& prefix, int64_t dim);

// TransformerDecoder on features [S*P, 2C] (frame-major, P tokens per frame): projects, the blocks
// with attention inside each frame and 2-D RoPE at `pos` ([S*P][2]), linear_out; the register
// tokens are then dropped -> [S, h*w, out_dim].
Tensor RunPi3HeadDecoder(const Pi3HeadDecoderWeights& w,
                         const Pi3Config::HeadDecoder& c,
                         const Tensor& features,
                         const TokenGrid& grid,
                         float rope_freq,
                         const int32_t* pos);

// LinearPts3d: tokens [S, h*w, D] -> proj [S, h*w, C*p*p] -> pixel shuffle -> [S, h*p, w*p, C]:
// output pixel (p*y + i, p*x + j), channel c of patch (y, x) is proj[c*p*p + i*p + j].
Tensor RunPixelShuffleHead(const Tensor& tokens,
                           const Tensor& w,
                           const Tensor& b,
                           const TokenGrid& grid,
                           int patch,
                           int channels);

// Local points from the 3-channel map (a, b, c): z = exp(c), point = (a z, b z, z). In place.
void ActivateLocalPoints(Tensor* raw);

// Nearest proper rotation to the row-normalised 3x3 matrix `m` (row-major, as fc_rot outputs it):
// rows scaled to unit length (eps 1e-12), then R = U diag(1, 1, det(U V^T)) V^T from its SVD.
Eigen::Matrix3d OrthogonaliseRotation(const float m[9]);

// Camera head on the camera decoder's tokens [S, h*w, dim] -> camera-to-world poses [S, 4, 4].
Tensor RunPi3CameraHead(const Pi3CameraHeadWeights& w, const Tensor& tokens);

// points[s, px] = R_s * local[s, px] + t_s for poses [S, 4, 4] and local points [S, H, W, 3].
Tensor LocalToWorld(const Tensor& local_points, const Tensor& camera_poses);

}  // namespace gth::models
