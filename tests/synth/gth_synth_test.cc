// gth-synth end to end, on its files as a user reads them: the layout, the same bytes from the
// same seed, a ground truth that agrees with the scene (depth back-projected with the gt camera
// lands on a surface; known surface points project where the image and depth show them), a
// model that our reader and COLMAP's model_analyzer read, and the exit status of a failure.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "colmap/colmap_test_util.h"
#include "colmap_plugin/reconstruction_io.h"
#include "core/fs.h"
#include "core/npy.h"
#include "synth/initial_model.h"
#include "synth/scene.h"
#include "test_util.h"

namespace gth::synth {
namespace {

namespace fs = std::filesystem;

constexpr int kFrames = 12, kWidth = 160, kHeight = 120;
constexpr uint64_t kSeed = 5;

int RunSynth(const std::string& args, std::string* log = nullptr) {
  return gth::testing::RunCommand(gth::testing::BinPath("gth-synth") + " " + args, log);
}

std::string Args(const fs::path& out, uint64_t seed) {
  return "-o '" + out.string() + "' --trajectory walk --frames " + std::to_string(kFrames) +
         " --width " + std::to_string(kWidth) + " --height " + std::to_string(kHeight) +
         " --seed " + std::to_string(seed) + " --points 400 --quiet";
}

std::string Bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Three runs made once: A and B from the same seed, C from another.
class GthSynth : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDirectory("gth_synth");
    ASSERT_EQ(RunSynth(Args(Path("a"), kSeed)), 0);
    ASSERT_EQ(RunSynth(Args(Path("b"), kSeed) + " --threads 1"), 0);
    ASSERT_EQ(RunSynth(Args(Path("c"), kSeed + 1)), 0);
    scene_ = new TexturedScene(MakeCourtyardScene(kSeed));
  }
  static void TearDownTestSuite() {
    delete scene_;
    delete dir_;
  }
  static fs::path Path(const std::string& name) { return dir_->path() / name; }
  static TempDirectory* dir_;
  static TexturedScene* scene_;
};
TempDirectory* GthSynth::dir_ = nullptr;
TexturedScene* GthSynth::scene_ = nullptr;

TEST_F(GthSynth, WritesImagesDepthGroundTruthAndASummary) {
  const fs::path a = Path("a");
  for (int i = 0; i < kFrames; ++i) {
    char stem[32];
    std::snprintf(stem, sizeof(stem), "frame_%05d", i);
    const cv::Mat image = cv::imread((a / "images" / (std::string(stem) + ".png")).string());
    EXPECT_EQ(image.cols, kWidth) << stem;
    EXPECT_EQ(image.rows, kHeight) << stem;
    const Tensor depth =
        NpyArrays::Open((a / "depth" / (std::string(stem) + ".npy")).string()).GetFloat(stem);
    EXPECT_EQ(depth.shape(), (Shape{kHeight, kWidth})) << stem;
  }
  EXPECT_EQ(std::distance(fs::directory_iterator(a / "images"), fs::directory_iterator()), kFrames);
  EXPECT_TRUE(fs::is_regular_file(a / "contact_sheet.png"));
  const nlohmann::json j = nlohmann::json::parse(ReadTextFile((a / "synth.json").string()));
  EXPECT_EQ(j["trajectory"]["name"], "walk");
  EXPECT_EQ(j["trajectory"]["frames"], kFrames);
  EXPECT_EQ(j["camera"]["model"], "PINHOLE");
  EXPECT_EQ(j["camera"]["fx"], 0.8 * kWidth);
  // Nothing but the output folder was left in the parent.
  for (const auto& entry : fs::directory_iterator(dir_->path())) {
    EXPECT_EQ(entry.path().filename().string().find(".tmp-"), std::string::npos) << entry.path();
  }
}

TEST_F(GthSynth, TheSameSeedGivesTheSameBytesAnotherSeedOthers) {
  int files = 0;
  for (const auto& entry : fs::recursive_directory_iterator(Path("a"))) {
    if (!entry.is_regular_file()) continue;
    const fs::path relative = fs::relative(entry.path(), Path("a"));
    EXPECT_EQ(Bytes(entry.path()), Bytes(Path("b") / relative)) << relative;
    ++files;
  }
  EXPECT_EQ(files, 2 * kFrames + 3 + 2);
  EXPECT_NE(Bytes(Path("a") / "images" / "frame_00005.png"),
            Bytes(Path("c") / "images" / "frame_00005.png"));
  EXPECT_NE(Bytes(Path("a") / "gt" / "images.txt"), Bytes(Path("c") / "gt" / "images.txt"));
}

