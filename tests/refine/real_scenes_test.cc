// The real-scene check (label "slow"): start from COLMAP 3.8's own model of a real scene
// (../shared/data/<scene>/colmap_baseline), perturb every pose by 3 degrees and 10% of the
// baseline, refine, and compare with the ground truth. The refined errors must be within 10% of
// COLMAP's own errors against the same ground truth (mean rotation error and ATE after a Sim(3)
// alignment of the camera centres). `colmap bundle_adjuster` runs on the same perturbed input
// for comparison (time and final error). Prints a table; with GTH_REFINE_BENCH_OUT=<file> also
// writes it there as Markdown. GTH_REFINE_SEEDS="42 1 2" picks the perturbation seeds and
// GTH_REFINE_SCENES="templeSparseRing lego" the scenes.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "colmap_plugin/reconstruction_io.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/timer.h"
#include "refine/refine.h"
#include "synthetic_scene.h"
#include "test_util.h"

namespace gth::refine {
namespace {

namespace fs = std::filesystem;

struct Row {
  std::string scene;
  uint64_t seed = 0;
  bool perturbed_input = true;
  int images = 0;
  testing::PoseErrors colmap_own, perturbed, refined, colmap_ba;
  double refine_seconds = 0, refine_ba_seconds = 0, colmap_ba_seconds = -1;
  double refine_rms = 0, colmap_ba_rms = -1;
};

std::string Table(const std::vector<Row>& rows) {
  std::ostringstream out;
  char line[1024];
  out << "| scene | seed | images | errors vs GT: rot mean / max (deg), ATE, pos mean | time s | "
         "final RMS px |\n|---|---|---|---|---|---|\n";
  for (const Row& r : rows) {
    auto cell = [&](const char* what, const testing::PoseErrors& e, double seconds, double rms) {
      std::snprintf(line, sizeof(line),
                    "| %s | %llu | %d | %s: %.3f / %.3f, %.5f, %.5f | %s | %s |\n", r.scene.c_str(),
                    static_cast<unsigned long long>(r.seed), r.images, what, e.mean_rotation_deg,
                    e.max_rotation_deg, e.ate_rmse, e.mean_position,
                    seconds >= 0 ? std::to_string(seconds).substr(0, 5).c_str() : "-",
                    rms >= 0 ? std::to_string(rms).substr(0, 5).c_str() : "-");
      out << line;
    };
    cell("COLMAP 3.8 own model", r.colmap_own, -1, -1);
    cell(r.perturbed_input ? "perturbed (3 deg, 10% baseline)" : "input: COLMAP's model as is", r.perturbed,
         -1, -1);
    cell("**gth refine**", r.refined, r.refine_seconds, r.refine_rms);
    if (r.colmap_ba_seconds >= 0) {
      cell("colmap bundle_adjuster", r.colmap_ba, r.colmap_ba_seconds, r.colmap_ba_rms);
    }
  }
  return out.str();
}

// perturb: 0 refines COLMAP's model as it is.
Row RunScene(const std::string& scene, uint64_t seed, bool perturb = true) {
  const std::string root = testing::SharedDataDir() + "/" + scene;
  Row row;
  row.scene = scene;
  row.seed = seed;
  row.perturbed_input = perturb;
  const colmap::Reconstruction gt = colmap::ReadReconstruction(root + "/gt");
  const colmap::Reconstruction baseline = colmap::ReadReconstruction(root + "/colmap_baseline");
  row.images = static_cast<int>(baseline.images.size());
  row.colmap_own = testing::ComparePoses(baseline, gt);

  colmap::Reconstruction perturbed = baseline;
  if (perturb) synth::PerturbPoses(3.0, 0.1 * testing::MedianBaseline(baseline), seed, &perturbed);
  row.perturbed = testing::ComparePoses(perturbed, gt);

  // Ours: same camera model as COLMAP's (one SIMPLE_RADIAL camera), focal and k refined.
  colmap::Reconstruction refined = perturbed;
  RefineOptions options;
  options.radial = RadialRule::kOn;
  Timer timer;
  const RefineReport report = RefineReconstruction(options, root + "/images", &refined);
  row.refine_seconds = timer.Seconds();
  row.refine_ba_seconds = report.seconds.bundle_adjustment;
  row.refine_rms = report.final_rms_px;
  row.refined = testing::ComparePoses(refined, gt);
  EXPECT_EQ(report.num_frames_ok, row.images) << scene << ": " << report.Summary();
  EXPECT_TRUE(colmap::ValidateReconstruction(refined).empty());

  // COLMAP's own bundle adjuster on the same perturbed model (with COLMAP's tracks).
  std::string output;
  if (gth::testing::RunCommand("colmap -h", &output) == 0) {
    TempDirectory dir("refine_colmap_ba");
    const fs::path in = dir.path() / "in", out = dir.path() / "out";
    fs::create_directories(out);
    colmap::WriteReconstruction(in.string(), perturbed, colmap::Format::kBinary);
    timer.Restart();
    const int rc = gth::testing::RunCommand(
        "colmap bundle_adjuster --input_path " + in.string() + " --output_path " + out.string(),
        &output);
    row.colmap_ba_seconds = timer.Seconds();
    EXPECT_EQ(rc, 0) << output;
    if (rc == 0) {
      const colmap::Reconstruction adjusted = colmap::ReadReconstruction(out.string());
      row.colmap_ba = testing::ComparePoses(adjusted, gt);
      row.colmap_ba_rms = ComputeReprojectionStats(adjusted).rms_px;
    }
  }
  return row;
}

void ExpectWithinTenPercentOfColmap(const Row& r) {
  const std::string what = r.scene + " seed " + std::to_string(r.seed);
  EXPECT_LE(r.refined.mean_rotation_deg, 1.1 * r.colmap_own.mean_rotation_deg) << what;
  EXPECT_LE(r.refined.ate_rmse, 1.1 * r.colmap_own.ate_rmse) << what;
  EXPECT_LE(r.refined.mean_position, 1.1 * r.colmap_own.mean_position) << what;
}

TEST(RealScenes, RefinedErrorsAreWithinTenPercentOfColmapsOwn) {
  if (!fs::exists(testing::SharedDataDir() + "/templeSparseRing/colmap_baseline")) {
    GTEST_SKIP() << "no real scenes under " << testing::SharedDataDir() << " (set GTH_SHARED_DATA)";
  }
  SetLogLevel(LogLevel::kWarning);
  std::vector<Row> rows;
  for (const std::string& scene : testing::EnvWords("GTH_REFINE_SCENES", "templeSparseRing lego")) {
    for (const std::string& seed : testing::EnvWords("GTH_REFINE_SEEDS", "42")) {
      rows.push_back(RunScene(scene, std::stoull(seed)));
      const Row& r = rows.back();
      ExpectWithinTenPercentOfColmap(r);
    }
  }
  const std::string table = Table(rows);
  std::printf("\n%s\n", table.c_str());
  if (const char* path = std::getenv("GTH_REFINE_BENCH_OUT")) WriteTextFileAtomic(path, table);
}

// Refining a model that is already accurate must not make it worse: on COLMAP's own model the
// two-view relative rotations are noisier than the model's (an earlier rotation-averaging step
// moved the temple's end-of-gap frames by 2 degrees), and wrong matches on repeated structure
// can fit a spurious relative pose (which put the temple at 9 degrees before the cheirality
// check of the re-fitted pose).
TEST(RealScenes, AnAccurateModelStaysAccurate) {
  if (!fs::exists(testing::SharedDataDir() + "/templeSparseRing/colmap_baseline")) {
    GTEST_SKIP() << "no real scenes under " << testing::SharedDataDir() << " (set GTH_SHARED_DATA)";
  }
  SetLogLevel(LogLevel::kWarning);
  std::vector<Row> rows;
  for (const std::string& scene : testing::EnvWords("GTH_REFINE_SCENES", "templeSparseRing lego")) {
    rows.push_back(RunScene(scene, 0, /*perturb=*/false));
    ExpectWithinTenPercentOfColmap(rows.back());
  }
  std::printf("\n%s\n", Table(rows).c_str());
}

}  // namespace
}  // namespace gth::refine
