// The feed-forward networks the pipeline can run (VGGT-1B, Pi3) behind one interface: load and
// bind the weights, and run one forward pass with GoToHunt's planner plugged into the global
// layers, returning per-frame predictions in the network's pixel convention.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/tensor.h"
#include "hunt/plan.h"
#include "image/preprocess.h"
#include "models/layer_store.h"
#include "sfm/build_model.h"

namespace gth::sfm {

enum class NetworkKind { kVggt, kPi3 };
const char* NetworkName(NetworkKind kind);

struct NetworkRunOptions {
  bool point_map = false;  // VGGT: run the point head too
  models::LayerStore::Backend retain = models::LayerStore::Backend::kMemory;
  std::string spill_dir;
  // Where each image sits in the input (Pi3: the intrinsics fit skips the padding).
  std::vector<image::ImageGeometry> geometry;
  // Called with the encoder's patch tokens [S, h*w, C] (fallback frame descriptors).
  std::function<void(const Tensor&)> on_patch_tokens;
  std::function<void(int step, int total)> progress;
};

class Network {
 public:
  virtual ~Network() = default;
  virtual NetworkKind kind() const = 0;
  virtual int global_layers() const = 0;
  // Configuration of the global blocks (for the planner's probes).
  virtual nn::BlockConfig block_config() const = 0;
  virtual int64_t parameter_count() const = 0;
  // Whether NetworkRunOptions::retain = kDisk changes anything (VGGT; Pi3 holds its two layers).
  virtual bool can_retain_on_disk() const = 0;
  // Bytes of the layers the heads read (what kDisk writes to its temporary file).
  virtual int64_t RetainedBytes(int64_t frames, int64_t height, int64_t width) const = 0;
  virtual int64_t EstimatePeakBytes(int64_t frames, int64_t height, int64_t width, int64_t kv_rows,
                                    bool retained_on_disk) const = 0;
  // images [S, 3, H, W] in [0, 1]; `planner` chooses each global layer's attention.
  virtual FramePredictions Run(const Tensor& images, hunt::GlobalAttentionPlanner* planner, const NetworkRunOptions& options,
                               std::map<std::string, double>* seconds, std::vector<std::string>* warnings) const = 0;
};

// Binds the weights (throws gth::Error naming the file and the tensors on any mismatch).
// `config` may be empty (the published model's defaults). bf16: the transformer's large products
// in bf16 (VGGT only).
std::unique_ptr<Network> LoadNetwork(NetworkKind kind, const std::string& weights, const std::string& config, bool bf16);

}  // namespace gth::sfm
