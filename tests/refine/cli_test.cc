// The gth-refine program (RefineCommandMain) run as a user would: outputs, report, exit codes,
// messages and --help.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "colmap_plugin/reconstruction_io.h"
#include "core/fs.h"
#include "synthetic_scene.h"
#include "test_util.h"

namespace gth::refine {
namespace {

namespace fs = std::filesystem;

class RefineCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDirectory("refine_cli");
    synth::RingOptions ring;
    ring.num_images = 6;
    ring.arc_deg = 60;
    ring.width = 480;
    ring.height_px = 360;
    ring.focal = 320;
    colmap::Reconstruction rec = synth::MakeRing(ring);
    synth::RenderTexturedScene(synth::MakeTexturedScene(6), rec,
                               (dir_->path() / "images").string());
    synth::PerturbPoses(2.0, 0.05, 7, &rec);
    colmap::WriteReconstruction((dir_->path() / "model").string(), rec, colmap::Format::kText);
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string Run(const std::string& args, int* rc) {
    std::string output;
    *rc = gth::testing::RunCommand(gth::testing::BinPath("gth-refine") + " " + args, &output);
    return output;
  }
  static std::string Path(const std::string& name) { return (dir_->path() / name).string(); }
  static TempDirectory* dir_;
};
TempDirectory* RefineCli::dir_ = nullptr;

TEST_F(RefineCli, RefinesAModelAndWritesBinaryModelAndReport) {
  int rc = -1;
  const std::string out = Path("out_bin");
  const std::string log =
      Run(Path("model") + " --images " + Path("images") + " -o " + out + " --threads 2", &rc);
  ASSERT_EQ(rc, 0) << log;
  for (const char* f : {"cameras.bin", "images.bin", "points3D.bin"}) {
    EXPECT_TRUE(fs::exists(fs::path(out) / "sparse" / "0" / f)) << f;
  }
  const colmap::Reconstruction rec = colmap::ReadReconstruction(out + "/sparse/0");
  EXPECT_EQ(rec.images.size(), 6u);
  EXPECT_GT(rec.points3D.size(), 100u);
  const nlohmann::json report = nlohmann::json::parse(ReadTextFile(out + "/refine_report.json"));
  EXPECT_EQ(report["num_images"], 6);
  EXPECT_EQ(report["frames"].size(), 6u);
  EXPECT_LT(report["final_rms_px"].get<double>(), 1.0);
  EXPECT_GT(report["num_iterations"].get<int>(), 0);
  // Progress (with ETA lines when stderr is not a terminal) and the summary went to stderr.
  EXPECT_NE(log.find("RMS reprojection error"), std::string::npos) << log;
  EXPECT_NE(log.find("[refine: SIFT]"), std::string::npos) << log;

  // Again without --overwrite: refused, the first output untouched.
  const auto before = fs::last_write_time(out + "/refine_report.json");
  const std::string again = Run(Path("model") + " --images " + Path("images") + " -o " + out, &rc);
  EXPECT_EQ(rc, 1);
  EXPECT_NE(again.find("gth-refine: error: "), std::string::npos) << again;
  EXPECT_NE(again.find("already exists"), std::string::npos) << again;
  EXPECT_EQ(fs::last_write_time(out + "/refine_report.json"), before);
}

TEST_F(RefineCli, TextOutputQuietAndOverwrite) {
  int rc = -1;
  const std::string out = Path("out_txt");
  fs::create_directories(out);
  const std::string log = Run(Path("model") + " --images " + Path("images") + " -o " + out +
                                  " --overwrite --text --quiet --camera shared --radial",
                              &rc);
  ASSERT_EQ(rc, 0) << log;
  EXPECT_TRUE(log.empty()) << log;
  EXPECT_TRUE(fs::exists(out + "/sparse/0/cameras.txt"));
  EXPECT_FALSE(fs::exists(out + "/sparse/0/cameras.bin"));
  const colmap::Reconstruction rec = colmap::ReadReconstruction(out + "/sparse/0");
  ASSERT_EQ(rec.cameras.size(), 1u);
  // --radial (alone: on) gave the square-pixel PINHOLE camera (one focal: SIMPLE_PINHOLE) a
  // radial term.
  EXPECT_EQ(rec.cameras.begin()->second.model_id, colmap::CameraModelId::kSimpleRadial);
}

TEST_F(RefineCli, OptionValuesAreChecked) {
  int rc = -1;
  const std::string base = Path("model") + " --images " + Path("images") + " -o " + Path("v");
  std::string log = Run(base + " --camera sometimes", &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(log.find("--camera: sometimes not in {auto,shared,per-image}"), std::string::npos)
      << log;
  log = Run(base + " --prior-rotation-deg -1", &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(log.find("--prior-rotation-deg: must be a positive number, not '-1'"),
            std::string::npos)
      << log;
  log = Run(base + " --prior-position inf", &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(log.find("--prior-position: must be a positive number, not 'inf'"), std::string::npos)
      << log;
  log = Run(base + " --prior-focal", &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(log.find("--prior-focal: 1 required"), std::string::npos) << log;
  log = Run(base + " --max-features 2.5", &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(log.find("--max-features: must be a positive integer, not '2.5'"), std::string::npos)
      << log;
  log = Run(base + " --thin-solves -1", &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(log.find("--thin-solves: must be a non-negative integer, not '-1'"), std::string::npos)
      << log;
  // --radial takes an optional value; a word that is no choice is refused, not skipped.
  log = Run(base + " --radial sometimes", &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(log.find("--radial: sometimes not in {auto,on,off}"), std::string::npos) << log;
  log = Run(base + " --loss square", &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(log.find("--loss: square not in {cauchy,huber,trivial}"), std::string::npos) << log;
  // One spelling of each choice: --camera shared, not --shared-intrinsics.
  log = Run(base + " --shared-intrinsics", &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(log.find("not expected: --shared-intrinsics"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(Path("v")));
}

TEST_F(RefineCli, ErrorsAreOneLineWithTheProgramNameAndNonZeroStatus) {
  int rc = -1;
  std::string log = Run("", &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_EQ(log, "gth-refine: error: model_dir is required (see gth-refine --help)\n");
  log = Run(Path("model") + " --images " + Path("images") + " -o " + Path("x") + " --bogus", &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(log.find("The following argument was not expected: --bogus"), std::string::npos) << log;
  log =
      Run(Path("model") + " --images " + Path("images") + " -o " + Path("x") + " --threads 0", &rc);
  EXPECT_EQ(rc, 2);
  log = Run(Path("model") + " -o " + Path("x"), &rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(log.find("--images is required"), std::string::npos) << log;
  // A missing image is named; nothing is written.
  log = Run(Path("model") + " --images " + Path("model") + " -o " + Path("y"), &rc);
  EXPECT_EQ(rc, 1);
  EXPECT_NE(log.find("img_000.png: image file not found"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(Path("y")));
  // A model folder that is not one.
  log = Run(Path("images") + " --images " + Path("images") + " -o " + Path("z"), &rc);
  EXPECT_EQ(rc, 1);
  EXPECT_NE(log.find("gth-refine: error: "), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(Path("z")));
}

TEST_F(RefineCli, HelpDocumentsEveryFlag) {
  int rc = -1;
  const std::string help = Run("--help", &rc);
  EXPECT_EQ(rc, 0);
  for (const char* flag :
       {"model_dir", "--images", "-o,--output", "--overwrite", "--text", "--camera",
        "--refine-principal-point", "--radial", "--fixed-focal", "--loss", "--max-features",
        "--threads", "--quiet", "--help", "--no-priors", "--prior-rotation-deg", "--prior-position",
        "--prior-focal", "--no-guided-matching", "--thin-solves"}) {
    EXPECT_NE(help.find(flag), std::string::npos) << flag;
  }
}

}  // namespace
}  // namespace gth::refine
