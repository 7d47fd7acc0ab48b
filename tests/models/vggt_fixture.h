// A VGGT parity fixture ("vggt_tiny", "vggt_mh" in tests/data/fixtures/) loaded for the tests:
// the model, the official outputs, the inputs, the similarity and the runs, and the planner-driven
// layer-major run of a runs-JSON entry.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "core/fs.h"
#include "core/safetensors.h"
#include "hunt/plan.h"
#include "models/vggt.h"
#include "test_util.h"

namespace gth::models {

struct VggtFixture {
  explicit VggtFixture(const std::string& name) {
    const std::string base = gth::testing::DataPath("fixtures/" + name);
    source = OpenSafetensorsSource(base + ".safetensors");
    model = std::make_unique<VggtModel>(VggtModel::Load(VggtConfig::FromJsonFile(base + ".json"), *source));
    expected = std::make_unique<SafetensorsFile>(SafetensorsFile::Open(base + "_expected.safetensors"));
    const Tensor im = expected->GetFloat("inputs/images");
    images = im.Reshape({im.dim(1), 3, im.dim(3), im.dim(4)});
    const Tensor cov = expected->GetFloat("inputs/covisibility");
    similarity = Eigen::Map<const Eigen::Matrix<float, -1, -1, Eigen::RowMajor>>(cov.data(), cov.dim(0), cov.dim(1));
    runs = nlohmann::json::parse(ReadTextFile(base + "_runs.json"));
  }
  hunt::TokenGrid Grid() const {
    hunt::TokenGrid g;
    g.frames = images.dim(0);
    g.patch_h = images.dim(2) / model->config().patch_size;
    g.patch_w = images.dim(3) / model->config().patch_size;
    g.patch_start = model->config().patch_start();
    return g;
  }
  // RunVggt with the planner of `options` choosing every global layer; *neighbors (may be null)
  // receives the planner's anchors.
  VggtOutputs LayerMajor(const hunt::HuntOptions& options, VggtRunOptions ro = {},
                         hunt::FrameNeighbors* neighbors = nullptr) const {
    const auto& agg = model->config().aggregator;
    hunt::GlobalAttentionPlanner planner(options, similarity, agg.depth, nn::BlockConfig{agg.num_heads, agg.eps, agg.eps});
    ro.global_attention = [&](int layer, const hunt::TokenGrid& g, const Tensor& x, const nn::BlockWeights& w,
                              const nn::Rope2d& rope, const int32_t* pos) { return planner.Plan(layer, g, x, w, rope, pos); };
    VggtOutputs out = RunVggt(*model, images, ro);
    if (neighbors) *neighbors = planner.neighbors();
    return out;
  }
  Tensor Ref(const std::string& key, const Shape& shape) const { return expected->GetFloat(key).Reshape(shape); }

  std::unique_ptr<WeightSource> source;
  std::unique_ptr<VggtModel> model;
  std::unique_ptr<SafetensorsFile> expected;
  Tensor images;
  Eigen::MatrixXf similarity;
  nlohmann::json runs;
};

}  // namespace gth::models
