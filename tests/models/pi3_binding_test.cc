// Pi3 weight binding against the real checkpoint's key list (fixtures/pi3_keys.txt: 1210 tensors)
// and the configuration file; bad checkpoints and configs must be named in one line.
#include <gtest/gtest.h>

#include "core/check.h"
#include "models/pi3.h"
#include "models/weights.h"
#include "recording_source.h"
#include "test_util.h"

namespace gth::models {
namespace {

std::map<std::string, Shape> Keys() {
  return ParseKeyList(testing::DataPath("fixtures/pi3_keys.txt"));
}
Pi3Config FullConfig() {
  return Pi3Config::FromJsonFile(testing::DataPath("fixtures/pi3_full.json"));
}

std::string LoadError(const std::map<std::string, Shape>& shapes, const Pi3Config& config) {
  auto source = ShapeOnlySource(shapes, "model.safetensors");
  try {
    Pi3Model::Load(config, *source);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Pi3Binding, AcceptsExactlyThePi3Checkpoint) {
  const auto keys = Keys();
  ASSERT_EQ(keys.size(), 1210u);
  auto source = ShapeOnlySource(keys, "model.safetensors");
  const Pi3Model model = Pi3Model::Load(FullConfig(), *source);
  const Pi3Config& c = model.config();
  EXPECT_EQ(c.encoder.embed_dim, 1024);
  EXPECT_EQ(c.encoder.depth, 24);
  EXPECT_EQ(c.encoder.num_register_tokens, 4);
  EXPECT_EQ(c.img_size, 518);
  EXPECT_EQ(c.decoder.depth, 36);
  EXPECT_EQ(c.decoder.num_register_tokens, 5);
  EXPECT_EQ(c.num_global_layers(), 18);
  EXPECT_EQ(c.camera_decoder.out_dim, 512);
  EXPECT_EQ(c.camera_head.dim, 512);
  EXPECT_EQ(model.decoder().size(), 36u);
  // docs/pi3.md §6: 958,696,732 learnable values (+6 buffer values not counted).
  EXPECT_EQ(model.parameter_count(), 958696732);
  EXPECT_EQ(LoadError(keys, FullConfig()), "");
}

TEST(Pi3Binding, EveryCheckpointTensorIsBound) {
  const auto keys = Keys();
  auto source = ShapeOnlySource(keys, "model.safetensors");
  RecordingSource recording(*source);
  Pi3Model::Load(FullConfig(), recording);
  std::set<std::string> all;
  int64_t total = 0;
  for (const auto& [name, shape] : keys) {
    all.insert(name);
    if (recording.loaded().count(name)) total += ShapeNumel(shape);
  }
  EXPECT_EQ(recording.loaded(), all);
  // docs/pi3.md §6: 958,696,732 parameters + 6 buffer values.
  EXPECT_EQ(total, 958696738);
}

TEST(Pi3Binding, TheNormalisationBuffersMayBeAbsent) {
  auto keys = Keys();
  keys.erase("image_mean");
  keys.erase("image_std");
  EXPECT_EQ(LoadError(keys, FullConfig()), "");
  keys["image_std"] = {1, 3, 1, 1};  // one without the other
  EXPECT_NE(LoadError(keys, FullConfig()).find("missing tensor 'image_mean'"), std::string::npos);
}

TEST(Pi3Binding, RejectsRenamedMissingAndMisShapedTensors) {
  const auto keys = Keys();
  {
    auto k = keys;
    k.erase("decoder.17.attn.proj.bias");
    const std::string e = LoadError(k, FullConfig());
    EXPECT_NE(e.find("model.safetensors: weights do not match the model"), std::string::npos) << e;
    EXPECT_NE(e.find("missing tensor 'decoder.17.attn.proj.bias'"), std::string::npos) << e;
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  }
  {
    auto k = keys;
    k["camera_head.more_mlps.2.weight"] = {512, 500};
    const std::string e = LoadError(k, FullConfig());
    EXPECT_NE(e.find("'camera_head.more_mlps.2.weight' has shape [512, 500], expected [512, 512]"),
              std::string::npos)
        << e;
  }
  {
    auto k = keys;
    const Shape s = k.at("point_head.proj.bias");
    k.erase("point_head.proj.bias");
    k["point_head.proj.bias_renamed"] = s;
    const std::string e = LoadError(k, FullConfig());
    EXPECT_NE(e.find("missing tensor 'point_head.proj.bias'"), std::string::npos) << e;
    EXPECT_NE(e.find("unexpected tensor 'point_head.proj.bias_renamed'"), std::string::npos) << e;
  }
  {
    auto k = keys;
    k["decoder.3.ls1.extra"] = {1024};
    EXPECT_NE(LoadError(k, FullConfig()).find("unexpected tensor 'decoder.3.ls1.extra'"),
              std::string::npos);
  }
  {
    auto k = keys;  // a VGGT checkpoint is not a Pi3 one
    k.erase("encoder.cls_token");
    const std::string e = LoadError(k, FullConfig());
    EXPECT_NE(e.find("model.safetensors: missing tensor 'encoder.cls_token'"), std::string::npos)
        << e;
  }
}

TEST(Pi3Binding, ConfigThatContradictsTheWeightsIsNamed) {
  const Pi3Config tiny = Pi3Config::FromJsonFile(testing::DataPath("fixtures/pi3_tiny.json"));
  const std::string e = LoadError(Keys(), tiny);
  EXPECT_NE(
      e.find("model.safetensors: the config says encoder.embed_dim = 64 but the weights have 1024"),
      std::string::npos)
      << e;
}

TEST(Pi3Config, ParsesTheFullAndTinyConfigs) {
  const Pi3Config full = FullConfig();
  EXPECT_EQ(full.decoder.num_heads, 16);
  EXPECT_FLOAT_EQ(full.decoder.qk_norm_eps, 1e-5f);
  EXPECT_FLOAT_EQ(full.decoder.eps, 1e-6f);
  EXPECT_FLOAT_EQ(full.decoder.rope_freq, 100.0f);
  EXPECT_EQ(full.decoder.mlp_hidden, 4096);
  const Pi3Config tiny = Pi3Config::FromJsonFile(testing::DataPath("fixtures/pi3_tiny.json"));
  EXPECT_EQ(tiny.encoder.num_heads, 1);
  EXPECT_EQ(tiny.decoder.mlp_hidden, 256);
  EXPECT_EQ(tiny.camera_decoder.out_dim, 32);
  EXPECT_TRUE(tiny.declared.count("camera_head.dim"));
  // The Hugging Face config.json (constructor kwargs) of the released model.
  const Pi3Config hub =
      Pi3Config::FromJsonText(R"({"pos_type": "rope100", "decoder_size": "large"})", "config.json");
  EXPECT_FLOAT_EQ(hub.decoder.rope_freq, 100.0f);
  EXPECT_EQ(hub.decoder.depth, 36);
}

TEST(Pi3Config, BadConfigsNameTheFileAndTheProblem) {
  auto error = [](const std::string& text) {
    try {
      Pi3Config::FromJsonText(text, "cfg.json");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error("[1]").find("cfg.json: not a JSON object"), std::string::npos);
  EXPECT_NE(error(R"({"decoder_size": "small"})")
                .find("cfg.json: decoder_size \"small\" is not supported"),
            std::string::npos);
  EXPECT_NE(
      error(R"({"pos_type": "sincos"})").find("cfg.json: pos_type 'sincos' is not 'rope<base>'"),
      std::string::npos);
  EXPECT_NE(error(R"({"model": "vggt"})")
                .find("cfg.json: config is for model \"vggt\", expected \"pi3\""),
            std::string::npos);
  EXPECT_NE(error(R"({"model": "pi3", "decoder": {"depth": 35}})")
                .find("cfg.json: config: decoder.depth (35) must be even"),
            std::string::npos);
  EXPECT_NE(error(R"({"model": "pi3", "decoder": {"num_heads": 5}})").find("decoder.num_heads (5)"),
            std::string::npos);
  EXPECT_NE(error(R"({"model": "pi3", "camera_head": {"dim": 256}})")
                .find("camera_head.dim (256) must equal"),
            std::string::npos);
  EXPECT_NE(error(R"({"model": "pi3", "decoder": {"depth": "x"}})")
                .find("cfg.json: key 'decoder.depth' has the wrong type"),
            std::string::npos);
}

}  // namespace
}  // namespace gth::models
