// Writes the fuzzers' seed corpora (committed under tests/data/fuzz/) so that a fresh clone
// fuzzes from valid inputs of every kind the readers take:
//   build-fuzz/fuzz/make_seeds tests/data/fuzz
// colmap/: a small consistent model in each of the six files, binary and text, each prefixed by
// the byte that selects its reader in colmap_model_fuzzer (0..2 binary, 3..5 text). images/:
// small images in every format and layout DecodeImage takes (8/16-bit, gray/RGB/RGBA, EXIF,
// progressive JPEG, TIFF, BMP, WebP, PNM).
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "colmap_plugin/reconstruction_io.h"

namespace fs = std::filesystem;
using namespace gth::colmap;

namespace {

void Save(const fs::path& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
  std::printf("%s (%zu bytes)\n", path.c_str(), bytes.size());
}

Reconstruction SmallModel() {
  Reconstruction rec;
  Camera pinhole{1, CameraModelId::kPinhole, 64, 48, {50, 52, 32, 24}};
  Camera radial{2, CameraModelId::kSimpleRadial, 80, 60, {70, 40, 30, 0.01}};
  rec.cameras = {{1, pinhole}, {2, radial}};
  for (image_t id = 1; id <= 3; ++id) {
    Image im;
    im.image_id = id;
    im.camera_id = id == 3 ? 2 : 1;
    im.name = "img" + std::to_string(id) + ".png";
    im.cam_from_world.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * id, Eigen::Vector3d::UnitY()));
    im.cam_from_world.translation = Eigen::Vector3d(0.2 * id, 0, 1);
    rec.images[id] = im;
  }
  for (point3D_t pid = 1; pid <= 4; ++pid) {
    Point3D pt;
    pt.xyz = Eigen::Vector3d(0.1 * pid, -0.2, 3);
    pt.color << 10 * pid, 20, 30;
    pt.error = 0.5;
    for (image_t id = 1; id <= 3; ++id) {
      if (id == 3 && pid % 2) continue;
      Image& im = rec.images.at(id);
      pt.track.push_back({id, static_cast<uint32_t>(im.points2D.size())});
      Point2D p;
      p.xy = Eigen::Vector2d(10 + pid, 20 + id);
      p.point3D_id = pid;
      im.points2D.push_back(p);
    }
    rec.points3D[pid] = pt;
  }
  Point2D untracked;
  untracked.xy = Eigen::Vector2d(5, 6);
  rec.images.at(1).points2D.push_back(untracked);
  return rec;
}

void ColmapSeeds(const fs::path& dir) {
  fs::create_directories(dir);
  const Reconstruction rec = SmallModel();
  std::ostringstream s[6];
  WriteCamerasBinary(s[0], rec.cameras);
  WriteImagesBinary(s[1], rec.images);
  WritePoints3DBinary(s[2], rec.points3D);
  WriteCamerasText(s[3], rec.cameras);
  WriteImagesText(s[4], rec.images);
  WritePoints3DText(s[5], rec.points3D);
  const char* names[6] = {"cameras.bin", "images.bin", "points3D.bin", "cameras.txt", "images.txt", "points3D.txt"};
  for (int i = 0; i < 6; ++i) Save(dir / names[i], std::string(1, static_cast<char>(i)) + s[i].str());
  // Empty models are valid too.
  Save(dir / "empty_cameras.bin", std::string(1, '\0') + std::string(8, '\0'));
  Save(dir / "empty_images.txt", std::string(1, '\4') + "# no images\n");
}

std::string Encode(const std::string& ext, const cv::Mat& m, const std::vector<int>& params = {}) {
  std::vector<uint8_t> buf;
  if (!cv::imencode(ext, m, buf, params)) std::fprintf(stderr, "cannot encode %s\n", ext.c_str());
  return std::string(buf.begin(), buf.end());
}

// A JPEG with an APP1 Exif segment carrying an orientation (big-endian TIFF block).
std::string WithExifOrientation(const std::string& jpeg, int orientation) {
  const std::string tiff = std::string("MM\0*\0\0\0\x08", 8) + std::string("\0\x01", 2) +
                           std::string("\x01\x12\0\x03\0\0\0\x01\0", 9) + static_cast<char>(orientation) +
                           std::string("\0\0", 2) + std::string(4, '\0');
  const std::string payload = std::string("Exif\0\0", 6) + tiff;
  const size_t len = payload.size() + 2;
  std::string app1 = "\xFF\xE1";
  app1 += static_cast<char>(len >> 8);
  app1 += static_cast<char>(len & 0xFF);
  return jpeg.substr(0, 2) + app1 + payload + jpeg.substr(2);
}

void ImageSeeds(const fs::path& dir) {
  fs::create_directories(dir);
  cv::Mat bgr(12, 16, CV_8UC3), gray(12, 16, CV_8UC1), bgra(12, 16, CV_8UC4), bgr16(12, 16, CV_16UC3);
  cv::randu(bgr, 0, 256);
  cv::randu(gray, 0, 256);
  cv::randu(bgra, 0, 256);
  cv::randu(bgr16, 0, 65536);
  Save(dir / "rgb.png", Encode(".png", bgr));
  Save(dir / "gray.png", Encode(".png", gray));
  Save(dir / "rgba.png", Encode(".png", bgra));
  Save(dir / "rgb16.png", Encode(".png", bgr16));
  const std::string jpeg = Encode(".jpg", bgr, {cv::IMWRITE_JPEG_QUALITY, 90});
  Save(dir / "rgb.jpg", jpeg);
  Save(dir / "gray.jpg", Encode(".jpg", gray));
  Save(dir / "progressive.jpg", Encode(".jpg", bgr, {cv::IMWRITE_JPEG_PROGRESSIVE, 1}));
  Save(dir / "exif6.jpg", WithExifOrientation(jpeg, 6));
  Save(dir / "rgb.tif", Encode(".tif", bgr));
  Save(dir / "rgba16.tif", Encode(".tif", [&] {
         cv::Mat m;
         bgra.convertTo(m, CV_16U, 257);
         return m;
       }()));
  Save(dir / "rgb.bmp", Encode(".bmp", bgr));
  Save(dir / "rgb.webp", Encode(".webp", bgr, {cv::IMWRITE_WEBP_QUALITY, 80}));
  Save(dir / "rgb.ppm", Encode(".ppm", bgr));
  Save(dir / "gray.pgm", Encode(".pgm", gray));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s <tests/data/fuzz>\n", argv[0]);
    return 2;
  }
  ColmapSeeds(fs::path(argv[1]) / "colmap");
  ImageSeeds(fs::path(argv[1]) / "images");
  return 0;
}
