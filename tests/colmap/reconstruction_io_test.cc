// Round trips of our own writers and readers, the text conventions (header, locale, precision,
// order), the data-model helpers against closed forms, PLY, and ValidateReconstruction.
#include "colmap_plugin/reconstruction_io.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <locale>
#include <sstream>

#include "colmap_test_util.h"
#include "core/check.h"
#include "core/fs.h"
#include "test_util.h"

namespace gth::colmap {
namespace {

using testing::MakeSyntheticReconstruction;
using testing::ReconstructionsEqual;

testing::SyntheticOptions Small(int num_images, int num_points, unsigned seed = 1) {
  testing::SyntheticOptions o;
  o.num_images = num_images;
  o.num_points = num_points;
  o.seed = seed;
  return o;
}

enum class Sink { kStream, kFile };

struct RoundTripCase {
  Format format;
  Sink sink;
};

std::string CaseName(const ::testing::TestParamInfo<RoundTripCase>& info) {
  return std::string(info.param.format == Format::kBinary ? "Binary" : "Text") +
         (info.param.sink == Sink::kStream ? "Stream" : "File");
}

class RoundTripTest : public ::testing::TestWithParam<RoundTripCase> {};

Reconstruction RoundTrip(const Reconstruction& rec, Format format, Sink sink) {
  Reconstruction out;
  if (sink == Sink::kStream) {
    std::stringstream cams, imgs, pts;
    if (format == Format::kBinary) {
      WriteCamerasBinary(cams, rec.cameras);
      WriteImagesBinary(imgs, rec.images);
      WritePoints3DBinary(pts, rec.points3D);
      out.cameras = ReadCamerasBinary(cams);
      out.images = ReadImagesBinary(imgs);
      out.points3D = ReadPoints3DBinary(pts);
    } else {
      WriteCamerasText(cams, rec.cameras);
      WriteImagesText(imgs, rec.images);
      WritePoints3DText(pts, rec.points3D);
      out.cameras = ReadCamerasText(cams);
      out.images = ReadImagesText(imgs);
      out.points3D = ReadPoints3DText(pts);
    }
  } else {
    TempDirectory tmp("colmap-rt");
    std::string dir = (tmp.path() / "model").string();
    WriteReconstruction(dir, rec, format);
    EXPECT_EQ(DetectModelFormat(dir), format);
    out = ReadReconstruction(dir);
    // Nothing but the three files (the atomic writes leave no temporaries).
    int files = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
      (void)e;
      ++files;
    }
    EXPECT_EQ(files, 3);
  }
  return out;
}

TEST_P(RoundTripTest, AllFieldsSurvive) {
  const RoundTripCase c = GetParam();
  Reconstruction rec = MakeSyntheticReconstruction();
  ASSERT_EQ(rec.cameras.size(), 22u);  // two of every model id 0..10
  ASSERT_GT(rec.points3D.size(), 40u);
  ASSERT_TRUE(ValidateReconstruction(rec).empty());
  // Values the formats must carry too: an unknown error, extreme and tiny magnitudes.
  rec.points3D.begin()->second.error = -1;
  rec.points3D.begin()->second.xyz = Eigen::Vector3d(1e-300, -123456789.123456789, 5e300);
  rec.cameras.begin()->second.width = (1ull << 40) + 7;  // u64 in both formats
  Reconstruction back = RoundTrip(rec, c.format, c.sink);
  if (c.format == Format::kBinary) {
    EXPECT_TRUE(ReconstructionsEqual(back, rec, 0));
  } else {
    EXPECT_TRUE(ReconstructionsEqual(back, rec, 1e-12));
  }
}

TEST_P(RoundTripTest, EmptyModel) {
  const RoundTripCase c = GetParam();
  Reconstruction back = RoundTrip(Reconstruction(), c.format, c.sink);
  EXPECT_TRUE(back.cameras.empty() && back.images.empty() && back.points3D.empty());
}

INSTANTIATE_TEST_SUITE_P(Formats, RoundTripTest,
                         ::testing::Values(RoundTripCase{Format::kBinary, Sink::kStream},
                                           RoundTripCase{Format::kBinary, Sink::kFile},
                                           RoundTripCase{Format::kText, Sink::kStream},
                                           RoundTripCase{Format::kText, Sink::kFile}),
                         CaseName);

TEST(TextFormat, TextIsExactWithSeventeenDigits) {
  // 17 significant digits identify every double, so text is in fact exact as well.
  Reconstruction rec = MakeSyntheticReconstruction(Small(8, 60, 7));
  Reconstruction back = RoundTrip(rec, Format::kText, Sink::kStream);
  EXPECT_TRUE(ReconstructionsEqual(back, rec, 0));
}

// A locale that writes 1.234,5 would break the files; the writer must not use the stream's.
struct CommaDecimal : std::numpunct<char> {
  char do_decimal_point() const override { return ','; }
  char do_thousands_sep() const override { return '.'; }
  std::string do_grouping() const override { return "\3"; }
};

TEST(TextFormat, IgnoresTheStreamLocaleAndRestoresIt) {
  Reconstruction rec = MakeSyntheticReconstruction(Small(3, 10));
  std::stringstream cams, imgs, pts;
  std::locale comma(std::locale::classic(), new CommaDecimal);
  for (std::stringstream* s : {&cams, &imgs, &pts}) {
    s->imbue(comma);
    s->precision(3);
  }
  WriteCamerasText(cams, rec.cameras);
  WriteImagesText(imgs, rec.images);
  WritePoints3DText(pts, rec.points3D);
  for (std::stringstream* s : {&cams, &imgs, &pts}) {
    std::istringstream lines(s->str());
    std::string line;
    int data_lines = 0;
    while (std::getline(lines, line)) {
      if (line.empty() || line[0] == '#') continue;  // the headers have commas of their own
      ++data_lines;
      EXPECT_EQ(line.find(','), std::string::npos) << line;
    }
    EXPECT_GT(data_lines, 2);
    EXPECT_EQ(s->precision(), 3);
    EXPECT_EQ(std::use_facet<std::numpunct<char>>(s->getloc()).decimal_point(), ',');
  }
  Reconstruction back;
  back.cameras = ReadCamerasText(cams);
  back.images = ReadImagesText(imgs);
  back.points3D = ReadPoints3DText(pts);
  EXPECT_TRUE(ReconstructionsEqual(back, rec, 0));
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) lines.push_back(line);
  return lines;
}

