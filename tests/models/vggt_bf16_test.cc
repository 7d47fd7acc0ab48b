// The optional bf16 path for the transformer's large products stays within a stated bound of the
// float32 reference on the tiny fixture model: max|bf16 - f32| <= 2e-2 * max|f32| per head output.
#include <gtest/gtest.h>

#include "core/safetensors.h"
#include "models/vggt.h"
#include "nn/linear_bf16.h"
#include "test_util.h"

namespace gth::models {
namespace {

constexpr double kBf16Bound = 2e-2;

// Parameters of the blocks' four large matrices, from the bf16 copies' sizes.
int64_t BlockMatrixParameters(const VggtModel& m) {
  int64_t n = 0;
  for (const auto* blocks : {&m.dino().blocks, &m.frame_blocks(), &m.global_blocks(), &m.camera_head().trunk})
    for (const nn::BlockWeights& w : *blocks)
      for (const nn::LinearBf16* l : {w.qkv_bf16.get(), w.proj_bf16.get(), w.fc1_bf16.get(), w.fc2_bf16.get()})
        n += l->in() * l->out();
  return n;
}

TEST(VggtBf16, HeadsWithinTheStatedBoundOfFloat32) {
  std::string why;
  if (!nn::Bf16MatmulSupported(&why)) GTEST_SKIP() << why;
  auto source = OpenSafetensorsSource(testing::DataPath("fixtures/vggt_tiny.safetensors"));
  const VggtConfig config = VggtConfig::FromJsonFile(testing::DataPath("fixtures/vggt_tiny.json"));
  VggtModel f32 = VggtModel::Load(config, *source);
  const VggtModel bf16 = VggtModel::Load(config, *source, /*bf16=*/true);
  // Held in bf16 only: the float32 matrices are released, the other tensors stay.
  for (const nn::BlockWeights& w : bf16.global_blocks()) {
    EXPECT_EQ(w.qkv_w.numel() + w.proj_w.numel() + w.fc1_w.numel() + w.fc2_w.numel(), 0);
    EXPECT_TRUE(w.qkv_bf16 && w.fc2_bf16);
    EXPECT_GT(w.norm1_w.numel(), 0);
  }
  EXPECT_EQ(bf16.weight_bytes(), 4 * f32.parameter_count() - 2 * BlockMatrixParameters(bf16));
  auto expected = SafetensorsFile::Open(testing::DataPath("fixtures/vggt_tiny_expected.safetensors"));
  Tensor images = expected.GetFloat("inputs/images");
  images = images.Reshape({images.dim(1), 3, images.dim(3), images.dim(4)});
  const VggtOutputs a = RunVggt(f32, images, {}), b = RunVggt(bf16, images, {});
  struct Case {
    const char* name;
    const Tensor& ours;
    const Tensor& ref;
  };
  for (const Case& c : {Case{"pose_enc", b.pose_enc, a.pose_enc}, Case{"depth", b.depth, a.depth},
                        Case{"depth_conf", b.depth_conf, a.depth_conf}, Case{"world_points", b.world_points, a.world_points},
                        Case{"world_points_conf", b.world_points_conf, a.world_points_conf}}) {
    const Difference d = Compare(c.ours, c.ref);
    EXPECT_LE(d.relative(), kBf16Bound) << c.name;
    EXPECT_GT(d.relative(), 0) << c.name << ": the bf16 path was not used";
    std::printf("bf16 vs f32 %-18s max|diff|/max|f32| = %.2e\n", c.name, d.relative());
  }
}

}  // namespace
}  // namespace gth::models
