// Bad input of every kind promised in reconstruction_io.h: each must throw gth::Error with one
// line that names the file (and the line for text) and the problem, never crash or allocate
// what a corrupt count asks for.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include "colmap_plugin/reconstruction_io.h"
#include "colmap_test_util.h"
#include "core/check.h"
#include "core/fs.h"
#include "test_util.h"

namespace gth::colmap {
namespace {

namespace fs = std::filesystem;

using gth::testing::ThrowsWith;

Reconstruction SmallModel() {
  testing::SyntheticOptions o;
  o.models = {CameraModelId::kPinhole, CameraModelId::kOpenCV};
  o.cameras_per_model = 1;
  o.num_images = 3;
  o.num_points = 6;
  o.unmatched_points2D = 1;
  return testing::MakeSyntheticReconstruction(o);
}

std::string CamerasBin(const Reconstruction& r) {
  std::ostringstream s;
  WriteCamerasBinary(s, r.cameras);
  return s.str();
}
std::string ImagesBin(const Reconstruction& r) {
  std::ostringstream s;
  WriteImagesBinary(s, r.images);
  return s.str();
}
std::string PointsBin(const Reconstruction& r) {
  std::ostringstream s;
  WritePoints3DBinary(s, r.points3D);
  return s.str();
}

void PutU64At(std::string& bytes, size_t offset, uint64_t v) {
  for (int i = 0; i < 8; ++i) bytes[offset + i] = static_cast<char>((v >> (8 * i)) & 0xff);
}

using BinaryReader = std::function<void(std::istream&, const std::string&)>;
const BinaryReader kReadCameras = [](std::istream& in, const std::string& l) {
  ReadCamerasBinary(in, l);
};
const BinaryReader kReadImages = [](std::istream& in, const std::string& l) {
  ReadImagesBinary(in, l);
};
const BinaryReader kReadPoints = [](std::istream& in, const std::string& l) {
  ReadPoints3DBinary(in, l);
};

::testing::AssertionResult BinaryFails(const BinaryReader& read, const std::string& bytes,
                                       const std::vector<std::string>& needles) {
  std::vector<std::string> all = {"model.bin: "};
  all.insert(all.end(), needles.begin(), needles.end());
  return ThrowsWith(
      [&] {
        std::istringstream in(bytes);
        read(in, "model.bin");
      },
      all);
}

TEST(BadBinary, EveryTruncationIsReported) {
  Reconstruction r = SmallModel();
  const std::pair<BinaryReader, std::string> files[] = {
      {kReadCameras, CamerasBin(r)}, {kReadImages, ImagesBin(r)}, {kReadPoints, PointsBin(r)}};
  for (const auto& [read, bytes] : files) {
    for (size_t n = 0; n < bytes.size(); ++n) {
      // (A cut found by a count check says "corrupt count or truncated file".)
      EXPECT_TRUE(BinaryFails(read, bytes.substr(0, n), {"truncated"})) << "cut at " << n;
    }
    EXPECT_TRUE(BinaryFails(read, bytes + "x", {"1 unexpected trailing bytes"}));
  }
}

TEST(BadBinary, AbsurdCountsAreRejectedBeforeAllocating) {
  Reconstruction r = SmallModel();
  for (uint64_t count : {uint64_t{1} << 62, ~uint64_t{0}, uint64_t{1000}}) {
    std::string cams = CamerasBin(r), imgs = ImagesBin(r), pts = PointsBin(r);
    PutU64At(cams, 0, count);
    PutU64At(imgs, 0, count);
    PutU64At(pts, 0, count);
    EXPECT_TRUE(BinaryFails(kReadCameras, cams, {"corrupt count", "cameras"}));
    EXPECT_TRUE(BinaryFails(kReadImages, imgs, {"corrupt count", "images"}));
    EXPECT_TRUE(BinaryFails(kReadPoints, pts, {"corrupt count", "points3D"}));
  }
  // The points2D count of the first image: after id, pose, camera id and the name.
  std::string imgs = ImagesBin(r);
  const Image& first = r.images.begin()->second;
  PutU64At(imgs, 8 + 4 + 56 + 4 + first.name.size() + 1, uint64_t{1} << 60);
  EXPECT_TRUE(BinaryFails(kReadImages, imgs, {"corrupt count", "points2D of image"}));
  // The track length of the first point: after id, xyz, rgb and error.
  std::string pts = PointsBin(r);
  PutU64At(pts, 8 + 8 + 24 + 3 + 8, ~uint64_t{0} / 2);
  EXPECT_TRUE(BinaryFails(kReadPoints, pts, {"corrupt count", "track elements of point3D"}));
}

TEST(BadBinary, UnknownModelDuplicateIdsAndUnterminatedName) {
  Reconstruction r = SmallModel();
  for (int32_t model : {11, -1, 1000000}) {
    std::string cams = CamerasBin(r);
    for (int i = 0; i < 4; ++i) cams[12 + i] = static_cast<char>((model >> (8 * i)) & 0xff);
    EXPECT_TRUE(BinaryFails(kReadCameras, cams,
                            {"unknown camera model id " + std::to_string(model)}));
  }
  Camera c = r.cameras.begin()->second;
  c.camera_id = 7;
  std::string one = CamerasBin(Reconstruction{{{7, c}}, {}, {}});
  std::string cams = one + one.substr(8);  // two records with id 7
  PutU64At(cams, 0, 2);
  EXPECT_TRUE(BinaryFails(kReadCameras, cams, {"duplicate camera id 7"}));

  // Cut inside a long name: enough bytes for the count check, but no NUL before the end.
  Image image;
  image.image_id = 1;
  image.name = std::string(40, 'x');
  std::ostringstream s;
  WriteImagesBinary(s, std::map<image_t, Image>{{1, image}});
  std::string imgs = s.str();
  EXPECT_TRUE(BinaryFails(kReadImages, imgs.substr(0, 8 + 64 + 20), {"no terminating NUL"}));
}

// --- text

using TextReader = std::function<void(std::istream&, const std::string&)>;
::testing::AssertionResult TextFails(const TextReader& read, const std::string& text, int line,
                                     const std::string& needle) {
  return ThrowsWith(
      [&] {
        std::istringstream in(text);
        read(in, "model.txt");
      },
      {"model.txt:" + std::to_string(line) + ": ", needle});
}
const TextReader kCamerasText = [](std::istream& in, const std::string& l) {
  ReadCamerasText(in, l);
};
const TextReader kImagesText = [](std::istream& in, const std::string& l) {
  ReadImagesText(in, l);
};
const TextReader kPointsText = [](std::istream& in, const std::string& l) {
  ReadPoints3DText(in, l);
};

TEST(BadText, Cameras) {
  const std::string ok = "# c\n1 PINHOLE 640 480 500 500 320 240\n";
  EXPECT_TRUE(TextFails(kCamerasText, ok + "2 FOO 640 480 1 2 3\n", 3,
                        "unknown camera model 'FOO'"));
  EXPECT_TRUE(TextFails(kCamerasText, ok + "2 PINHOLE 640 480 1 2 3\n", 3,
                        "model PINHOLE takes 4 parameters, got 3"));
  EXPECT_TRUE(TextFails(kCamerasText, ok + "2 THIN_PRISM_FISHEYE 64 48 1 2 3 4 5 6 7 8 9 10 11 12 13\n",
                        3, "takes 12 parameters, got 13"));
  EXPECT_TRUE(TextFails(kCamerasText, ok + "2 PINHOLE 640 abc 1 2 3 4\n", 3, "HEIGHT 'abc'"));
  EXPECT_TRUE(TextFails(kCamerasText, ok + "2 PINHOLE 640 480 1 2 3 4x\n", 3, "'4x' is not a number"));
  EXPECT_TRUE(TextFails(kCamerasText, ok + "2 PINHOLE 640 480 1 2 3 1e999\n", 3, "out of range"));
  EXPECT_TRUE(TextFails(kCamerasText, ok + "-2 PINHOLE 640 480 1 2 3 4\n", 3, "CAMERA_ID '-2'"));
  EXPECT_TRUE(TextFails(kCamerasText, ok + "4294967296 PINHOLE 640 480 1 2 3 4\n", 3,
                        "does not fit in 32 bits"));
  EXPECT_TRUE(TextFails(kCamerasText, ok + "\n1 PINHOLE 64 48 1 2 3 4\n", 4, "duplicate camera id 1"));
  EXPECT_TRUE(TextFails(kCamerasText, "1 PINHOLE 640\n", 1, "got 3 fields"));
}

TEST(BadText, Images) {
  const std::string ok = "1 1 0 0 0 0 0 0 1 a.png\n1 2 -1\n";
  EXPECT_TRUE(TextFails(kImagesText, ok + "2 1 0 0 0 0 0 0 1 my image.png\n\n", 3,
                        "does not allow whitespace in image names"));
  EXPECT_TRUE(TextFails(kImagesText, ok + "2 1 0 0 0 0 0 0 1\n\n", 3, "got 9 fields"));
  EXPECT_TRUE(TextFails(kImagesText, ok + "2 1 0 0 0 0 0 0 1 b.png\n1 2 -1 4\n", 4,
                        "POINTS2D has 4 values"));
  EXPECT_TRUE(TextFails(kImagesText, ok + "2 1 0 0 0 0 0 0 1 b.png\n1 2 -7\n", 4,
                        "POINT3D_ID '-7'"));
  EXPECT_TRUE(TextFails(kImagesText, ok + "2 1 0 0 0 nan? 0 0 1 b.png\n\n", 3,
                        "translation 'nan?'"));
  EXPECT_TRUE(TextFails(kImagesText, ok + "1 1 0 0 0 0 0 0 1 b.png\n\n", 3, "duplicate image id 1"));
  EXPECT_TRUE(TextFails(kImagesText, ok + std::string("2 1 0 0 0 0 0 0 1 b\0.png\n\n", 26), 3,
                        "line contains a NUL byte"));
}

TEST(BadText, Points3D) {
  const std::string ok = "# p\n1 0 0 0 1 2 3 0.5 1 0\n";
  EXPECT_TRUE(TextFails(kPointsText, ok + "2 0 0 0 1 2 3 0.5 1 0 2\n", 3, "TRACK has 3 values"));
  EXPECT_TRUE(TextFails(kPointsText, ok + "2 0 0 0 1 256 3 0.5\n", 3, "color 256 is not in 0..255"));
  EXPECT_TRUE(TextFails(kPointsText, ok + "2 0 0 0 1 2 3\n", 3, "got 7 fields"));
  EXPECT_TRUE(TextFails(kPointsText, ok + "1 0 0 0 1 2 3 0.5\n", 3, "duplicate point3D id 1"));
  EXPECT_TRUE(TextFails(kPointsText, ok + "2 0 0 0 1 2 3 0.5 1 -1\n", 3,
                        "track POINT2D_IDX '-1'"));
}

// --- whole models on disk: cross-file problems name the file that holds the bad reference.

class BadModelOnDisk : public ::testing::TestWithParam<Format> {
 protected:
  void SetUp() override {
    dir_ = (tmp_.path() / "model").string();
    good_ = SmallModel();
  }
  std::string File(const std::string& name) const { return (fs::path(dir_) / name).string(); }
  // Writes `rec` file by file (WriteReconstruction would refuse an inconsistent model).
  void WriteRaw(const Reconstruction& rec) {
    fs::create_directories(dir_);
    if (GetParam() == Format::kBinary) {
      WriteCamerasBinary(File("cameras.bin"), rec.cameras);
      WriteImagesBinary(File("images.bin"), rec.images);
      WritePoints3DBinary(File("points3D.bin"), rec.points3D);
    } else {
      WriteCamerasText(File("cameras.txt"), rec.cameras);
      WriteImagesText(File("images.txt"), rec.images);
      WritePoints3DText(File("points3D.txt"), rec.points3D);
    }
  }
  std::string Ext() const { return GetParam() == Format::kBinary ? ".bin" : ".txt"; }

