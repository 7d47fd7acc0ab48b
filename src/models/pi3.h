// Pi3 (yyfz/Pi3, "pi^3") in our engine: the permutation-equivariant model with no reference frame.
// Notes: docs/pi3.md; ref: pi3/models/pi3.py, pi3/models/layers/*.py.
//
//   images [S, 3, H, W] in [0, 1]
//   -> DINOv2 ViT with 4 registers (the encoder VGGT also uses: models/dino.h)
//   -> per frame [5 shared register tokens, h*w patch tokens], no camera token, no frame embedding
//   -> 36 decoder blocks (nn::RunBlock): even = frame attention, odd = global attention;
//      global layer g is decoder block 2g+1 (18 global layers). The layout of each global layer
//      comes from a GlobalAttentionFn (dense by default), which is how token selection plugs in.
//   -> features = concat(output of block 34, output of block 35) [S, P, 2C]
//   -> three per-frame head decoders (points, confidence, camera; Pi3HeadDecoderWeights)
//   -> local points (x/z, y/z, log z per pixel by pixel shuffle), confidence logits, and a
//      camera-to-world pose per frame (translation + SVD-orthogonalised rotation)
//   -> world points = R * local + t.
//
// Pi3Model holds the weights (read-only, bound by name); RunPi3 performs one forward pass.
#pragma once

#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "core/tensor.h"
#include "models/blocks.h"
#include "models/dino.h"
#include "models/pi3_config.h"
#include "models/pi3_heads.h"
#include "models/weights.h"
#include "nn/transformer.h"

namespace gth::models {

class Pi3Model {
 public:
  // Binds every tensor of the checkpoint; image_mean / image_std (constant buffers) may be absent
  // and then default to the ImageNet values. Any other missing, unexpected or mis-shaped tensor is
  // a gth::Error naming the file and the tensors.
  static Pi3Model Load(Pi3Config config, const WeightSource& source);

  const Pi3Config& config() const { return config_; }
  // Learnable parameters bound (the two normalisation buffers are not counted).
  int64_t parameter_count() const { return parameter_count_; }
  const DinoWeights& encoder() const { return encoder_; }
  const DinoRunSpec& encoder_spec() const { return encoder_spec_; }
  const Tensor& register_token() const { return register_token_; }  // [1, 1, R, C]
  const std::vector<nn::BlockWeights>& decoder() const { return decoder_; }
  const Pi3HeadDecoderWeights& point_decoder() const { return point_decoder_; }
  const Pi3HeadDecoderWeights& conf_decoder() const { return conf_decoder_; }
  const Pi3HeadDecoderWeights& camera_decoder() const { return camera_decoder_; }
  const Tensor& point_head_w() const { return point_head_w_; }  // [3 p p, out]
  const Tensor& point_head_b() const { return point_head_b_; }
  const Tensor& conf_head_w() const { return conf_head_w_; }  // [p p, out]
  const Tensor& conf_head_b() const { return conf_head_b_; }
  const Pi3CameraHeadWeights& camera_head() const { return camera_head_; }

 private:
  Pi3Config config_;
  DinoWeights encoder_;
  DinoRunSpec encoder_spec_;
  Tensor register_token_;
  std::vector<nn::BlockWeights> decoder_;
  Pi3HeadDecoderWeights point_decoder_, conf_decoder_, camera_decoder_;
  Tensor point_head_w_, point_head_b_, conf_head_w_, conf_head_b_;
  Pi3CameraHeadWeights camera_head_;
  int64_t parameter_count_ = 0;
};

struct Pi3RunOptions {
  // Decoder block outputs to return (0..depth-1), each [S, P, C].
  std::set<int> keep_layers;
  bool run_points = true;  // local_points (and points, with the camera)
  bool run_conf = true;
  bool run_camera = true;
  // Called before each GLOBAL decoder block with the global layer index g (block 2g+1) and the
  // hidden state entering it ([S*P, C]). Null: dense global attention everywhere.
  GlobalAttentionFn global_attention;
  // Called with the encoder's patch tokens [S, h*w, C] before the decoder runs.
  std::function<void(const Tensor&)> on_patch_tokens;
  // Progress callback: (stage name, step, total steps).
  std::function<void(const std::string&, int, int)> progress;
};

struct Pi3Outputs {
  TokenGrid grid;
  std::map<int, Tensor> decoder_layers;  // block -> [S, P, C] (keep_layers)
  Tensor local_points;                   // [S, H, W, 3] in each camera's frame (OpenCV axes), z > 0
  Tensor points;        // [S, H, W, 3] world points (needs run_points and run_camera)
  Tensor conf;          // [S, H, W] confidence LOGITS (sigmoid gives the probability)
  Tensor camera_poses;  // [S, 4, 4] camera-to-world (world_from_cam), row-major
  std::map<std::string, double>
      seconds;  // per stage: encoder, decoder, point_head, conf_head, camera_head
  std::map<std::string, int64_t> flops;  // per stage
};

// images: [S, 3, H, W] in [0, 1] (H, W multiples of the patch size). The frame order only
// permutes the outputs (no reference frame); the world frame is the model's own.
Pi3Outputs RunPi3(const Pi3Model& model, const Tensor& images, const Pi3RunOptions& options);

// The phases of RunPi3, for the frame-streamed pass (pi3_stream.h).
TokenGrid Pi3Grid(const Pi3Config& config, int64_t frames, int64_t height, int64_t width);
struct Pi3DecoderHooks {
  // The layout of global block 2g+1 given the hidden state entering it ([S*P, C]).
  std::function<nn::AttentionLayout(int global, const Tensor& x, const nn::BlockWeights& w, const nn::Rope2d& rope,
                                    const int32_t* pos)>
      global_layout;
  std::set<int> keep_layers;  // decoder block outputs returned in *kept, [S, P, C]
  std::function<void(int step, int total)> progress;
};
// Encoder patch tokens [S, h*w, C] -> the heads' input [S*P, 2C].
Tensor RunPi3Decoder(const Pi3Model& model, const TokenGrid& grid, const Tensor& patch_tokens,
                     const Pi3DecoderHooks& hooks, std::map<int, Tensor>* kept);
// The per-frame heads on the decoder's features: local_points, points, conf, camera_poses of *out.
void RunPi3Heads(const Pi3Model& model, const TokenGrid& grid, const Tensor& features, bool run_points, bool run_conf,
                 bool run_camera, Pi3Outputs* out);

}  // namespace gth::models
