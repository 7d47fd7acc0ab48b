// The feed-forward networks the pipeline can run (VGGT-1B, Pi3) behind one interface: load and
// bind the weights, and run one forward pass with GoToHunt's planner plugged into the global
// layers, returning per-frame predictions in the network's pixel convention.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/log.h"
#include "core/processes.h"
#include "core/tensor.h"
#include "hunt/plan.h"
#include "image/preprocess.h"
#include "models/layer_store.h"
#include "sfm/build_model.h"

namespace gth::sfm {

enum class NetworkKind { kVggt, kPi3 };
const char* NetworkName(NetworkKind kind);
// The network's global-attention layers, which the paper's layer indices count: 24 in VGGT, 18 in
// Pi3 (known before the weights are read, to check the token-selection options).
int GlobalLayerCount(NetworkKind kind);

class FrameCheckpoint;

// The network's input frames, preprocessed on demand: a streamed pass holds one batch at a time.
struct FrameSource {
  int64_t frames = 0, height = 0, width = 0;
  std::function<Tensor(const std::vector<int>& frames)> load;  // -> [B, 3, H, W] in [0, 1]
  Tensor All() const;
};

struct NetworkRunOptions {
  bool point_map = false;  // VGGT: run the point head too
  models::LayerStore::Backend retain = models::LayerStore::Backend::kMemory;
  std::string spill_dir;
  // Where each image sits in the input (Pi3: the intrinsics fit skips the padding).
  std::vector<image::ImageGeometry> geometry;
  // Set for the fallback frame descriptors: called with every frame's mean-pooled, unit DINO
  // patch tokens [S, C] (descriptors.h) before the first global layer, so that it can set the
  // planner's similarity.
  std::function<void(const Eigen::MatrixXf& descriptors)> on_dino_descriptors;
  // Frame streaming (models/frame_pass.h), used whenever the plan has one shared anchor set:
  // frames per batch of the frame pass (<= 0: all at once); false keeps the layer-major pass.
  bool stream = true;
  int batch = 1;
  // Streamed passes: every finished frame is saved here and frames already there are not run
  // again (resume); the ranks of an MPI job hand their frames to rank 0 through it. Null: in
  // memory.
  FrameCheckpoint* checkpoint = nullptr;
  // The ranks sharing the frame pass (null: this process alone); only rank 0 returns predictions.
  const Processes* processes = nullptr;
  std::function<void(int step, int total)> progress;
};

// How a forward pass ran.
struct NetworkRunStats {
  std::map<std::string, double> seconds;  // per stage
  std::string execution = "layer-major";  // or "streamed"
  int batch = 0;                          // frames per batch (streamed)
  int64_t anchor_cache_bytes = 0;         // streamed
  int ranks = 1;                          // processes in the frame pass
  int frames_resumed = 0;                 // read from the checkpoint instead of computed
  // Streamed: seconds of "anchor_pass", "broadcast" (of the anchor cache), "frame_pass" (on rank
  // 0, until every rank finished), "camera_head" (with gathering the frames).
  std::map<std::string, double> phase_seconds;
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
  // The peak of a frame-streamed pass of `options` (batches of `batch` frames), or nullopt when
  // this network or plan does not stream.
  virtual std::optional<int64_t> EstimateStreamedPeakBytes(int64_t frames, int64_t height, int64_t width,
                                                           const hunt::HuntOptions& options, int batch) const = 0;
  // `planner` chooses each global layer's attention.
  virtual FramePredictions Run(const FrameSource& frames, hunt::GlobalAttentionPlanner* planner, const NetworkRunOptions& options,
                               NetworkRunStats* stats, std::vector<Notice>* warnings) const = 0;
};

// Binds the weights (throws gth::Error naming the file and the tensors on any mismatch).
// `config` may be empty (the published model's defaults). bf16: the transformer's large products
// in bf16 (VGGT only).
std::unique_ptr<Network> LoadNetwork(NetworkKind kind, const std::string& weights, const std::string& config, bool bf16);

}  // namespace gth::sfm
