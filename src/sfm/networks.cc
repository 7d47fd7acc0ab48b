#include "sfm/networks.h"

#include "core/check.h"
#include "models/pi3.h"
#include "models/vggt.h"
#include "models/vggt_memory.h"
#include "sfm/cameras.h"
#include "sfm/pi3_predictions.h"

namespace gth::sfm {

const char* NetworkName(NetworkKind kind) { return kind == NetworkKind::kVggt ? "vggt" : "pi3"; }

namespace {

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
  int64_t RetainedBytes(int64_t s, int64_t h, int64_t w) const override {
    return models::VggtRetainedBytes(model_.config(), s, h, w);
  }
  int64_t EstimatePeakBytes(int64_t s, int64_t h, int64_t w, int64_t kv_rows, bool disk) const override {
    return models::EstimateVggtMemory(model_.config(), s, h, w, kv_rows, 0,
                                      parameter_count() * 4 + model_.bf16_bytes(), disk)
        .total;
  }
  FramePredictions Run(const Tensor& images, hunt::GlobalAttentionPlanner* planner, const NetworkRunOptions& o,
                       std::map<std::string, double>* seconds, std::vector<std::string>* warnings) const override {
    models::VggtRunOptions run;
    run.run_point = o.point_map;
    run.retain = o.retain;
    run.spill_dir = o.spill_dir;
    run.on_patch_tokens = o.on_patch_tokens;
    run.global_attention = [planner](int layer, const hunt::TokenGrid& g, const Tensor& x, const nn::BlockWeights& bw,
                                     const nn::Rope2d& rope, const int32_t* pos) {
      return planner->Plan(layer, g, x, bw, rope, pos);
    };
    if (o.progress) run.progress = [&](const std::string&, int step, int total) { o.progress(step, total); };
    models::VggtOutputs pred = models::RunVggt(model_, images, run);
    *seconds = pred.seconds;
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
  int64_t RetainedBytes(int64_t, int64_t, int64_t) const override { return 0; }
  int64_t EstimatePeakBytes(int64_t s, int64_t h, int64_t w, int64_t kv_rows, bool disk) const override {
    // Pi3 keeps two decoder layers of width C (VGGT: four of 2C), so VGGT's estimate at Pi3's
    // parameter count is an upper bound.
    return models::EstimateVggtMemory(models::VggtConfig(), s, h, w, kv_rows, 0, parameter_count() * 4, false).total;
  }
  FramePredictions Run(const Tensor& images, hunt::GlobalAttentionPlanner* planner, const NetworkRunOptions& o,
                       std::map<std::string, double>* seconds, std::vector<std::string>* warnings) const override {
    models::Pi3RunOptions run;
    run.on_patch_tokens = o.on_patch_tokens;
    run.global_attention = [planner](int layer, const hunt::TokenGrid& g, const Tensor& x, const nn::BlockWeights& bw,
                                     const nn::Rope2d& rope, const int32_t* pos) {
      return planner->Plan(layer, g, x, bw, rope, pos);
    };
    if (o.progress) run.progress = [&](const std::string&, int step, int total) { o.progress(step, total); };
    models::Pi3Outputs pred = models::RunPi3(model_, images, run);
    *seconds = pred.seconds;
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