  TempDirectory tmp_{"colmap-bad"};
  std::string dir_;
  Reconstruction good_;
};

TEST_P(BadModelOnDisk, TrackToMissingImage) {
  Reconstruction r = good_;
  r.points3D.begin()->second.track[0].image_id = 777;
  WriteRaw(r);
  EXPECT_TRUE(ThrowsWith([&] { ReadReconstruction(dir_); },
                         {File("points3D" + Ext()), "image 777 does not exist"}));
}

TEST_P(BadModelOnDisk, TrackIndexOutOfRange) {
  Reconstruction r = good_;
  r.points3D.begin()->second.track[0].point2D_idx = 5000;
  WriteRaw(r);
  EXPECT_TRUE(ThrowsWith([&] { ReadReconstruction(dir_); },
                         {File("points3D" + Ext()), "point2D index 5000 is out of range"}));
}

TEST_P(BadModelOnDisk, Point2DToMissingPoint3D) {
  Reconstruction r = good_;
  point3D_t id = r.points3D.begin()->first;
  r.points3D.erase(id);
  WriteRaw(r);
  EXPECT_TRUE(ThrowsWith([&] { ReadReconstruction(dir_); },
                         {File("images" + Ext()), "point3D " + std::to_string(id) +
                                                      " does not exist"}));
}

TEST_P(BadModelOnDisk, ImageOfMissingCamera) {
  Reconstruction r = good_;
  r.images.begin()->second.camera_id = 4040;
  WriteRaw(r);
  EXPECT_TRUE(ThrowsWith([&] { ReadReconstruction(dir_); },
                         {File("images" + Ext()), "camera 4040 does not exist"}));
}

TEST_P(BadModelOnDisk, TruncatedOrMissingFile) {
  WriteRaw(good_);
  std::string path = File("images" + Ext());
  std::string bytes = ReadTextFile(path);
  WriteTextFileAtomic(path, bytes.substr(0, bytes.size() - 5));
  if (GetParam() == Format::kBinary) {
    EXPECT_TRUE(ThrowsWith([&] { ReadReconstruction(dir_); }, {path, "truncated"}));
  } else {
    // Text cut inside the last POINTS2D line: a number or the triple count breaks, on that line.
    EXPECT_TRUE(ThrowsWith([&] { ReadReconstruction(dir_); }, {path + ":"}));
  }
  fs::remove(path);
  EXPECT_TRUE(ThrowsWith([&] { ReadReconstruction(dir_); }, {dir_, "no COLMAP model"}));
  EXPECT_TRUE(ThrowsWith([&] { ReadImagesBinary(path); }, {path, "file not found"}));
  EXPECT_TRUE(ThrowsWith([&] { ReadReconstruction(dir_ + "/nope"); }, {"nope", "not a folder"}));
}

TEST_P(BadModelOnDisk, WritersRefuseWhatTheFormatCannotHold) {
  Reconstruction r = good_;
  r.cameras.begin()->second.params.push_back(1);
  EXPECT_TRUE(ThrowsWith([&] { WriteReconstruction(dir_, r, GetParam()); },
                         {dir_, "refusing to write an inconsistent model", "parameters"}));
  EXPECT_FALSE(fs::exists(dir_ + "/cameras" + Ext()));
  EXPECT_TRUE(ThrowsWith([&] { WriteCamerasBinary(File("c.bin"), r.cameras); },
                         {File("c.bin"), "takes 4 parameters, got 5"}));
  EXPECT_TRUE(ThrowsWith([&] { WriteCamerasText(File("c.txt"), r.cameras); },
                         {File("c.txt"), "takes 4 parameters, got 5"}));
  EXPECT_FALSE(fs::exists(File("c.bin")));
  Reconstruction spaced = good_;
  spaced.images.begin()->second.name = "with space.png";
  EXPECT_TRUE(ThrowsWith([&] { WriteImagesText(File("i.txt"), spaced.images); },
                         {File("i.txt"), "contains whitespace"}));
  // Binary holds such names (COLMAP's binary reader reads up to the NUL).
  std::stringstream s;
  WriteImagesBinary(s, spaced.images);
  EXPECT_EQ(ReadImagesBinary(s).begin()->second.name, "with space.png");
}

INSTANTIATE_TEST_SUITE_P(Formats, BadModelOnDisk,
                         ::testing::Values(Format::kBinary, Format::kText),
                         [](const ::testing::TestParamInfo<Format>& info) {
                           return info.param == Format::kBinary ? "Binary" : "Text";
                         });

}  // namespace
}  // namespace gth::colmap
