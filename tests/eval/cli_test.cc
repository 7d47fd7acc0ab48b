// gth-eval and gth-compare as programs: help, error messages and exit codes, JSON output.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/fs.h"
#include "core/safetensors.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace {

using gth::testing::BinPath;
using gth::testing::DataPath;
using gth::testing::RunCommand;

TEST(GthEvalCliTest, HelpDocumentsEveryFlag) {
  std::string out;
  ASSERT_EQ(RunCommand(BinPath("gth-eval") + " --help", &out), 0);
  for (const char* flag : {"--gt",           "--pred",     "--dataset",       "--kf-every",
                           "--max-frames",   "--no-align", "--no-scale",      "--rpe-delta",
                           "--no-normalize", "--no-icp",   "--icp-threshold", "--icp-iterations",
                           "--knn",          "--crop",     "--align",         "--max-depth",
                           "--no-max-depth", "--json",     "--quiet",         "--help"}) {
    EXPECT_NE(out.find(flag), std::string::npos) << flag;
  }
  ASSERT_EQ(RunCommand(BinPath("gth-compare") + " --help", &out), 0);
  for (const char* flag :
       {"--output", "--gt", "--weights", "--config", "--gth-sfm", "--skip-gth-sfm", "--colmap",
        "--matcher", "--camera-model", "--no-single-camera", "--threads", "--skip-colmap",
        "--stage-timeout", "--workspace", "--keep-workspace", "--title", "--overwrite", "--quiet",
        "--help"}) {
    EXPECT_NE(out.find(flag), std::string::npos) << flag;
  }
}

TEST(GthEvalCliTest, ErrorsAreOneLineAndNonZero) {
  std::string out;
  // Files and data: 1.
  EXPECT_EQ(RunCommand(BinPath("gth-eval") + " poses --gt /nonexistent --pred /nonexistent", &out),
            1);
  EXPECT_EQ(out.rfind("gth-eval: error: ", 0), 0u) << out;
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
  EXPECT_EQ(RunCommand(BinPath("gth-compare") + " /nonexistent -o /tmp/x", &out), 1);
  EXPECT_NE(out.find("/nonexistent: image folder not found"), std::string::npos) << out;
  // The command line: 2, the message naming the command typed.
  EXPECT_EQ(RunCommand(BinPath("gth-eval") + " frobnicate", &out), 2);
  EXPECT_NE(out.find("not expected: frobnicate"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(BinPath("gth-eval"), &out), 2);
  EXPECT_NE(out.find("a command (poses, points, depth) is required"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(BinPath("gth-eval") + " poses --gt a --pred b --bogus", &out), 2);
  EXPECT_EQ(out.rfind("gth-eval poses: error: ", 0), 0u) << out;
  EXPECT_NE(out.find("not expected: --bogus"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(BinPath("gth-eval") + " depth --gt a --gt b --pred c", &out), 2);
  EXPECT_NE(out.find("--gt and --pred: given 2 and 1 times"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(BinPath("gth-compare"), &out), 2);
  EXPECT_EQ(out.rfind("gth-compare: error: ", 0), 0u) << out;
}

TEST(GthEvalCliTest, PosesJsonMatchesTheRecordedBaseline) {
  gth::TempDirectory tmp;
  const std::string dir = DataPath("eval/templeSparseRing/");
  const std::string json = (tmp.path() / "poses.json").string();
  std::string out;
  ASSERT_EQ(RunCommand(BinPath("gth-eval") + " poses --gt " + dir + "gt --pred " + dir +
                           "colmap_baseline --json " + json,
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("RPE-rot RMSE [paper protocol]"), std::string::npos);
  nlohmann::json j = nlohmann::json::parse(gth::ReadTextFile(json));
  EXPECT_EQ(j["images_registered"], 13);
  EXPECT_NEAR(j["trajectory"]["ate_rmse"].get<double>(), 0.0030041243461837596, 1e-9);
  EXPECT_EQ(j["pairs_detail"].size(), 120u);
}

TEST(GthEvalCliTest, DepthFromSafetensors) {
  // GT {1, 2, 4, 8} and a prediction at half the scale: median scale 2, all errors 0; a second
  // sequence with prediction {1, 1} for GT {1, 3}: s = 2 -> AbsRel (1 + 1/3) / 2 = 2/3.
  gth::TempDirectory tmp;
  auto write = [&](const std::string& name, std::vector<float> v, int64_t w) {
    gth::Tensor t({1, 1, w});
    for (int64_t i = 0; i < w; ++i) t[i] = v[i];
    gth::SafetensorsWriter wr;
    wr.Add("depth", t);
    wr.Write((tmp.path() / name).string());
    return (tmp.path() / name).string();
  };
  const std::string g1 = write("g1.safetensors", {1, 2, 4, 8}, 4);
  const std::string p1 = write("p1.safetensors", {0.5, 1, 2, 4}, 4);
  const std::string g2 = write("g2.safetensors", {1, 3}, 2);
  const std::string p2 = write("p2.safetensors", {1, 1}, 2);
  const std::string json = (tmp.path() / "d.json").string();
  std::string out;
  ASSERT_EQ(RunCommand(BinPath("gth-eval") + " depth --gt " + g1 + " --pred " + p1 + " --gt " + g2 +
                           " --pred " + p2 + " --json " + json,
                       &out),
            0)
      << out;
  nlohmann::json j = nlohmann::json::parse(gth::ReadTextFile(json));
  EXPECT_NEAR(j["sequences"][0]["abs_rel"].get<double>(), 0.0, 1e-7);
  EXPECT_NEAR(j["sequences"][0]["scale"].get<double>(), 2.0, 1e-7);
  EXPECT_NEAR(j["sequences"][1]["abs_rel"].get<double>(), 2.0 / 3.0, 1e-7);
  // Pixel-weighted: (4 * 0 + 2 * 2/3) / 6.
  EXPECT_NEAR(j["all_pixel_weighted"]["abs_rel"].get<double>(), 2.0 / 9.0, 1e-7);
  EXPECT_EQ(j["all_pixel_weighted"]["valid_pixels"], 6);
}

TEST(GthEvalCliTest, PointsFromPly) {
  // A lattice and the same lattice 0.02 higher, without normalisation or ICP: Accuracy 0.02.
  gth::TempDirectory tmp;
  auto write = [&](const std::string& name, double dz) {
    std::ofstream f(tmp.path() / name);
    f << "ply\nformat ascii 1.0\nelement vertex 100\nproperty float x\nproperty float y\n"
         "property float z\nend_header\n";
    for (int i = 0; i < 10; ++i) {
      for (int k = 0; k < 10; ++k) f << 0.1 * i << " " << 0.1 * k << " " << dz << "\n";
    }
    return (tmp.path() / name).string();
  };
  const std::string gt = write("gt.ply", 0), pred = write("pred.ply", 0.02);
  const std::string json = (tmp.path() / "p.json").string();
  std::string out;
  ASSERT_EQ(RunCommand(BinPath("gth-eval") + " points --gt " + gt + " --pred " + pred +
                           " --no-normalize --no-icp --json " + json,
                       &out),
            0)
      << out;
  nlohmann::json j = nlohmann::json::parse(gth::ReadTextFile(json));
  EXPECT_NEAR(j["accuracy_mean"].get<double>(), 0.02, 1e-6);
  EXPECT_NEAR(j["completeness_median"].get<double>(), 0.02, 1e-6);
  EXPECT_NEAR(j["nc_mean"].get<double>(), 1.0, 1e-9);
}

}  // namespace
