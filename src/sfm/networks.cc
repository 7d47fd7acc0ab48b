#include "sfm/networks.h"

#include "core/check.h"
#include "models/pi3.h"
#include "models/vggt.h"
#include "models/vggt_memory.h"
#include "models/vggt_stream.h"
#include "sfm/descriptors.h"
#include "sfm/cameras.h"
#include "sfm/pi3_predictions.h"

namespace gth::sfm {

const char* NetworkName(NetworkKind kind) { return kind == NetworkKind::kVggt ? "vggt" : "pi3"; }

namespace {

// The DINO fallback needs every frame's descriptor before the anchors are known: in a streamed
// pass the encoder runs over the frames in chunks first, keeping only the pooled descriptors
// (memory stays flat), and runs again per batch in the frame pass.
Eigen::MatrixXf ChunkedDinoDescriptors(const models::VggtModel& model, const Tensor& images) {
  constexpr int64_t kChunk = 8;
  const int64_t s = images.dim(0), per = images.numel() / s;
  Eigen::MatrixXf out;
  for (int64_t f0 = 0; f0 < s; f0 += kChunk) {
    const int64_t n = std::min(kChunk, s - f0);
    Tensor chunk = Tensor::Empty({n, images.dim(1), images.dim(2), images.dim(3)});
    std::copy(images.data() + f0 * per, images.data() + (f0 + n) * per, chunk.data());
    const Eigen::MatrixXf d = PooledDescriptors(models::RunDino(model, chunk));
    if (out.size() == 0) out.resize(s, d.cols());
    out.middleRows(f0, n) = d;
  }
  return out;
}

class VggtNetwork : public Network {
 public:
  VggtNetwork(const std::string& weights, const std::string& config, bool bf16)
      : source_(models::OpenSafetensorsSource(weights)),
        model_(models::VggtModel::Load(config.empty() ? models::VggtConfig() : models::VggtConfig::FromJsonFile(config),
                                       *source_)) {
    if (bf16) model_.UseBf16Matmuls();
  }
  NetworkKind kind() const override { return NetworkKind::kVggt; }
  int global_layers() const override { return model_.config().aggregator.depth; }
  nn::BlockConfig block_config() const override {
    const auto& a = model_.config().aggregator;
    return nn::BlockConfig{a.num_heads, a.eps, a.eps};
  }
  int64_t parameter_count() const override { return model_.parameter_count(); }
  bool can_retain_on_disk() const override { return true; }
  std::optional<int64_t> EstimateStreamedPeakBytes(int64_t s, int64_t h, int64_t w, const hunt::HuntOptions& options,
                                                   int batch) const override {
    const std::optional<hunt::StreamPlan> plan = hunt::MakeStreamPlan(
        options, Eigen::MatrixXf::Ones(s, s), model_.config().aggregator.depth, Grid(s, h, w));
    if (!plan) return std::nullopt;
    return models::EstimateVggtStreamedMemory(model_.config(), s, static_cast<int64_t>(plan->anchors.size()), batch, h,
                                              w, models::AnchorCacheBytes(model_.config(), *plan, h, w),
                                              parameter_count() * 4 + model_.bf16_bytes());
  }
  int64_t RetainedBytes(int64_t s, int64_t h, int64_t w) const override {
    return models::VggtRetainedBytes(model_.config(), s, h, w);
  }
  int64_t EstimatePeakBytes(int64_t s, int64_t h, int64_t w, int64_t kv_rows, bool disk) const override {
    return models::EstimateVggtMemory(model_.config(), s, h, w, kv_rows, 0,
                                      parameter_count() * 4 + model_.bf16_bytes(), disk)
        .total;
  }
  FramePredictions Run(const Tensor& images, hunt::GlobalAttentionPlanner* planner, const NetworkRunOptions& o,
                       NetworkRunStats* stats, std::vector<std::string>* warnings) const override {
    const std::optional<hunt::StreamPlan> plan = o.stream ? StreamPlanFor(images, planner, o) : std::nullopt;
    models::VggtOutputs pred;
    if (plan) {
      models::VggtStreamOptions so;
      so.batch = o.stream_batch;
      so.run_point = o.point_map;
      if (o.progress) so.progress = [&](const std::string& phase, int done, int) {
        // Frames done of all frames: the anchors first, then the others.
        const int anchors = static_cast<int>(plan->anchors.size());
        o.progress(phase == "anchors" ? done : anchors + done, static_cast<int>(images.dim(0)));
      };
      pred = models::RunVggtStreamed(model_, images, *plan, so);
      planner->RecordStream(*plan, pred.grid);
      stats->execution = "streamed";
      stats->batch = o.stream_batch > 0 ? o.stream_batch : static_cast<int>(images.dim(0) - plan->anchors.size());
      stats->anchor_cache_bytes = pred.anchor_cache_bytes;
    } else {
      models::VggtRunOptions run;
      run.run_point = o.point_map;
      run.retain = o.retain;
      run.spill_dir = o.spill_dir;
      if (o.on_dino_descriptors && planner->similarity().size() == 0)
        run.on_patch_tokens = [&](const Tensor& tokens) { o.on_dino_descriptors(PooledDescriptors(tokens)); };
      run.global_attention = [planner](int layer, const hunt::TokenGrid& g, const Tensor& x, const nn::BlockWeights& bw,
                                       const nn::Rope2d& rope, const int32_t* pos) {
        return planner->Plan(layer, g, x, bw, rope, pos);
      };
      if (o.progress) run.progress = [&](const std::string&, int step, int total) { o.progress(step, total); };
      pred = models::RunVggt(model_, images, run);
    }
    stats->seconds = pred.seconds;
    FramePredictions fp;
    fp.width = static_cast<int>(images.dim(3));
    fp.height = static_cast<int>(images.dim(2));
    fp.cameras = DecodePoseEncoding(pred.pose_enc, fp.width, fp.height, warnings);
    fp.depth = pred.depth;
    fp.depth_conf = pred.depth_conf;
    fp.world_points = pred.world_points;
    fp.points_conf = pred.world_points_conf;
    return fp;
  }