TEST(TextFormat, HeadersCountsAndIdOrder) {
  testing::SyntheticOptions options = Small(4, 20);
  options.models = {CameraModelId::kPinhole};
  options.cameras_per_model = 3;
  Reconstruction rec = MakeSyntheticReconstruction(options);
  std::stringstream cams, imgs, pts;
  WriteCamerasText(cams, rec.cameras);
  WriteImagesText(imgs, rec.images);
  WritePoints3DText(pts, rec.points3D);
  std::vector<std::string> c = Lines(cams.str()), i = Lines(imgs.str()), p = Lines(pts.str());
  ASSERT_GE(c.size(), 3u);
  EXPECT_EQ(c[0], "# Camera list with one line of data per camera:");
  EXPECT_EQ(c[1], "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]");
  EXPECT_EQ(c[2], "# Number of cameras: 3");
  EXPECT_EQ(c.size(), 3u + 3u);
  uint64_t obs = rec.NumObservations();
  std::ostringstream mean_obs, mean_track;
  mean_obs.precision(17);
  mean_track.precision(17);
  mean_obs << static_cast<double>(obs) / 4;
  mean_track << static_cast<double>(obs) / static_cast<double>(rec.points3D.size());
  ASSERT_GE(i.size(), 4u);
  EXPECT_EQ(i[0], "# Image list with two lines of data per image:");
  EXPECT_EQ(i[1], "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME");
  EXPECT_EQ(i[2], "#   POINTS2D[] as (X, Y, POINT3D_ID)");
  EXPECT_EQ(i[3], "# Number of images: 4, mean observations per image: " + mean_obs.str());
  EXPECT_EQ(i.size(), 4u + 2 * 4u);
  ASSERT_GE(p.size(), 3u);
  EXPECT_EQ(p[0], "# 3D point list with one line of data per point:");
  EXPECT_EQ(p[1], "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)");
  EXPECT_EQ(p[2], "# Number of points: " + std::to_string(rec.points3D.size()) +
                      ", mean track length: " + mean_track.str());
  // Data lines ascend by id; invalid point3D ids are written as -1.
  auto ids_ascend = [](const std::vector<std::string>& lines, size_t first, size_t step) {
    uint64_t last = 0;
    for (size_t k = first; k < lines.size(); k += step) {
      uint64_t id = std::stoull(lines[k]);
      if (k > first && id <= last) return false;
      last = id;
    }
    return true;
  };
  EXPECT_TRUE(ids_ascend(c, 3, 1));
  EXPECT_TRUE(ids_ascend(i, 4, 2));
  EXPECT_TRUE(ids_ascend(p, 3, 1));
  EXPECT_NE(i[5].find(" -1"), std::string::npos);
  // "%.17g": 17 significant digits, no trailing zeros, integers without a decimal point.
  Reconstruction one;
  one.cameras[1] = Camera{1, CameraModelId::kSimplePinhole, 800, 600, {0.1, 400, 300}};
  std::stringstream s;
  WriteCamerasText(s, one.cameras);
  EXPECT_EQ(Lines(s.str()).back(), "1 SIMPLE_PINHOLE 800 600 0.10000000000000001 400 300");
}