TEST_F(GthSynth, TheModelReadsBackAndColmapReadsIt) {
  const std::string gt = (Path("a") / "gt").string();
  const colmap::Reconstruction rec = colmap::ReadReconstruction(gt);
  EXPECT_TRUE(colmap::ValidateReconstruction(rec).empty());
  ASSERT_EQ(rec.cameras.size(), 1u);
  const colmap::Camera& camera = rec.cameras.at(1);
  EXPECT_EQ(camera.model_id, colmap::CameraModelId::kPinhole);
  EXPECT_EQ(camera.params,
            (std::vector<double>{0.8 * kWidth, 0.8 * kWidth, kWidth / 2.0, kHeight / 2.0}));
  EXPECT_EQ(rec.images.size(), static_cast<size_t>(kFrames));
  EXPECT_GT(rec.points3D.size(), 20u);
  for (const auto& [id, point] : rec.points3D) EXPECT_GE(point.track.size(), 2u);
  if (!colmap::testing::HaveColmap()) {
    GTEST_SKIP() << "colmap is not on PATH (CI installs COLMAP 3.8 to run this)";
  }
  std::string log;
  ASSERT_EQ(colmap::testing::RunColmap("model_analyzer --path '" + gt + "'", &log), 0) << log;
  EXPECT_NE(log.find("Registered images: " + std::to_string(kFrames)), std::string::npos) << log;
  EXPECT_NE(log.find("Points: " + std::to_string(rec.points3D.size())), std::string::npos) << log;
}

// The mean colour of the scene over pixel (col, row): 8 x 8 rays cast through it.
std::array<double, 3> PixelMean(const TexturedScene& scene,
                                const colmap::Camera& camera,
                                const colmap::Rigid3d& cam_from_world,
                                int col,
                                int row) {
  const colmap::Rigid3d world_from_cam = cam_from_world.Inverse();
  std::array<double, 3> sum = {0, 0, 0};
  constexpr int kRays = 8;
  for (int i = 0; i < kRays; ++i) {
    for (int j = 0; j < kRays; ++j) {
      const Eigen::Vector2d pixel(col + (j + 0.5) / kRays, row + (i + 0.5) / kRays);
      const Eigen::Vector2d n((pixel.x() - camera.params[2]) / camera.params[0],
                              (pixel.y() - camera.params[3]) / camera.params[1]);
      const RayHit hit = Intersect(scene, world_from_cam.translation,
                                   world_from_cam.rotation * Eigen::Vector3d(n.x(), n.y(), 1));
      const std::array<uint8_t, 3> c =
          hit.rectangle ? SurfaceColor(*hit.rectangle, hit.a, hit.b) : scene.background_bgr;
      for (int k = 0; k < 3; ++k) sum[k] += c[k] / double(kRays * kRays);
    }
  }
  return sum;
}

