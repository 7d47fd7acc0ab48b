// VGGT (facebookresearch/vggt) in our engine: the DINOv2 encoder with registers, the alternating
// frame/global aggregator, the camera head and the depth/point DPT heads.
// Notes: docs/vggt.md; ref: vggt/models/{vggt,aggregator}.py, vggt/heads/*.py.
//
// VggtModel holds the weights (read-only, bound by name from a WeightSource); RunVggt performs one
// forward pass with a VggtRunOptions and returns VggtOutputs. The global-attention pattern of each
// aggregator layer comes from a callback (dense by default), which is how token selection plugs in.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "core/tensor.h"
#include "models/blocks.h"
#include "models/dino.h"
#include "models/layer_store.h"
#include "models/vggt_config.h"
#include "models/vggt_heads.h"
#include "models/weights.h"
#include "nn/transformer.h"

namespace gth::models {

class VggtModel {
 public:
  // Binds every tensor the enabled parts need; unused checkpoint tensors (track head, disabled
  // heads) are allowed. Throws gth::Error naming the file and the mismatched tensors.
  // bf16: the transformer blocks' large products (DINO, aggregator, camera trunk) on the bf16
  // path (nn/linear_bf16.h), their weights converted as each part is bound and held in bf16
  // only. Off by default: float32 is the reference.
  static VggtModel Load(VggtConfig config, const WeightSource& source, bool bf16 = false);

  const VggtConfig& config() const { return config_; }
  // Parameters of the bound tensors.
  int64_t parameter_count() const { return parameter_count_; }
  // Bytes the weights occupy: 4 per parameter, 2 for those held in bf16.
  int64_t weight_bytes() const { return weight_bytes_; }
  const DinoWeights& dino() const { return dino_; }
  const std::vector<nn::BlockWeights>& frame_blocks() const { return frame_blocks_; }
  const std::vector<nn::BlockWeights>& global_blocks() const { return global_blocks_; }
  // Loaded with bf16 (Load's bf16): the transformer's products, and its attention where the
  // bf16 kernel runs, in bf16.
  bool bf16() const { return !global_blocks_.empty() && global_blocks_[0].qkv_bf16 != nullptr; }
  const Tensor& camera_token() const { return camera_token_; }
  const Tensor& register_token() const { return register_token_; }
  const CameraHeadWeights& camera_head() const { return camera_head_; }
  const DptHeadWeights& depth_head() const { return depth_head_; }
  const DptHeadWeights& point_head() const { return point_head_; }

 private:
  VggtConfig config_;
  DinoWeights dino_;
  Tensor camera_token_, register_token_;  // [1, 2, 1, C], [1, 2, R, C]
  std::vector<nn::BlockWeights> frame_blocks_, global_blocks_;
  CameraHeadWeights camera_head_;
  DptHeadWeights depth_head_, point_head_;
  int64_t parameter_count_ = 0;
  int64_t weight_bytes_ = 0;
};

using hunt::TokenGrid;

struct VggtRunOptions {
  // Aggregator outputs to return besides those the heads need.
  std::set<int> keep_layers;
  bool run_camera = true;
  bool run_depth = true;
  bool run_point = true;
  bool keep_dino_tokens = false;
  // Null: dense global attention in every layer.
  GlobalAttentionFn global_attention;
  // Called with the DINO patch tokens [S, h*w, C] before the aggregator runs (frame descriptors
  // for anchor selection can be made from them).
  std::function<void(const Tensor&)> on_patch_tokens;
  // Where the layers the heads read are kept (layer_store.h): memory, or a temporary file in
  // spill_dir read back one frame at a time (for long sequences).
  LayerStore::Backend retain = LayerStore::Backend::kMemory;
  std::string spill_dir;
  // Progress callback: (stage name, step, total steps).
  std::function<void(const std::string&, int, int)> progress;
};

struct VggtOutputs {
  TokenGrid grid;
  Tensor dino_patch_tokens;         // [S, h*w, C] (if keep_dino_tokens)
  std::map<int, Tensor> aggregated;  // layer -> [S, P, 2C] (frame | global)
  std::vector<Tensor> pose_enc_iterations;  // each [S, 9], activated
  Tensor pose_enc;                           // [S, 9]: t (3), quaternion xyzw (4), fov_h, fov_w
  Tensor depth, depth_conf;                  // [S, H, W]
  Tensor world_points, world_points_conf;    // [S, H, W, 3], [S, H, W]
  std::map<std::string, double> seconds;     // per stage
  std::map<std::string, int64_t> flops;      // per stage
  int64_t anchor_cache_bytes = 0;            // frame-streamed runs (vggt_stream.h)
};

// images: [S, 3, H, W] in [0, 1] (H, W multiples of the patch size).
VggtOutputs RunVggt(const VggtModel& model, const Tensor& images, const VggtRunOptions& options);

// Pieces exposed for tests and the benchmark.
// DINO patch tokens after the final norm: [S, h*w, C].
Tensor RunDino(const VggtModel& model, const Tensor& images);

// The aggregator's input [B*P, C] for frames `frame_ids` (their indices in the whole sequence:
// frame 0 takes the first camera/register slot, every other frame the second) from their patch
// tokens [B, h*w, C].
Tensor AggregatorTokens(const VggtModel& model, const Tensor& patch_tokens, const std::vector<int>& frame_ids);
// Runs the aggregator's frame and global blocks in place on x [B*P, C] (grid: B frames),
// `global_layout(layer)` giving each global layer's attention; the outputs of the layers in
// `keep` go to `store`; `after_layer(layer)` (may be empty) runs after each global block.
using GlobalLayoutFn = std::function<nn::AttentionLayout(int layer, const nn::Rope2d& rope, const int32_t* positions)>;
void RunAggregator(const VggtModel& model, const hunt::TokenGrid& grid, Tensor* x, const GlobalLayoutFn& global_layout,
                   const std::set<int>& keep, LayerStore* store, const std::function<void(int layer)>& after_layer);
// The aggregator layers a run keeps: `extra`, plus the last (camera head) and the DPT levels
// (depth and point heads) when those heads run.
std::set<int> LayersToKeep(const VggtConfig& config, std::set<int> extra, bool camera, bool depth, bool point);


}  // namespace gth::models
