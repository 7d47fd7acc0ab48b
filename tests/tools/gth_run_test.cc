// gth-run on the fixture inputs writes every run's outputs under the fixture key names.
#include <gtest/gtest.h>

#include "core/fs.h"
#include "core/safetensors.h"
#include "test_util.h"

namespace gth {
namespace {

// With --diagnostics every run is layer-major; without, the runs with one shared anchor set are
// frame-streamed (as gth-sfm runs them): both give the official outputs.
TEST(GthRun, WritesEveryRunUnderTheFixtureKeys) {
  for (bool diagnostics : {true, false}) {
    TempDirectory tmp;
    const std::string out = (tmp.path() / "o.safetensors").string();
    const std::string f = testing::DataPath("fixtures/");
    std::string log;
    ASSERT_EQ(testing::RunCommand(testing::BinPath("gth-run") + " --config " + f + "vggt_tiny.json --weights " + f +
                                      "vggt_tiny.safetensors --inputs " + f + "vggt_tiny_expected.safetensors --runs " +
                                      f + "vggt_tiny_runs.json --layers 0,2,9 --threads 2 --output " + out +
                                      (diagnostics ? " --diagnostics " + (tmp.path() / "diag").string() : ""),
                                  &log),
              0)
        << log;
    EXPECT_EQ(log.find("frame-streamed") != std::string::npos, !diagnostics) << log;
    auto ours = SafetensorsFile::Open(out);
    auto ref = SafetensorsFile::Open(f + "vggt_tiny_expected.safetensors");
    int compared = 0;
    for (const TensorInfo& t : ref.tensors()) {
      if (t.name.rfind("inputs/", 0) == 0) continue;
      ASSERT_TRUE(ours.Has(t.name)) << t.name;
      EXPECT_EQ(ours.Info(t.name).shape, t.shape) << t.name;
      if (t.dtype == DType::kI64) {
        EXPECT_EQ(ours.GetInt64(t.name), ref.GetInt64(t.name)) << t.name;
      } else {
        EXPECT_TRUE(testing::TensorNear(ours.GetFloat(t.name), ref.GetFloat(t.name), 1e-4)) << t.name;
      }
      ++compared;
    }
    EXPECT_EQ(compared, 5 * 14 - 1);  // 5 runs x 14 keys, the dense run has no frame_neighbors
    for (const char* ext : {".csv", ".json", ".svg"}) {
      EXPECT_EQ(std::filesystem::exists(tmp.path() / "diag" / (std::string("hunt_k3_s2_attention") + ext)), diagnostics);
    }
  }
}

TEST(GthRun, BadInputsAreNamed) {
  std::string log;
  const std::string f = testing::DataPath("fixtures/");
  EXPECT_NE(testing::RunCommand(testing::BinPath("gth-run") + " --config " + f + "vggt_tiny.json --weights " + f +
                                    "vggt_tiny.safetensors --inputs " + f + "dtypes.safetensors --output /tmp/x.safetensors",
                                &log),
            0);
  EXPECT_NE(log.find("no tensor named 'inputs/images'"), std::string::npos) << log;
}

}  // namespace
}  // namespace gth