TEST(TextFormat, ReadsCommentsBlankLinesCrlfAndEmptyPoints2D) {
  std::istringstream cams(
      "# comment\r\n\r\n  1 PINHOLE 640 480 500 501 320 240\r\n# Number of cameras: 1\r\n");
  auto cameras = ReadCamerasText(cams);
  ASSERT_EQ(cameras.size(), 1u);
  EXPECT_EQ(cameras.at(1).params, (std::vector<double>{500, 501, 320, 240}));
  // An image whose POINTS2D line is empty, one with points, and a last one without the line.
  std::istringstream imgs(
      "# header\n"
      "1 1 0 0 0 0 0 1 1 a.png\n"
      "\n"
      "2 0.5 0.5 0.5 0.5 1 2 3 1 b.png\n"
      "10.5 20.25 -1 1 2 7\n"
      "3 1 0 0 0 0 0 0 1 c.png");
  auto images = ReadImagesText(imgs);
  ASSERT_EQ(images.size(), 3u);
  EXPECT_TRUE(images.at(1).points2D.empty());
  ASSERT_EQ(images.at(2).points2D.size(), 2u);
  EXPECT_EQ(images.at(2).points2D[0].point3D_id, kInvalidPoint3DId);
  EXPECT_EQ(images.at(2).points2D[1].point3D_id, 7u);
  EXPECT_EQ(images.at(2).points2D[0].xy, Eigen::Vector2d(10.5, 20.25));
  EXPECT_EQ(images.at(2).cam_from_world.rotation.w(), 0.5);
  EXPECT_EQ(images.at(3).name, "c.png");
}

TEST(Rigid3d, MatchesClosedForms) {
  // 90 degrees about z: x -> y, y -> -x.
  Rigid3d t;
  t.rotation = Eigen::Quaterniond(std::sqrt(0.5), 0, 0, std::sqrt(0.5));
  t.translation = Eigen::Vector3d(1, 2, 3);
  Eigen::Matrix3x4d expected;
  expected << 0, -1, 0, 1, 1, 0, 0, 2, 0, 0, 1, 3;
  EXPECT_TRUE(t.ToMatrix().isApprox(expected, 1e-15));
  EXPECT_TRUE((t * Eigen::Vector3d(1, 0, 0)).isApprox(Eigen::Vector3d(1, 3, 3), 1e-15));
  Rigid3d inv = t.Inverse();
  // x = R^T (y - t): the image of (1, 3, 3) goes back to (1, 0, 0).
  EXPECT_TRUE((inv * Eigen::Vector3d(1, 3, 3)).isApprox(Eigen::Vector3d(1, 0, 0), 1e-15));
  // Camera centre: cam_from_world * C = 0.
  Image image;
  image.cam_from_world = t;
  EXPECT_NEAR((t * image.ProjectionCenter()).norm(), 0, 1e-15);
  EXPECT_TRUE(image.ProjectionCenter().isApprox(Eigen::Vector3d(-2, 1, -3), 1e-15));
  // A non-unit quaternion is normalised by the helpers (COLMAP normalises on reading).
  Rigid3d scaled = t;
  scaled.rotation.coeffs() *= 2;
  EXPECT_TRUE(scaled.ToMatrix().isApprox(expected, 1e-15));
}