TEST_F(GthSynth, TheGroundTruthAgreesWithTheScene) {
  const colmap::Reconstruction rec = colmap::ReadReconstruction((Path("a") / "gt").string());
  const std::vector<SurfacePoint> known = SampleSurface(*scene_, 2000, 77);
  int checked_pixels = 0, in_view = 0, visible = 0;
  double color_error = 0, color_error_shifted = 0;
  for (const auto& [id, image] : rec.images) {
    const colmap::Camera& camera = rec.cameras.at(image.camera_id);
    const colmap::Rigid3d& pose = image.cam_from_world;
    const cv::Mat picture = cv::imread((Path("a") / "images" / image.name).string());
    const fs::path stem = fs::path(image.name).stem();
    const Tensor depth =
        NpyArrays::Open((Path("a") / "depth" / stem).string() + ".npy").GetFloat(stem.string());
    const double fx = camera.params[0], fy = camera.params[1], cx = camera.params[2],
                 cy = camera.params[3];
    auto ray = [&](int col, int row) {
      return Eigen::Vector3d((col + 0.5 - cx) / fx, (row + 0.5 - cy) / fy, 1);
    };
    // Pixels' depths back-projected through their centres with the gt camera land on surfaces.
    const colmap::Rigid3d world_from_cam = pose.Inverse();
    for (int row = 0; row < kHeight; row += 4) {
      for (int col = 0; col < kWidth; col += 4) {
        const float d = depth[row * kWidth + col];
        if (d == 0) continue;
        const Eigen::Vector3d x = world_from_cam * (d * ray(col, row));
        EXPECT_LT(DistanceToSurface(*scene_, x), 1e-5 * d)
            << image.name << " " << col << "," << row;
        ++checked_pixels;
      }
    }
    // Known surface points projected with the gt pose and intrinsics into pixel (col, row): where
    // the ray through that pixel's centre meets the point's own rectangle, the depth there is no
    // farther (nothing shows through a surface), and where it is that rectangle (the point is in
    // view), the image shows the scene's colour there: closer to it than the next pixel is.
    for (const SurfacePoint& p : known) {
      const Eigen::Vector3d x = pose * p.point;
      if (x.z() <= 0) continue;
      const int col = static_cast<int>(std::floor(fx * x.x() / x.z() + cx));
      const int row = static_cast<int>(std::floor(fy * x.y() / x.z() + cy));
      if (col < 0 || row < 0 || col >= kWidth - 1 || row >= kHeight - 1) continue;
      const TexturedRectangle& rect = scene_->rectangles[p.rectangle];
      const Eigen::Vector3d normal = pose.rotation * rect.normal, origin = pose * rect.origin;
      const double plane_depth = normal.dot(origin) / normal.dot(ray(col, row));
      const Eigen::Vector3d q =
          pose.rotation.conjugate() * (plane_depth * ray(col, row) - origin);  // on the plane
      const double a = q.dot(rect.u) / rect.u.squaredNorm(),
                   b = q.dot(rect.v) / rect.v.squaredNorm();
      if (plane_depth <= 0 || a < 0 || a > 1 || b < 0 || b > 1) continue;
      ++in_view;
      const float d = depth[row * kWidth + col];
      EXPECT_LE(d, plane_depth * (1 + 1e-5)) << image.name << " " << col << "," << row;
      if (std::abs(d - plane_depth) > 1e-5 * plane_depth || visible >= 300) continue;
      ++visible;
      const std::array<double, 3> mean = PixelMean(*scene_, camera, pose, col, row);
      const cv::Vec3b at = picture.at<cv::Vec3b>(row, col);
      const cv::Vec3b beside = picture.at<cv::Vec3b>(row + 1, col + 1);
      for (int k = 0; k < 3; ++k) {
        color_error += std::abs(at[k] - mean[k]) / 3;
        color_error_shifted += std::abs(beside[k] - mean[k]) / 3;
      }
    }
  }
  EXPECT_GT(checked_pixels, kFrames * kWidth * kHeight / 16 / 2);
  ASSERT_GE(visible, 300);
  EXPECT_GT(in_view, visible);  // some are hidden
  color_error /= visible;
  color_error_shifted /= visible;
  std::printf(
      "%d points in view, %d visible: mean colour error %.1f at their pixel, %.1f a pixel "
      "away\n",
      in_view, visible, color_error, color_error_shifted);
  EXPECT_LT(color_error, 0.5 * color_error_shifted);
}

TEST_F(GthSynth, AnExistingOutputIsAnErrorUnlessOverwritten) {
  const fs::path d = Path("d");
  fs::copy(Path("c"), d, fs::copy_options::recursive);
  std::string log;
  EXPECT_EQ(RunSynth(Args(d, kSeed), &log), 1);
  EXPECT_EQ(log.rfind("gth-synth: error: ", 0), 0u) << log;
  EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 1) << log;
  EXPECT_EQ(Bytes(d / "gt" / "images.txt"), Bytes(Path("c") / "gt" / "images.txt"));
  EXPECT_EQ(RunSynth(Args(d, kSeed) + " --overwrite"), 0);
  EXPECT_EQ(Bytes(d / "gt" / "images.txt"), Bytes(Path("a") / "gt" / "images.txt"));
  EXPECT_EQ(RunSynth("--help", &log), 0);
  EXPECT_NE(log.find("--trajectory"), std::string::npos) << log;
}

