// gth-sfm import as a user runs it, against an oracle: predictions written by NumPy itself
// (tests/tools/make_predictions.py: a synthetic scene of known geometry rendered at the network
// resolution the official loaders give, in the official array names) must become a COLMAP model
// whose cameras (in original pixels) and poses are the truth, whose points lie on the scene's
// surfaces and reproject onto their observations, and which COLMAP reads. Bad input: one line
// naming the array, exit 1, no output folder. And report.html's 3D view, rendered by headless
// Chromium: the canvas shows points and every camera.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "colmap_plugin/reconstruction_io.h"
#include "core/fs.h"
#include "image/image_test_util.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace gth {
namespace {

using testing::BinPath;
using testing::RunCommand;
using testing::SourcePath;

// Debian's python3 with python3-numpy (the README's set-up installs it); "" when absent.
std::string Python() {
  for (const char* p : {"/usr/bin/python3", "python3"})
    if (RunCommand(std::string(p) + " -c 'import numpy' > /dev/null 2>&1") == 0) return p;
  return "";
}

class GthSfmImport : public ::testing::Test {
 protected:
  void SetUp() override {
    python_ = Python();
    if (python_.empty()) GTEST_SKIP() << "python3 with numpy not found (apt install python3-numpy)";
  }
  // Writes the case's images, predictions and truth into a fresh folder; returns it.
  fs::path Make(const std::string& c, const std::string& variant = "") {
    const fs::path dir = tmp_.path() / (c + (variant.empty() ? "" : "-" + variant));
    std::string out;
    EXPECT_EQ(RunCommand(python_ + " " + SourcePath("tests/tools/make_predictions.py") + " " + dir.string() + " " + c +
                             " " + variant,
                         &out),
              0)
        << out;
    return dir;
  }
  static fs::path Predictions(const fs::path& dir) {
    return fs::exists(dir / "predictions.npz") ? dir / "predictions.npz" : dir / "predictions.safetensors";
  }
  int Import(const fs::path& dir, const std::string& args, std::string* out = nullptr) {
    return RunCommand(BinPath("gth-sfm") + " import " + Predictions(dir).string() + " --images " +
                          (dir / "images").string() + " " + args + " --quiet --threads 2",
                      out);
  }
  // A bad input: exit 1, one line naming it, no output folder.
  void ExpectRefused(const fs::path& dir, const std::string& args, const std::vector<std::string>& needles) {
    std::string out;
    const fs::path o = dir / "out";
    EXPECT_EQ(Import(dir, args + " -o " + o.string(), &out), 1) << out;
    for (const std::string& n : needles) EXPECT_NE(out.find(n), std::string::npos) << "no '" << n << "' in: " << out;
    EXPECT_EQ(out.find("gth-sfm import: error: "), 0u) << out;
    EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
    EXPECT_FALSE(fs::exists(o));
  }
  // Imports `c` and checks the model (`model` under the output folder) against the truth; returns
  // the output folder.
  fs::path ExpectTruth(const std::string& c, const std::string& args = "", const std::string& model = "sparse/0") {
    const fs::path dir = Make(c);
    const fs::path o = dir / "out";
    std::string out;
    EXPECT_EQ(Import(dir, "-o " + o.string() + " " + args, &out), 0) << out;
    for (const char* f : {"points.ply", "database.db", "report.json", "report.html"})
      EXPECT_TRUE(fs::is_regular_file(o / f)) << f;
    std::ifstream in(dir / "truth.json");
    const nlohmann::json truth = nlohmann::json::parse(in);
    const colmap::Reconstruction rec = colmap::ReadReconstruction((o / model).string());
    EXPECT_EQ(rec.images.size(), truth["cameras"].size());
    for (const auto& [id, img] : rec.images) {
      const nlohmann::json& t = truth["cameras"][id - 1];
      SCOPED_TRACE(c + " " + img.name);
      EXPECT_EQ(img.name, t["name"].get<std::string>());
      const colmap::Camera& cam = rec.cameras.at(img.camera_id);
      EXPECT_EQ(cam.model_id, colmap::CameraModelId::kPinhole);
      EXPECT_EQ(cam.width, t["width"].get<uint64_t>());
      EXPECT_EQ(cam.height, t["height"].get<uint64_t>());
      int k = 0;
      for (const char* p : {"fx", "fy", "cx", "cy"}) {
        const double want = t[p].get<double>();
        EXPECT_NEAR(cam.params[k++], want, 1e-4 * std::abs(want)) << p;
      }
      Eigen::Matrix3d r;
      Eigen::Vector3d tr;
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) r(i, j) = t["R"][i][j].get<double>();
        tr(i) = t["t"][i].get<double>();
      }
      EXPECT_LT(img.cam_from_world.rotation.angularDistance(Eigen::Quaterniond(r)), 1e-4);
      EXPECT_LT((img.cam_from_world.translation - tr).norm(), 1e-4 * (1 + tr.norm()));
    }
    // Every point on the ball or the sky sphere, and where its observations are.
    const double ball = truth["ball"].get<double>(), sky = truth["sky"].get<double>();
    EXPECT_GT(rec.points3D.size(), 300u);
    double worst_surface = 0, worst_px = 0;
    for (const auto& [id, pt] : rec.points3D) {
      const double r = pt.xyz.norm();
      worst_surface = std::max(worst_surface, std::min(std::abs(r - ball) / ball, std::abs(r - sky) / sky));
      for (const colmap::TrackElement& el : pt.track) {
        const colmap::Image& img = rec.images.at(el.image_id);
        const colmap::Camera& cam = rec.cameras.at(img.camera_id);
        const Eigen::Vector3d x = img.cam_from_world * pt.xyz;
        const Eigen::Vector2d uv(cam.params[0] * x.x() / x.z() + cam.params[2], cam.params[1] * x.y() / x.z() + cam.params[3]);
        worst_px = std::max(worst_px, (uv - img.points2D.at(el.point2D_idx).xy).norm());
      }
    }
    EXPECT_LT(worst_surface, 1e-4);
    EXPECT_LT(worst_px, 1e-3);
    return o;
  }
  TempDirectory tmp_;
  std::string python_;
};