TEST(CameraModels, TableIsComplete) {
  const std::pair<const char*, int> expected[] = {
      {"SIMPLE_PINHOLE", 3}, {"PINHOLE", 4},         {"SIMPLE_RADIAL", 4},
      {"RADIAL", 5},         {"OPENCV", 8},          {"OPENCV_FISHEYE", 8},
      {"FULL_OPENCV", 12},   {"FOV", 5},             {"SIMPLE_RADIAL_FISHEYE", 4},
      {"RADIAL_FISHEYE", 5}, {"THIN_PRISM_FISHEYE", 12}};
  for (int id = 0; id <= 10; ++id) {
    std::optional<CameraModelId> m = CameraModelFromId(id);
    ASSERT_TRUE(m);
    EXPECT_EQ(static_cast<int>(*m), id);
    EXPECT_STREQ(CameraModelName(*m), expected[id].first);
    EXPECT_EQ(CameraModelNumParams(*m), expected[id].second);
    EXPECT_EQ(CameraModelFromName(expected[id].first), m);
  }
  EXPECT_FALSE(CameraModelFromId(11));
  EXPECT_FALSE(CameraModelFromId(-1));
  EXPECT_FALSE(CameraModelFromName("pinhole"));
}

TEST(Ply, BinaryLittleEndianVertices) {
  Reconstruction rec = MakeSyntheticReconstruction(Small(4, 30));
  TempDirectory tmp("colmap-ply");
  for (PlyCoordinates coords : {PlyCoordinates::kFloat, PlyCoordinates::kDouble}) {
    std::string path = (tmp.path() / "points.ply").string();
    WritePly(path, rec, coords);
    std::string bytes = ReadTextFile(path);
    std::string type = coords == PlyCoordinates::kFloat ? "float" : "double";
    std::string header = "ply\nformat binary_little_endian 1.0\nelement vertex " +
                         std::to_string(rec.points3D.size()) + "\nproperty " + type +
                         " x\nproperty " + type + " y\nproperty " + type +
                         " z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
                         "end_header\n";
    ASSERT_EQ(bytes.substr(0, header.size()), header);
    EXPECT_EQ(bytes.size(), header.size() + rec.points3D.size() *
                                                (coords == PlyCoordinates::kFloat ? 15 : 27));
    auto vertices = testing::ReadPlyVertices(path);
    ASSERT_EQ(vertices.size(), rec.points3D.size());
    size_t v = 0;
    for (const auto& [id, p] : rec.points3D) {
      for (int k = 0; k < 3; ++k) {
        double want = coords == PlyCoordinates::kFloat ? static_cast<float>(p.xyz[k]) : p.xyz[k];
        EXPECT_EQ(vertices[v][k], want);
        EXPECT_EQ(vertices[v][3 + k], p.color[k]);
      }
      ++v;
    }
  }
}

