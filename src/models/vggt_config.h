// VGGT hyper-parameters. Defaults are VGGT-1B's. Read from a JSON file shaped like
// fixtures/vggt_1b.json (nested "dino", "aggregator", "camera_head", "dpt_head", ...), or from
// the Hugging Face facebook/VGGT-1B config.json (flat constructor kwargs: img_size, patch_size,
// embed_dim, enable_*). Widths (embedding sizes, MLP hidden sizes, depths, DPT channels) are then
// taken from the weight shapes by ResolveFromWeights, and cross-checked against the file's values.
#pragma once

#include <array>
#include <set>
#include <string>

#include "models/dino.h"

namespace gth::models {


struct VggtConfig {
  int patch_size = 14;
  int img_size = 518;  // sizes DINO's position-embedding grid (img_size / patch_size)^2

  DinoConfig dino;

  struct Aggregator {
    int embed_dim = 1024;
    int depth = 24;
    int num_heads = 16;
    int mlp_hidden = 4096;
    int num_register_tokens = 4;
    bool qk_norm = true;
    float rope_freq = 100.0f;
    float eps = 1e-5f;
  } aggregator;

  struct CameraHead {
    int dim_in = 2048;
    int trunk_depth = 4;
    int num_heads = 16;
    int mlp_hidden = 8192;
    int branch_hidden = 1024;  // pose_branch fc1 width (dim_in / 2)
    int iterations = 4;
  } camera_head;

  struct Dpt {
    int features = 256;
    std::array<int, 4> out_channels{256, 512, 1024, 1024};
    std::array<int, 4> layers{4, 11, 17, 23};  // aggregator outputs consumed
  } dpt;

  struct HeadOutput {
    int output_dim;
    std::string activation;
    std::string conf_activation;
  };
  HeadOutput depth_head{2, "exp", "expp1"};
  HeadOutput point_head{4, "inv_log", "expp1"};

  bool enable_camera = true;
  bool enable_depth = true;
  bool enable_point = true;

  // Parses a config file; unknown keys are ignored (logged at debug level). Throws gth::Error
  // naming the file on malformed JSON or bad values.
  static VggtConfig FromJsonFile(const std::string& path);
  static VggtConfig FromJsonText(const std::string& text, const std::string& label);
  // Takes widths and depths from the checkpoint's tensor shapes; a value the config file set
  // explicitly that disagrees with the weights is an error naming both.
  void ResolveFromWeights(const WeightSource& source);
  // Throws gth::Error on inconsistent values (heads not dividing widths, missing DPT layers...).
  void Check() const;

  int patch_start() const { return 1 + aggregator.num_register_tokens; }

  // Keys the config file set explicitly ("aggregator.depth", "embed_dim", ...).
  std::set<std::string> declared;
};

}  // namespace gth::models