TEST_F(GthSfmImport, VggtRawOutputsCropModeMixedSizes) {
  // pose_enc, 640x480 and 500x500 and 800x600: crop mode pads the batch to 518x518.
  const fs::path o = ExpectTruth("vggt_raw_crop");
  std::ifstream in(o / "report.json");
  const nlohmann::json report = nlohmann::json::parse(in);
  EXPECT_EQ(report["import"]["preprocessing"], "crop");
  EXPECT_EQ(report["import"]["cameras_from"], "pose_enc");
  EXPECT_EQ(report["import"]["format"], "npz");
  EXPECT_EQ(report["inputs"]["network_size"], nlohmann::json::array({518, 518}));
  if (RunCommand("colmap -h > /dev/null 2>&1") == 0) {
    std::string out;
    EXPECT_EQ(RunCommand("colmap model_analyzer --path " + (o / "sparse/0").string(), &out), 0) << out;
    EXPECT_NE(out.find("Registered images: 4"), std::string::npos) << out;
  }
}

TEST_F(GthSfmImport, VggtDemoFormPadModeOffCentrePrincipalPoint) { ExpectTruth("vggt_demo_pad"); }

TEST_F(GthSfmImport, PortraitAndLandscapeNeedTheModeSaid) {
  // 480x640 and 640x480: crop and pad both give 518x518, with different geometry.
  const fs::path dir = Make("vggt_demo_mixed");
  ExpectRefused(dir, "", {"fit both crop and pad", "--mode"});
  ExpectTruth("vggt_demo_mixed", "--mode pad");
}

TEST_F(GthSfmImport, Pi3ResizedToOneSizeWithBatchAxis) {
  const fs::path o = ExpectTruth("pi3_resize");
  std::ifstream in(o / "report.json");
  EXPECT_EQ(nlohmann::json::parse(in)["import"]["preprocessing"], "resize");
}

TEST_F(GthSfmImport, SafetensorsWithBatchAxisPointMapAndRefinement) {
  // --refine keeps the imported model in feedforward/ (this scene's periodic texture gives SIFT
  // nothing to refine with: only the import is checked).
  const fs::path o = ExpectTruth("vggt_safetensors", "--points pointmap --refine", "feedforward");
  EXPECT_TRUE(fs::exists(o / "sparse/0/cameras.bin"));
  std::ifstream in(o / "report.json");
  const nlohmann::json report = nlohmann::json::parse(in);
  EXPECT_EQ(report["import"]["format"], "safetensors");
  EXPECT_TRUE(report.contains("refine"));
}