 private:
  // The stream plan when the planner's options allow one (computing the DINO descriptors first
  // when they are the frames' descriptors); nullopt: layer-major.
  std::optional<hunt::StreamPlan> StreamPlanFor(const Tensor& images, hunt::GlobalAttentionPlanner* planner,
                                                const NetworkRunOptions& o) const {
    const hunt::TokenGrid grid = Grid(images.dim(0), images.dim(2), images.dim(3));
    const int layers = model_.config().aggregator.depth;
    // Everything but the anchors' being shared is known before the descriptors.
    const Eigen::MatrixXf all_alike = Eigen::MatrixXf::Ones(grid.frames, grid.frames);
    if (!hunt::MakeStreamPlan(planner->options(), all_alike, layers, grid)) return std::nullopt;
    if (o.on_dino_descriptors && planner->similarity().size() == 0)
      o.on_dino_descriptors(ChunkedDinoDescriptors(model_, images));
    return hunt::MakeStreamPlan(planner->options(), planner->similarity(), layers, grid);
  }

  hunt::TokenGrid Grid(int64_t frames, int64_t h, int64_t w) const {
    hunt::TokenGrid grid;
    grid.frames = frames;
    grid.patch_h = h / model_.config().patch_size;
    grid.patch_w = w / model_.config().patch_size;
    grid.patch_start = model_.config().patch_start();
    return grid;
  }

  std::unique_ptr<models::WeightSource> source_;
  models::VggtModel model_;
};

class Pi3Network : public Network {
 public:
  Pi3Network(const std::string& weights, const std::string& config, bool bf16)
      : source_(models::OpenSafetensorsSource(weights)),
        model_(models::Pi3Model::Load(config.empty() ? models::Pi3Config() : models::Pi3Config::FromJsonFile(config),
                                      *source_)) {
    GTH_USER_CHECK(!bf16) << "--bf16 is implemented for VGGT only";
  }
  NetworkKind kind() const override { return NetworkKind::kPi3; }
  int global_layers() const override { return model_.config().num_global_layers(); }
  nn::BlockConfig block_config() const override {
    const auto& d = model_.config().decoder;
    return nn::BlockConfig{d.num_heads, d.eps, d.qk_norm_eps};
  }
  int64_t parameter_count() const override { return model_.parameter_count(); }
  bool can_retain_on_disk() const override { return false; }
  std::optional<int64_t> EstimateStreamedPeakBytes(int64_t, int64_t, int64_t, const hunt::HuntOptions&,
                                                   int) const override {
    return std::nullopt;  // Pi3 runs layer-major
  }
  int64_t RetainedBytes(int64_t, int64_t, int64_t) const override { return 0; }
  int64_t EstimatePeakBytes(int64_t s, int64_t h, int64_t w, int64_t kv_rows, bool disk) const override {
    // Pi3 keeps two decoder layers of width C (VGGT: four of 2C), so VGGT's estimate at Pi3's
    // parameter count is an upper bound.
    return models::EstimateVggtMemory(models::VggtConfig(), s, h, w, kv_rows, 0, parameter_count() * 4, false).total;
  }
  FramePredictions Run(const Tensor& images, hunt::GlobalAttentionPlanner* planner, const NetworkRunOptions& o,
                       NetworkRunStats* stats, std::vector<std::string>* warnings) const override {
    models::Pi3RunOptions run;  // layer-major: Pi3 is not streamed yet
    if (o.on_dino_descriptors)
      run.on_patch_tokens = [&](const Tensor& tokens) { o.on_dino_descriptors(PooledDescriptors(tokens)); };
    run.global_attention = [planner](int layer, const hunt::TokenGrid& g, const Tensor& x, const nn::BlockWeights& bw,
                                     const nn::Rope2d& rope, const int32_t* pos) {
      return planner->Plan(layer, g, x, bw, rope, pos);
    };
    if (o.progress) run.progress = [&](const std::string&, int step, int total) { o.progress(step, total); };
    models::Pi3Outputs pred = models::RunPi3(model_, images, run);
    stats->seconds = pred.seconds;
    Pi3ConversionOptions conversion;
    conversion.content = o.geometry;
    return Pi3ToFramePredictions(pred, conversion, warnings);
  }

 private:
  std::unique_ptr<models::WeightSource> source_;
  models::Pi3Model model_;
};

}  // namespace

std::unique_ptr<Network> LoadNetwork(NetworkKind kind, const std::string& weights, const std::string& config, bool bf16) {
  if (kind == NetworkKind::kPi3) return std::make_unique<Pi3Network>(weights, config, bf16);
  return std::make_unique<VggtNetwork>(weights, config, bf16);
}

}  // namespace gth::sfm
