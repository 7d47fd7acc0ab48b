#include "sfm/cameras.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/check.h"
#include "image/preprocess.h"

namespace gth::sfm {
namespace {

image::ImageGeometry Geometry(int w, int h, image::VggtMode mode) {
  image::VggtPreprocessOptions o;
  o.mode = mode;
  image::VggtBatch b = image::PreprocessVggt({image::RgbImage(w, h, 100)}, o);
  return b.geometry[0];
}

TEST(DecodePoseEncoding, QuaternionTranslationAndFov) {
  Tensor e({1, 9});
  // 90 degrees about z, unnormalised (x, y, z, w) = (0, 0, 2, 2); fov_h = fov_w = 90 degrees.
  const float v[9] = {1, 2, 3, 0, 0, 2, 2, static_cast<float>(M_PI / 2), static_cast<float>(M_PI / 2)};
  for (int i = 0; i < 9; ++i) e[i] = v[i];
  std::vector<NetworkCamera> c = DecodePoseEncoding(e, 518, 392);
  const Eigen::Matrix3d r = c[0].cam_from_world.rotation.toRotationMatrix();
  EXPECT_NEAR(r(0, 1), -1, 1e-6);
  EXPECT_NEAR(r(1, 0), 1, 1e-6);
  EXPECT_NEAR(r(2, 2), 1, 1e-6);
  EXPECT_EQ(c[0].cam_from_world.translation, Eigen::Vector3d(1, 2, 3));
  EXPECT_NEAR(c[0].fx, 259, 1e-4);  // (W/2) / tan(45 deg)
  EXPECT_NEAR(c[0].fy, 196, 1e-4);
  EXPECT_EQ(c[0].cx, 259);
  EXPECT_EQ(c[0].cy, 196);
}

TEST(DecodePoseEncoding, ClampsDegenerateFieldOfView) {
  Tensor e({1, 9});
  e[6] = 1;  // identity rotation, fov 0
  std::vector<Notice> warnings;
  std::vector<NetworkCamera> c = DecodePoseEncoding(e, 100, 100, &warnings);
  EXPECT_TRUE(std::isfinite(c[0].fx));
  // Both fields of view in one notice: one a frame, so that the frames can be counted.
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_EQ(warnings[0].subject, "frame 0");
  EXPECT_NE(warnings[0].text.find("rad vertical and "), std::string::npos) << warnings[0].text;
}

// Hand-computed: 640x480 in crop mode -> 518x392 (no crop), so x = (u + 0.5) * 640 / 518.
TEST(PinholeInOriginal, CropLandscape) {
  image::ImageGeometry g = Geometry(640, 480, image::VggtMode::kCrop);
  ASSERT_EQ(g.resized_width, 518);
  ASSERT_EQ(g.resized_height, 392);
  NetworkCamera c{{}, 400, 410, 259, 196};
  Eigen::Vector4d p = PinholeInOriginal(c, g);
  EXPECT_NEAR(p[0], 400 * 640.0 / 518, 1e-9);
  EXPECT_NEAR(p[1], 410 * 480.0 / 392, 1e-9);
  EXPECT_NEAR(p[2], 259.5 * 640.0 / 518, 1e-9);  // 320.6178
  EXPECT_NEAR(p[3], 196.5 * 480.0 / 392, 1e-9);  // 240.6122
}

// 480x640 in crop mode -> 518x686 resized, 84 rows cropped at the top, network 518x518.
TEST(PinholeInOriginal, CropPortraitUndoesTheCrop) {
  image::ImageGeometry g = Geometry(480, 640, image::VggtMode::kCrop);
  ASSERT_EQ(g.resized_height, 686);
  ASSERT_EQ(g.crop_top, 84);
  NetworkCamera c{{}, 400, 400, 259, 259};
  Eigen::Vector4d p = PinholeInOriginal(c, g);
  EXPECT_NEAR(p[0], 400 * 480.0 / 518, 1e-9);
  EXPECT_NEAR(p[1], 400 * 640.0 / 686, 1e-9);
  EXPECT_NEAR(p[2], 259.5 * 480.0 / 518, 1e-9);
  EXPECT_NEAR(p[3], (259.5 + 84) * 640.0 / 686, 1e-9);  // 320.466
}

// 480x640 in pad mode -> 392x518 resized, 63 white columns on each side, network 518x518.
TEST(PinholeInOriginal, PadPortraitUndoesThePadding) {
  image::ImageGeometry g = Geometry(480, 640, image::VggtMode::kPad);
  ASSERT_EQ(g.resized_width, 392);
  ASSERT_EQ(g.pad_left, 63);
  ASSERT_EQ(g.pad_top, 0);
  NetworkCamera c{{}, 400, 400, 259, 259};
  Eigen::Vector4d p = PinholeInOriginal(c, g);
  EXPECT_NEAR(p[0], 400 * 480.0 / 392, 1e-9);
  EXPECT_NEAR(p[2], (259.5 - 63) * 480.0 / 392, 1e-9);  // 240.612
  EXPECT_NEAR(p[3], 259.5 * 640.0 / 518, 1e-9);
}

TEST(UnprojectPixel, InvertsProjection) {
  NetworkCamera c;
  c.cam_from_world.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()));
  c.cam_from_world.translation = Eigen::Vector3d(0.1, -0.2, 0.5);
  c.fx = 300;
  c.fy = 310;
  c.cx = 259;
  c.cy = 196;
  const Eigen::Vector3d x = UnprojectPixel(c, 100, 50, 2.5);
  const Eigen::Vector3d xc = c.cam_from_world * x;
  EXPECT_NEAR(xc.z(), 2.5, 1e-12);
  EXPECT_NEAR(c.fx * xc.x() / xc.z() + c.cx, 100, 1e-9);
  EXPECT_NEAR(c.fy * xc.y() / xc.z() + c.cy, 50, 1e-9);
}