TEST_F(GthSfmImport, BadInputIsOneLineNamingTheArray) {
  ExpectRefused(Make("vggt_raw_crop", "frames"), "", {"'depth_conf' has 3 frames but 'depth' has 4"});
  ExpectRefused(Make("vggt_raw_crop", "images"), "", {"has 4 frames but", "has 3 images"});
  ExpectRefused(Make("vggt_raw_crop", "size"), "", {"maps are 504x518", "no known preprocessing"});
  ExpectRefused(Make("vggt_raw_crop", "missing"), "", {"no array 'depth_conf'"});
  ExpectRefused(Make("vggt_raw_crop", "dtype"), "", {"'depth' is I32", "floating point"});
  ExpectRefused(Make("vggt_raw_crop", "nan"), "", {"'depth' holds NaN"});
  ExpectRefused(Make("vggt_demo_pad", "inf"), "", {"'extrinsic' holds infinite"});
  ExpectRefused(Make("vggt_demo_pad", "swapped"), "",
                {"frame 0's saved network input ('images') shows frame_01.bmp rather than frame_00.bmp"});
  ExpectRefused(Make("pi3_resize", "missing"), "", {"no array 'conf'"});
  ExpectRefused(Make("pi3_resize", "nan"), "", {"'points' holds NaN"});
  const fs::path dir = Make("vggt_raw_crop");
  ExpectRefused(dir, "--model pi3", {"no array 'local_points'", "the file holds: depth, depth_conf"});
  ExpectRefused(dir, "--image-list " + (dir / "nothing.txt").string(), {"nothing.txt: cannot open"});
  {
    std::ofstream list(dir / "list.txt");
    list << "frame_00.bmp\nframe_09.bmp\n";
  }
  ExpectRefused(dir, "--image-list " + (dir / "list.txt").string(), {"list.txt:2: no image 'frame_09.bmp'"});
  std::string out;
  EXPECT_EQ(RunCommand(BinPath("gth-sfm") + " import " + Predictions(dir).string(), &out), 2) << out;
  EXPECT_NE(out.find("--images is required"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(BinPath("gth-sfm") + " import " + (dir / "none.npz").string() + " --images " +
                           (dir / "images").string() + " -o " + (dir / "out").string(),
                       &out),
            1);
  EXPECT_NE(out.find("none.npz: cannot open"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(BinPath("gth-sfm") + " import " + (dir / "images/frame_00.bmp").string() + " --images " +
                           (dir / "images").string() + " -o " + (dir / "out").string(),
                       &out),
            1);
  EXPECT_NE(out.find("frame_00.bmp: not a predictions file (.npz, .npy or .safetensors)"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir / "out"));
  ExpectRefused(dir, "--mode crop --target-size 504", {"maps are 518x518", "crop mode at 504 gives 504x504"});
}

// GPS priors put the model in east-north-up metres: the scene's images become PNGs whose EXIF
// GPS places each camera at ten times its true centre (metres) around a point in Zurich, and the
// model (no refinement: the similarity of the camera centres alone) must have its cameras there,
// relative to the first image's fix. The expected positions come from the WGS84 radii of
// curvature here, not from the library's conversion.
TEST_F(GthSfmImport, GpsPriorsPutTheModelInEastNorthUpMetres) {
  const fs::path dir = Make("vggt_raw_crop");
  std::ifstream in(dir / "truth.json");
  const nlohmann::json truth = nlohmann::json::parse(in);
  const double lat0 = 47.3769, lon0 = 8.5417, alt0 = 408, a = 6378137, f = 1 / 298.257223563;
  const double e2 = f * (2 - f), s2 = std::pow(std::sin(lat0 * M_PI / 180), 2);
  const double meridian = a * (1 - e2) / std::pow(1 - e2 * s2, 1.5), normal = a / std::sqrt(1 - e2 * s2);
  std::vector<Eigen::Vector3d> enu;
  for (const nlohmann::json& t : truth["cameras"]) {
    Eigen::Matrix3d r;
    Eigen::Vector3d tr;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) r(i, j) = t["R"][i][j].get<double>();
      tr(i) = t["t"][i].get<double>();
    }
    enu.push_back(-10 * r.transpose() * tr);  // metres
    image::testing::ExifTags tags;
    tags.gps = true;
    tags.latitude_deg = lat0 + enu.back().y() / meridian * 180 / M_PI;
    tags.longitude_deg = lon0 + enu.back().x() / (normal * std::cos(lat0 * M_PI / 180)) * 180 / M_PI;
    tags.altitude_m = alt0 + enu.back().z();
    const fs::path bmp = dir / "images" / t["name"].get<std::string>();
    cv::Mat rgb;
    cv::cvtColor(cv::imread(bmp.string()), rgb, cv::COLOR_BGR2RGB);
    const image::testing::Bytes png = image::testing::EncodePng(
        image::testing::Bytes(rgb.data, rgb.data + rgb.total() * 3), rgb.cols, rgb.rows, 3);
    image::testing::WriteBytes(fs::path(bmp).replace_extension(".png").string(),
                               image::testing::InsertPngChunk(png, "eXIf", image::testing::CameraExifBlock(tags, false)));
    fs::remove(bmp);
  }
  const fs::path o = dir / "out";
  std::string out;
  ASSERT_EQ(Import(dir, "-o " + o.string() + " --pose-priors gps", &out), 0) << out;
  const colmap::Reconstruction rec = colmap::ReadReconstruction((o / "sparse/0").string());
  ASSERT_EQ(rec.images.size(), enu.size());
  for (const auto& [id, img] : rec.images) {
    const Eigen::Vector3d want = enu[id - 1] - enu[0];  // the first image's fix is the origin
    EXPECT_LT((img.ProjectionCenter() - want).norm(), 0.005) << img.name << ": " << img.ProjectionCenter().transpose()
                                                             << " for " << want.transpose();
  }
  const nlohmann::json report = nlohmann::json::parse(ReadTextFile((o / "report.json").string()));
  EXPECT_EQ(report["known"]["pose_priors"]["images"], 4);
  EXPECT_EQ(report["known"]["pose_priors"]["position_sigma"], 3);
}

