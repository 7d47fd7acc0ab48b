// Pi3 hyper-parameters and their reader (models/config_reader.h).
#pragma once

#include <set>
#include <string>

#include "models/dino.h"

namespace gth::models {


// Pi3 hyper-parameters. Defaults are the released Pi3's (pi3_full.json). Read from a JSON file
// shaped like fixtures/pi3_full.json ("encoder", "decoder", "point_decoder", "conf_decoder",
// "camera_decoder", "camera_head"); widths and depths are then taken from the weight shapes by
// ResolveFromWeights and cross-checked against the values the file states.
struct Pi3Config {
  int patch_size = 14;
  int img_size = 518;  // sizes the encoder's position-embedding grid (img_size / patch_size)^2

  DinoConfig encoder;

  struct Decoder {
    int embed_dim = 1024;
    int depth = 36;  // even: blocks alternate frame (even index) / global (odd index)
    int num_heads = 16;
    int mlp_hidden = 4096;
    int num_register_tokens = 5;
    bool qk_norm = true;
    float qk_norm_eps =
        1e-5f;  // PyTorch's LayerNorm default: the block's norm_layer is not forwarded
    float rope_freq = 100.0f;
    float eps = 1e-6f;
  } decoder;

  // One `TransformerDecoder`: projects (2C -> embed_dim), `depth` blocks without QK-norm and
  // without LayerScale, linear_out (embed_dim -> out_dim).
  struct HeadDecoder {
    int embed_dim = 1024;
    int depth = 5;
    int num_heads = 16;
    int mlp_hidden = 4096;
    int out_dim = 1024;
    float eps = 1e-6f;
  };
  HeadDecoder point_decoder;
  HeadDecoder conf_decoder;
  HeadDecoder camera_decoder{1024, 5, 16, 4096, 512, 1e-6f};

  struct CameraHead {
    int dim = 512;
  } camera_head;

  // Global-attention layers: decoder.depth / 2; global layer g is decoder block 2g + 1.
  int num_global_layers() const { return decoder.depth / 2; }
  static int DecoderLayerOfGlobal(int g) { return 2 * g + 1; }
  int patch_start() const { return decoder.num_register_tokens; }

  // Parses a config file; unknown keys are ignored (logged at debug level). Throws gth::Error
  // naming the file on malformed JSON, a "model" other than "pi3", or bad values.
  static Pi3Config FromJsonFile(const std::string& path);
  static Pi3Config FromJsonText(const std::string& text, const std::string& label);
  // Widths and depths from the checkpoint's tensor shapes; a value the config file set explicitly
  // that disagrees with the weights is an error naming both.
  void ResolveFromWeights(const WeightSource& source);
  // Throws gth::Error on inconsistent values (heads not dividing widths, odd decoder depth...).
  void Check() const;

  // Keys the config file set explicitly ("decoder.depth", "camera_head.dim", ...).
  std::set<std::string> declared;
};

}  // namespace gth::models
