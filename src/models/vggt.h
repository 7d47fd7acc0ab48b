// VGGT (facebookresearch/vggt) in our engine: the DINOv2 encoder with registers, the alternating
// frame/global aggregator, the camera head and the depth/point DPT heads.
// Spec: docs/vggt_arch.md; ref: vggt/models/{vggt,aggregator}.py, vggt/heads/*.py.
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
#include "hunt/token_grid.h"
#include "models/layer_store.h"
#include "models/vggt_config.h"
#include "nn/workspace.h"
#include "models/weights.h"
#include "nn/transformer.h"

namespace gth::models {

struct DinoWeights {
  Tensor patch_w, patch_b;  // [C, 3, p, p], [C]
  Tensor cls_token;         // [1, 1, C]
  Tensor pos_embed;         // [1, 1 + G*G, C]
  Tensor register_tokens;   // [1, R, C]
  std::vector<nn::BlockWeights> blocks;
  Tensor norm_w, norm_b;
};

struct CameraHeadWeights {
  Tensor empty_pose_tokens;  // [1, 1, 9]
  Tensor embed_pose_w, embed_pose_b;
  Tensor modulation_w, modulation_b;  // poseLN_modulation.1: [3D, D]
  std::vector<nn::BlockWeights> trunk;
  Tensor token_norm_w, token_norm_b;
  Tensor trunk_norm_w, trunk_norm_b;
  Tensor branch_fc1_w, branch_fc1_b, branch_fc2_w, branch_fc2_b;
};

struct Conv {
  Tensor w, b;  // b may be undefined
};

struct DptHeadWeights {
  Tensor norm_w, norm_b;
  Conv projects[4];
  Conv resize0, resize1, resize3;  // ConvTranspose x4, ConvTranspose x2, Conv stride 2
  Conv layer_rn[4];                // no bias
  struct Rcu {
    Conv conv1, conv2;
  };
  struct Fusion {
    bool has_rcu1 = true;
    Rcu rcu1, rcu2;
    Conv out_conv;
  } refinenet[4];  // refinenet1..4 at index 0..3
  Conv output_conv1, output_conv2a, output_conv2b;
};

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

// Chooses how global layer `layer` attends (a layout over the S*P tokens); called before each
// global block with the hidden state entering it ([S*P, C]).
using GlobalAttentionFn = std::function<nn::AttentionLayout(
    int layer, const TokenGrid& grid, const Tensor& hidden, const nn::BlockWeights& block,
    const nn::Rope2d& rope, const int32_t* positions)>;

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

// The DINOv2 encoder with registers, shared with Pi3 (its `encoder.*`): the key names under
// `prefix` are the same in both checkpoints (VGGT "aggregator.patch_embed.", Pi3 "encoder.").
// MegaLoc's backbone ("backbone.") is the same encoder without registers.
// `grid` is the side of the learned position-embedding grid (img_size / patch_size).
struct DinoShape {
  int64_t dim = 1024, mlp_hidden = 4096;
  int depth = 24, num_heads = 16, num_register_tokens = 4, patch_size = 14;
  int64_t grid = 37;
  // num_register_tokens = 0 binds no register_tokens tensor (MegaLoc's DINOv2 has none).
};
DinoWeights BindDino(WeightBinder* b, const std::string& prefix, const DinoShape& shape);
// How the encoder runs: heads, LayerNorm eps and the per-channel input normalisation.
struct DinoRunSpec {
  int num_heads = 16;
  float eps = 1e-6f;
  float mean[3] = {0.485f, 0.456f, 0.406f};  // ImageNet
  float std[3] = {0.229f, 0.224f, 0.225f};
  // DINOv2's interpolate_pos_encoding for grids other than the native square one: antialias =
  // true (VGGT, Pi3) resizes to (h, w) with antialiased bicubic (offset must be 0); antialias =
  // false is the original DINOv2's (MegaLoc's) scale-factor bicubic, scale (h + offset) / grid.
  double interpolate_offset = 0.0;
  bool interpolate_antialias = true;
};
// images [S, 3, H, W] in [0, 1] -> normalised patch tokens [S, h*w, C] (CLS and registers
// dropped). Patch size, grid and register count are taken from the weights' shapes.
// `cls_tokens` (may be null) receives the normalised CLS tokens [S, C].
Tensor RunDinoEncoder(const DinoWeights& d, const DinoRunSpec& spec, const Tensor& images,
                      Tensor* cls_tokens = nullptr);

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

// RoPE positions of every token of an alternating-attention grid (VGGT, Pi3): patch (row + 1,
// col + 1), special tokens (0, 0), the same in every frame; [num_tokens][2] = (y, x).
std::vector<int32_t> TokenPositions(const TokenGrid& grid);
// The aggregated tokens [P, 2C] of one frame at DPT level `level` (0..3).
using DptFrameInput = std::function<Tensor(int level, int64_t frame)>;
// DPT head -> [S, out_dim, H, W] before activation; frames are processed one at a time. Its maps
// live in `workspace` (a local one when null): pass the run's to reuse them across calls.
Tensor RunDptHead(const DptHeadWeights& w, const VggtConfig& config, const DptFrameInput& input,
                  const TokenGrid& grid, int64_t image_h, int64_t image_w, nn::Workspace* workspace = nullptr);
// Bytes of the DPT head's workspace for images of image_h x image_w (both heads share one).
int64_t DptWorkspaceBytes(const VggtConfig& config, int64_t image_h, int64_t image_w);

}  // namespace gth::models
