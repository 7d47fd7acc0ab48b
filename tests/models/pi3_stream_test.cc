// The frame-streamed Pi3 (anchor pass, then the other frames in batches against the anchor
// cache) computes what the layer-major RunPi3 computes with the same shared-anchor plan: every
// output within 1e-5 relative, for batches of 1, 3 and all frames, on both selection runs of the
// fixture; and the official outputs within the fixture tolerance.
#include "models/pi3_stream.h"

#include <gtest/gtest.h>

#include <memory>

#include "core/fs.h"
#include "core/safetensors.h"
#include "hunt/plan.h"
#include "models/frame_rows.h"
#include "test_util.h"

namespace gth::models {
namespace {

constexpr double kStreamTolerance = 1e-5;

TEST(Pi3Stream, EqualsLayerMajorForEveryBatchSize) {
  auto source = OpenSafetensorsSource(testing::DataPath("fixtures/pi3_tiny.safetensors"));
  const Pi3Model model = Pi3Model::Load(Pi3Config::FromJsonFile(testing::DataPath("fixtures/pi3_tiny.json")), *source);
  const SafetensorsFile expected = SafetensorsFile::Open(testing::DataPath("fixtures/pi3_tiny_expected.safetensors"));
  Tensor images = expected.GetFloat("inputs/images");
  images = images.Reshape({images.dim(1), 3, images.dim(3), images.dim(4)});
  const Tensor cov = expected.GetFloat("inputs/covisibility");
  const Eigen::MatrixXf similarity =
      Eigen::Map<const Eigen::Matrix<float, -1, -1, Eigen::RowMajor>>(cov.data(), cov.dim(0), cov.dim(1));
  const nlohmann::json runs = nlohmann::json::parse(ReadTextFile(testing::DataPath("fixtures/pi3_tiny_runs.json")));
  const auto& dec = model.config().decoder;
  const int layers = model.config().num_global_layers();
  for (const std::string run : {"hunt_k3_s2", "hunt_k4_s3"}) {
    const hunt::HuntOptions options = hunt::HuntOptions::FromRunJson(runs.at(run), run);
    const std::optional<hunt::StreamPlan> plan = hunt::MakeStreamPlan(
        options, similarity, layers, Pi3Grid(model.config(), images.dim(0), images.dim(2), images.dim(3)));
    ASSERT_TRUE(plan.has_value()) << run;
    hunt::GlobalAttentionPlanner planner(options, similarity, layers, nn::BlockConfig{dec.num_heads, dec.eps, dec.qk_norm_eps});
    Pi3RunOptions ro;
    ro.keep_layers = {1, 17, 35};
    ro.global_attention = [&](int layer, const hunt::TokenGrid& g, const Tensor& x, const nn::BlockWeights& w,
                              const nn::Rope2d& rope, const int32_t* pos) { return planner.Plan(layer, g, x, w, rope, pos); };
    const Pi3Outputs ref = RunPi3(model, images, ro);
    for (int batch : {1, 3, 0}) {
      Pi3StreamOptions so;
      so.keep_layers = ro.keep_layers;
      FramePassOptions pass;
      pass.batch = batch;
      const Pi3Outputs got = RunPi3Streamed(model, images, *plan, so, pass);
      const std::string what = run + " batch " + std::to_string(batch);
      EXPECT_TRUE(testing::TensorNear(got.local_points, ref.local_points, kStreamTolerance)) << what;
      EXPECT_TRUE(testing::TensorNear(got.points, ref.points, kStreamTolerance)) << what;
      EXPECT_TRUE(testing::TensorNear(got.conf, ref.conf, kStreamTolerance)) << what;
      EXPECT_TRUE(testing::TensorNear(got.camera_poses, ref.camera_poses, kStreamTolerance)) << what;
      for (const auto& [layer, t] : ref.decoder_layers)
        EXPECT_TRUE(testing::TensorNear(got.decoder_layers.at(layer), t, kStreamTolerance)) << what << " layer " << layer;
      if (batch == 3) {  // and the official outputs
        EXPECT_TRUE(testing::TensorNear(got.points, expected.GetFloat(run + "/points").Reshape(got.points.shape()), 1e-4));
        EXPECT_TRUE(testing::TensorNear(
            got.camera_poses, expected.GetFloat(run + "/camera_poses").Reshape(got.camera_poses.shape()), 1e-4));
      }
    }
    Pi3Streamer streamer(model, *plan, images.dim(2), images.dim(3), {});
    streamer.RunAnchors(GatherFrames(images, plan->anchors));
    EXPECT_EQ(TotalBytes(streamer.anchor_cache()), Pi3AnchorCacheBytes(model.config(), *plan, images.dim(2), images.dim(3)));
    EXPECT_GT(TotalBytes(streamer.anchor_cache()), 0);
  }
}

}  // namespace
}  // namespace gth::models