// Every problem ValidateReconstruction promises to find, one mutation at a time.
TEST(Validate, FindsEachInconsistency) {
  const Reconstruction good = MakeSyntheticReconstruction(Small(4, 20));
  ASSERT_TRUE(ValidateReconstruction(good).empty());
  const image_t image_id = good.images.begin()->first;
  const point3D_t point_id = good.points3D.begin()->first;
  struct Case {
    const char* name;
    std::function<void(Reconstruction&)> mutate;
    ModelProblem::Where where;
    const char* needle;
  };
  using W = ModelProblem::Where;
  const Case cases[] = {
      {"missing camera", [&](Reconstruction& r) { r.images.at(image_id).camera_id = 999; },
       W::kImages, "camera 999 does not exist"},
      {"param count", [](Reconstruction& r) { r.cameras.begin()->second.params.pop_back(); },
       W::kCameras, "parameters, got"},
      {"camera key", [](Reconstruction& r) { r.cameras.begin()->second.camera_id += 1000; },
       W::kCameras, "stored under key"},
      {"track image",
       [&](Reconstruction& r) { r.points3D.at(point_id).track[0].image_id = 4242; },
       W::kPoints3D, "image 4242 does not exist"},
      {"track index",
       [&](Reconstruction& r) { r.points3D.at(point_id).track[0].point2D_idx = 100000; },
       W::kPoints3D, "out of range"},
      {"back reference",
       [&](Reconstruction& r) {
         const TrackElement& el = r.points3D.at(point_id).track[0];
         r.images.at(el.image_id).points2D[el.point2D_idx].point3D_id = kInvalidPoint3DId;
       },
       W::kPoints3D, "refers to point3D -1"},
      {"dangling point2D",
       [&](Reconstruction& r) { r.points3D.erase(point_id); }, W::kImages, "does not exist"},
      {"duplicate element",
       [&](Reconstruction& r) {
         auto& track = r.points3D.at(point_id).track;
         track.push_back(track[0]);
       },
       W::kPoints3D, "already in the track"},
      {"duplicate name",
       [&](Reconstruction& r) { r.images.rbegin()->second.name = r.images.begin()->second.name; },
       W::kImages, "is also the name of image"},
      {"empty name", [&](Reconstruction& r) { r.images.at(image_id).name.clear(); }, W::kImages,
       "empty name"},
      {"zero quaternion",
       [&](Reconstruction& r) { r.images.at(image_id).cam_from_world.rotation.coeffs().setZero(); },
       W::kImages, "zero quaternion"},
      {"nan pose",
       [&](Reconstruction& r) { r.images.at(image_id).cam_from_world.translation.x() = NAN; },
       W::kImages, "non-finite pose"},
      {"reserved id",
       [&](Reconstruction& r) { r.points3D[kInvalidPoint3DId] = Point3D(); }, W::kPoints3D,
       "reserved"},
  };
  for (const Case& c : cases) {
    Reconstruction r = good;
    c.mutate(r);
    std::vector<ModelProblem> problems = ValidateReconstruction(r);
    ASSERT_FALSE(problems.empty()) << c.name;
    bool found = false;
    for (const ModelProblem& p : problems) {
      found = found || (p.where == c.where && p.message.find(c.needle) != std::string::npos);
      EXPECT_EQ(p.message.find('\n'), std::string::npos);
    }
    EXPECT_TRUE(found) << c.name << ": first problem was '" << problems[0].message << "'";
  }
  // The limit is honoured.
  Reconstruction bad = good;
  for (auto& [id, image] : bad.images) image.camera_id = 999;
  EXPECT_EQ(ValidateReconstruction(bad, 2).size(), 2u);
}

// The fuzzer's committed seeds (tests/data/fuzz/colmap, written by tests/fuzz/make_seeds.cc) are
// valid inputs of the reader their first byte selects, so fuzzing starts from real models.
TEST(FuzzSeeds, EveryColmapSeedParsesWithItsReader) {
  int seen = 0;
  for (const auto& e : std::filesystem::directory_iterator(gth::testing::DataPath("fuzz/colmap"))) {
    const std::string bytes = ReadTextFile(e.path().string());
    ASSERT_FALSE(bytes.empty()) << e.path();
    std::istringstream in(bytes.substr(1));
    const std::string label = e.path().filename().string();
    switch (bytes[0]) {
      case 0: EXPECT_NO_THROW(ReadCamerasBinary(in, label)) << label; break;
      case 1: EXPECT_NO_THROW(ReadImagesBinary(in, label)) << label; break;
      case 2: EXPECT_NO_THROW(ReadPoints3DBinary(in, label)) << label; break;
      case 3: EXPECT_NO_THROW(ReadCamerasText(in, label)) << label; break;
      case 4: EXPECT_NO_THROW(ReadImagesText(in, label)) << label; break;
      case 5: EXPECT_NO_THROW(ReadPoints3DText(in, label)) << label; break;
      default: ADD_FAILURE() << label << ": selector byte " << int(bytes[0]);
    }
    ++seen;
  }
  EXPECT_GE(seen, 6);
}

}  // namespace
}  // namespace gth::colmap
