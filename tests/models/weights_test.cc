#include "models/weights.h"

#include <gtest/gtest.h>

#include "core/check.h"
#include "models/vggt.h"
#include "recording_source.h"
#include "test_util.h"

namespace gth::models {
namespace {

std::string LoadError(const std::map<std::string, Shape>& shapes, const VggtConfig& config) {
  auto source = ShapeOnlySource(shapes, "model.safetensors");
  try {
    VggtModel::Load(config, *source);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(VggtBinding, AcceptsExactlyTheVggt1bCheckpoint) {
  const auto keys = ParseKeyList(testing::DataPath("fixtures/vggt_1b_keys.txt"));
  ASSERT_EQ(keys.size(), 1797u);
  const VggtConfig config = VggtConfig::FromJsonFile(testing::DataPath("fixtures/vggt_1b.json"));
  auto source = ShapeOnlySource(keys, "model.safetensors");
  WeightBinder probe(*source);
  VggtModel model = VggtModel::Load(config, *source);
  EXPECT_EQ(model.config().aggregator.embed_dim, 1024);
  EXPECT_EQ(model.config().aggregator.depth, 24);
  EXPECT_EQ(model.config().dpt.out_channels[3], 1024);
  EXPECT_EQ(LoadError(keys, config), "");
}

TEST(VggtBinding, BindsEveryTensorButTheTrackHead) {
  const auto keys = ParseKeyList(testing::DataPath("fixtures/vggt_1b_keys.txt"));
  auto source = ShapeOnlySource(keys, "model.safetensors");
  VggtConfig config;
  config.ResolveFromWeights(*source);
  RecordingSource recording(*source);
  VggtModel::Load(config, recording);
  std::set<std::string> expected;
  int track = 0;
  for (const auto& [name, shape] : keys) {
    if (name.rfind("track_head.", 0) == 0)
      ++track;
    else
      expected.insert(name);
  }
  EXPECT_GT(track, 0);
  EXPECT_EQ(expected.size() + track, 1797u);
  // Every tensor but the track head's was bound, and nothing else was asked for.
  EXPECT_EQ(recording.loaded(), expected);
}

TEST(VggtBinding, RejectsRenamedMissingAndMisShapedTensors) {
  const auto keys = ParseKeyList(testing::DataPath("fixtures/vggt_1b_keys.txt"));
  const VggtConfig config = VggtConfig::FromJsonFile(testing::DataPath("fixtures/vggt_1b.json"));
  {
    auto k = keys;
    k.erase("aggregator.global_blocks.7.attn.proj.bias");
    std::string e = LoadError(k, config);
    EXPECT_NE(e.find("missing tensor 'aggregator.global_blocks.7.attn.proj.bias'"), std::string::npos) << e;
    EXPECT_NE(e.find("model.safetensors"), std::string::npos) << e;
  }
  {
    auto k = keys;
    k["aggregator.frame_blocks.3.mlp.fc1.weight"] = {4096, 1000};
    std::string e = LoadError(k, config);
    EXPECT_NE(e.find("'aggregator.frame_blocks.3.mlp.fc1.weight' has shape [4096, 1000], expected [4096, 1024]"),
              std::string::npos)
        << e;
  }
  {
    auto k = keys;
    Shape s = k.at("depth_head.scratch.output_conv1.bias");
    k.erase("depth_head.scratch.output_conv1.bias");
    k["depth_head.scratch.output_conv1.bias_renamed"] = s;
    std::string e = LoadError(k, config);
    EXPECT_NE(e.find("missing tensor 'depth_head.scratch.output_conv1.bias'"), std::string::npos) << e;
    EXPECT_NE(e.find("unexpected tensor 'depth_head.scratch.output_conv1.bias_renamed'"), std::string::npos) << e;
  }
}

TEST(VggtBinding, ConfigThatContradictsTheWeightsIsNamed) {
  const auto keys = ParseKeyList(testing::DataPath("fixtures/vggt_1b_keys.txt"));
  const VggtConfig tiny = VggtConfig::FromJsonFile(testing::DataPath("fixtures/vggt_tiny.json"));
  std::string e = LoadError(keys, tiny);
  EXPECT_NE(e.find("config and weights belong to different models"), std::string::npos) << e;
}

TEST(VggtConfig, HuggingFaceFlatConfigMeansVggt1b) {
  VggtConfig c = VggtConfig::FromJsonText(R"({"img_size": 518, "patch_size": 14, "embed_dim": 1024})", "config.json");
  EXPECT_EQ(c.aggregator.depth, 24);
  EXPECT_EQ(c.camera_head.dim_in, 2048);
  EXPECT_THROW(VggtConfig::FromJsonText("[1]", "config.json"), Error);
  EXPECT_THROW(VggtConfig::FromJsonText(R"({"model": "pi3"})", "config.json"), Error);
  EXPECT_THROW(VggtConfig::FromJsonText(R"({"aggregator": {"num_heads": 7}})", "config.json"), Error);
}

}  // namespace
}  // namespace gth::models