// report.html's 3D view in headless Chromium: the canvas (full window, #view3d) is not blank,
// shows the points and the frusta, and counts every camera.
TEST_F(GthSfmImport, ReportThreeDViewRendersInHeadlessChromium) {
  const fs::path dir = Make("vggt_raw_crop");
  const fs::path o = dir / "out";
  std::string out;
  ASSERT_EQ(Import(dir, "-o " + o.string(), &out), 0) << out;
  const fs::path png = tmp_.path() / "view.png";
  std::string dom;
  if (!testing::RenderInChromium("file://" + fs::absolute(o / "report.html").string() + "#view3d", png.string(), &dom))
    GTEST_SKIP() << "chromium not found (apt install chromium)";
  EXPECT_NE(dom.find("data-cameras=\"4\""), std::string::npos) << dom.substr(0, 2000);
  EXPECT_NE(dom.find("data-drawn-cameras=\"4\""), std::string::npos);
  EXPECT_NE(dom.find("data-anchors=\"0\""), std::string::npos);
  EXPECT_NE(dom.find("data-points=\""), std::string::npos);
  const cv::Mat img = cv::imread(png.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  int64_t grey = 0, blue = 0, other = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);  // B, G, R
      if (p[0] == 255 && p[1] == 255 && p[2] == 255) continue;
      if (p[0] > 200 && p[1] < 80 && p[2] < 80)
        ++blue;  // a frustum (no anchors in an import)
      else if (std::abs(p[0] - p[1]) < 12 && std::abs(p[1] - p[2]) < 12 && p[0] < 235)
        ++grey;  // the grey-textured points
      else
        ++other;
    }
  const int64_t total = int64_t{img.rows} * img.cols;
  EXPECT_GT(grey, total / 50) << "points: " << grey << " of " << total << " pixels";
  EXPECT_GT(blue, 200) << "frusta: " << blue << " pixels";
}

}  // namespace
}  // namespace gth