// --initial: the truth as a feed-forward model gives it, with the errors asked for exactly.
TEST_F(GthSynth, TheInitialModelHasTheErrorsAskedFor) {
  const fs::path d = Path("initial");
  ASSERT_EQ(RunSynth(Args(d, kSeed) + " --no-depth --initial 4:8:-5"), 0);
  const colmap::Reconstruction gt = colmap::ReadReconstruction((d / "gt").string());
  const colmap::Reconstruction initial = colmap::ReadReconstruction((d / "initial").string());
  ASSERT_EQ(initial.images.size(), gt.images.size());
  EXPECT_TRUE(initial.points3D.empty());
  const double scale = SceneScale(gt);
  const double true_focal = gt.cameras.begin()->second.params[0];
  for (const auto& [id, image] : initial.images) {
    const colmap::Image& truth = gt.images.at(id);
    EXPECT_EQ(image.name, truth.name);
    const double angle =
        truth.cam_from_world.rotation.angularDistance(image.cam_from_world.rotation) * 180 / M_PI;
    EXPECT_NEAR(angle, 4, 1e-6) << image.name;
    auto centre = [](const colmap::Rigid3d& p) { return Eigen::Vector3d(-(p.rotation.inverse() * p.translation)); };
    EXPECT_NEAR((centre(image.cam_from_world) - centre(truth.cam_from_world)).norm(), 0.08 * scale, 1e-6 * scale);
    const colmap::Camera& camera = initial.cameras.at(image.camera_id);
    EXPECT_EQ(camera.model_id, colmap::CameraModelId::kPinhole);
    EXPECT_NEAR(camera.params[0], 0.95 * true_focal, 1e-9 * true_focal);
    EXPECT_EQ(camera.params[2], kWidth / 2.0);
  }
  std::string log;
  EXPECT_EQ(RunSynth(Args(Path("bad"), kSeed) + " --initial 4:8", &log), 2);
  EXPECT_NE(log.find("--initial"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(Path("bad")));
}

// --initial R:C:F:D:S: the structured errors, each from its definition. With no per-frame error,
// frame i of n is turned by exactly D * i / (n - 1) degrees (the drift), and each centre keeps
// its offset from the centroid except along the true centres' thinnest axis, shortened by S%.
TEST_F(GthSynth, TheInitialModelDriftsAndSquashesAsAskedFor) {
  const fs::path d = Path("structured");
  ASSERT_EQ(RunSynth(Args(d, kSeed) + " --no-depth --initial 0:0:-8:8:15"), 0);
  const colmap::Reconstruction gt = colmap::ReadReconstruction((d / "gt").string());
  const colmap::Reconstruction initial = colmap::ReadReconstruction((d / "initial").string());
  ASSERT_EQ(initial.images.size(), static_cast<size_t>(kFrames));
  auto centre = [](const colmap::Rigid3d& p) { return Eigen::Vector3d(-(p.rotation.inverse() * p.translation)); };
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& [id, image] : gt.images) mean += centre(image.cam_from_world) / kFrames;
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& [id, image] : gt.images) {
    const Eigen::Vector3d v = centre(image.cam_from_world) - mean;
    scatter += v * v.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> axes(scatter);
  const double scale = SceneScale(gt);
  int i = 0;
  std::vector<Eigen::Vector3d> axes_of_turn;
  for (const auto& [id, image] : initial.images) {
    const colmap::Image& truth = gt.images.at(id);
    const double angle =
        truth.cam_from_world.rotation.angularDistance(image.cam_from_world.rotation) * 180 / M_PI;
    EXPECT_NEAR(angle, 8.0 * i / (kFrames - 1), 1e-6) << image.name;
    const Eigen::Vector3d before = axes.eigenvectors().transpose() * (centre(truth.cam_from_world) - mean);
    const Eigen::Vector3d after = axes.eigenvectors().transpose() * (centre(image.cam_from_world) - mean);
    EXPECT_NEAR(after(0), 0.85 * before(0), 1e-9 * scale) << image.name;
    EXPECT_NEAR(after(1), before(1), 1e-9 * scale) << image.name;
    EXPECT_NEAR(after(2), before(2), 1e-9 * scale) << image.name;
    // The world's turn: R_initial = R_true * W^-1, its axis in the world.
    const Eigen::AngleAxisd turn(image.cam_from_world.rotation.inverse() * truth.cam_from_world.rotation);
    if (i > 0) axes_of_turn.push_back(turn.axis());
    EXPECT_NEAR(initial.cameras.at(image.camera_id).params[0],
                0.92 * gt.cameras.begin()->second.params[0], 1e-9 * kWidth);
    ++i;
  }
  // The axis turns smoothly, by 90 degrees from the first turned frame's to the last's (in the
  // limit; the first turned frame is already 1/11 of the way).
  const double total = std::acos(std::clamp(axes_of_turn.front().dot(axes_of_turn.back()), -1.0, 1.0)) * 180 / M_PI;
  EXPECT_NEAR(total, 90.0 * (kFrames - 2) / (kFrames - 1), 1e-6);
  std::string log;
  for (const char* bad : {"1:2:3:4", "1:2:3:4:5:6", "1:2:x", "1:2:3:"}) {
    EXPECT_EQ(RunSynth(Args(Path("bad"), kSeed) + " --initial " + bad, &log), 2) << bad;
    EXPECT_NE(log.find("R:C:F:D:S"), std::string::npos) << log;
  }
  EXPECT_FALSE(fs::exists(Path("bad")));
}

}  // namespace
}  // namespace gth::synth