// The message of the gth::Error `fn` throws ("" when none).
template <typename Fn>
std::string ErrorOf(Fn fn) {
  try {
    fn();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(ParseCameraParams, ColmapsOrderPerModelAndOneLineOtherwise) {
  using colmap::CameraModelId;
  EXPECT_EQ(ParseCameraParams("1520.4, 1525.9,302.32 ,246.87", CameraModelId::kPinhole),
            (std::vector<double>{1520.4, 1525.9, 302.32, 246.87}));
  EXPECT_EQ(ParseCameraParams("800,320,240", CameraModelId::kSimplePinhole), (std::vector<double>{800, 320, 240}));
  EXPECT_EQ(ParseCameraParams("800,320,240,-0.1", CameraModelId::kSimpleRadial).size(), 4u);
  EXPECT_EQ(ParseCameraParams("800,320,240,-0.1,0.01", CameraModelId::kRadial).size(), 5u);
  EXPECT_EQ(ParseCameraParams("800,810,320,240,-0.1,0.01,0.001,0", CameraModelId::kOpenCV).size(), 8u);
  EXPECT_EQ(ErrorOf([] { ParseCameraParams("1520.4,302.32,246.87", CameraModelId::kPinhole); }),
            "--camera-params: PINHOLE takes 4 values (fx,fy,cx,cy), got 3");
  EXPECT_EQ(ErrorOf([] { ParseCameraParams("800,3x0,240", CameraModelId::kSimplePinhole); }),
            "--camera-params: '3x0' is not a number (give f,cx,cy, comma-separated)");
  EXPECT_EQ(ErrorOf([] { ParseCameraParams("800,,240", CameraModelId::kSimplePinhole); }),
            "--camera-params: '' is not a number (give f,cx,cy, comma-separated)");
  EXPECT_EQ(ErrorOf([] { ParseCameraParams("-800,320,240", CameraModelId::kSimplePinhole); }),
            "--camera-params: the focal length must be positive, got -800");
  EXPECT_NE(ErrorOf([] { ParseCameraParams("800,320,nan", CameraModelId::kSimplePinhole); }), "");
  EXPECT_NE(ErrorOf([] { ParseCameraParams("800,320,240", CameraModelId::kOpenCVFisheye); }).find("is not one of"),
            std::string::npos);
}

TEST(FocalDisagreementWarning, OneLineBeyondTheBoundOnly) {
  const std::vector<std::string> names{"a.jpg", "b.jpg", "c.jpg"};
  // Within 20% either way, or unknown: nothing.
  EXPECT_EQ(FocalDisagreementWarning({{1000, 1190}, {1000, 840}, {0, 5000}}, names), "");
  const std::vector<std::pair<double, double>> focals{{1000, 1300}, {1000, 1100}, {1000, 600}};
  const FocalComparison c = CompareFocals(focals);
  EXPECT_EQ(c.known, 3);
  EXPECT_EQ(c.over, 2);
  EXPECT_EQ(c.at, 2);
  EXPECT_NEAR(c.largest, 1000 / 600.0 - 1, 1e-12);
  EXPECT_EQ(FocalDisagreementWarning(focals, names),
            "the network's focal length differs from the known one by more than 20% in 2 of 3 image(s) (most: "
            "c.jpg, known 1000.0 px, network 600.0 px): the known camera is used (docs/cameras.md)");
}

}  // namespace
}  // namespace gth::sfm
