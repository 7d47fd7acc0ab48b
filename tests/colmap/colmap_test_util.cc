#include "colmap_test_util.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>

#include "test_util.h"

namespace gth::colmap::testing {

namespace {

int NumParams(CameraModelId m) { return CameraModelNumParams(m); }

// Plausible parameters: focal lengths ~500, principal point near the centre, small distortion;
// full-precision random doubles so that formatting is really exercised.
std::vector<double> MakeParams(CameraModelId model, int width, int height, std::mt19937& rng) {
  std::uniform_real_distribution<double> jitter(-1, 1);
  double f = 500 + 20 * jitter(rng);
  double cx = width / 2.0 + 3 * jitter(rng), cy = height / 2.0 + 3 * jitter(rng);
  std::vector<double> p;
  switch (model) {
    case CameraModelId::kSimplePinhole:
    case CameraModelId::kSimpleRadial:
    case CameraModelId::kRadial:
    case CameraModelId::kSimpleRadialFisheye:
    case CameraModelId::kRadialFisheye:
      p = {f, cx, cy};
      break;
    default:
      p = {f, f * (1 + 0.01 * jitter(rng)), cx, cy};
      break;
  }
  while (static_cast<int>(p.size()) < NumParams(model)) p.push_back(1e-3 * jitter(rng));
  return p;
}

bool Near(double a, double b, double rel) {
  if (rel == 0) return a == b || (std::isnan(a) && std::isnan(b));
  return std::abs(a - b) <= rel * std::max(std::abs(a), std::abs(b));
}

}  // namespace

Reconstruction MakeSyntheticReconstruction(const SyntheticOptions& options) {
  std::mt19937 rng(options.seed);
  std::uniform_real_distribution<double> unit(-1, 1);
  Reconstruction rec;
  std::vector<CameraModelId> models = options.models;
  if (models.empty()) {
    for (int m = 0; m <= 10; ++m) models.push_back(*CameraModelFromId(m));
  }
  std::vector<camera_t> camera_ids;
  camera_t next_camera = 3;
  for (CameraModelId model : models) {
    for (int k = 0; k < options.cameras_per_model; ++k) {
      Camera c;
      c.camera_id = next_camera;
      next_camera += 2;  // non-contiguous ids
      c.model_id = model;
      c.width = 640;
      c.height = 480;
      c.params = MakeParams(model, 640, 480, rng);
      camera_ids.push_back(c.camera_id);
      rec.cameras[c.camera_id] = c;
    }
  }

  std::vector<Eigen::Vector3d> points(options.num_points);
  for (auto& p : points) p = 0.8 * gth::testing::Draw3([&] { return unit(rng); }, [&] { return unit(rng); }, [&] { return unit(rng); });

  // point index -> track; filled while projecting.
  std::vector<std::vector<TrackElement>> tracks(points.size());
  std::vector<point3D_t> point_ids(points.size());
  for (size_t j = 0; j < points.size(); ++j) point_ids[j] = 10 + 7 * j;

  for (int i = 0; i < options.num_images; ++i) {
    Image image;
    image.image_id = static_cast<image_t>(5 + 3 * i);
    image.camera_id = camera_ids[static_cast<size_t>(i) % camera_ids.size()];
    std::ostringstream name;
    name << "frame_" << i << ".png";
    image.name = name.str();
    double angle = 2 * M_PI * i / options.num_images;
    Eigen::Vector3d center(4 * std::cos(angle), 4 * std::sin(angle), 1.0 + 0.1 * unit(rng));
    Eigen::Vector3d z = (-center).normalized();
    Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
    Eigen::Vector3d y = z.cross(x);
    Eigen::Matrix3d r;
    r.row(0) = x;
    r.row(1) = y;
    r.row(2) = z;
    image.cam_from_world.rotation = Eigen::Quaterniond(r).normalized();
    image.cam_from_world.translation = -(image.cam_from_world.rotation * center);

    const Camera& cam = rec.cameras.at(image.camera_id);
    Eigen::Matrix3d k = CalibrationMatrix(cam);
    std::vector<std::pair<Eigen::Vector2d, int>> obs;  // (xy, point index or -1)
    for (size_t j = 0; j < points.size(); ++j) {
      Eigen::Vector3d pc = image.cam_from_world * points[j];
      if (pc.z() <= 0.1) continue;
      Eigen::Vector3d uv = k * (pc / pc.z());
      if (uv.x() < 0 || uv.y() < 0 || uv.x() >= cam.width || uv.y() >= cam.height) continue;
      obs.push_back({uv.head<2>(), static_cast<int>(j)});
    }
    std::uniform_real_distribution<double> ux(0, 640), uy(0, 480);
    for (int u = 0; u < options.unmatched_points2D; ++u) {
      obs.push_back({gth::testing::Draw2([&] { return ux(rng); }, [&] { return uy(rng); }), -1});
    }
    std::shuffle(obs.begin(), obs.end(), rng);
    for (size_t idx = 0; idx < obs.size(); ++idx) {
      Point2D p;
      p.xy = obs[idx].first;
      if (obs[idx].second >= 0) {
        size_t j = static_cast<size_t>(obs[idx].second);
        p.point3D_id = point_ids[j];
        tracks[j].push_back({image.image_id, static_cast<uint32_t>(idx)});
      }
      image.points2D.push_back(p);
    }
    rec.images[image.image_id] = image;
  }

  std::uniform_int_distribution<int> color(0, 255);
  std::uniform_real_distribution<double> err(0.05, 2.0);
  for (size_t j = 0; j < points.size(); ++j) {
    if (tracks[j].empty()) continue;
    Point3D p;
    p.xyz = points[j];
    for (int c = 0; c < 3; ++c) p.color[c] = static_cast<uint8_t>(color(rng));
    p.error = err(rng);
    p.track = tracks[j];
    std::shuffle(p.track.begin(), p.track.end(), rng);
    rec.points3D[point_ids[j]] = p;
  }
  // Images that saw no point keep their -1 points2D; unreferenced point ids are simply absent.
  return rec;
}

::testing::AssertionResult ReconstructionsEqual(const Reconstruction& a, const Reconstruction& b,
                                                double rel, double quat_tol) {
  auto fail = [] { return ::testing::AssertionFailure(); };
  if (a.cameras.size() != b.cameras.size()) {
    return fail() << "cameras: " << a.cameras.size() << " vs " << b.cameras.size();
  }
  for (const auto& [id, ca] : a.cameras) {
    auto it = b.cameras.find(id);
    if (it == b.cameras.end()) return fail() << "camera " << id << " missing";
    const Camera& cb = it->second;
    if (ca.camera_id != cb.camera_id || ca.model_id != cb.model_id || ca.width != cb.width ||
        ca.height != cb.height || ca.params.size() != cb.params.size()) {
      return fail() << "camera " << id << ": id/model/size/param count differ";
    }
    for (size_t k = 0; k < ca.params.size(); ++k) {
      if (!Near(ca.params[k], cb.params[k], rel)) {
        return fail() << "camera " << id << " param " << k << ": " << ca.params[k] << " vs "
                      << cb.params[k];
      }
    }
  }
  if (a.images.size() != b.images.size()) {
    return fail() << "images: " << a.images.size() << " vs " << b.images.size();
  }
  for (const auto& [id, ia] : a.images) {
    auto it = b.images.find(id);
    if (it == b.images.end()) return fail() << "image " << id << " missing";
    const Image& ib = it->second;
    if (ia.image_id != ib.image_id || ia.camera_id != ib.camera_id || ia.name != ib.name ||
        ia.points2D.size() != ib.points2D.size()) {
      return fail() << "image " << id << ": id/camera/name/point count differ ('" << ia.name
                    << "' vs '" << ib.name << "')";
    }
    const Eigen::Vector4d qa = ia.cam_from_world.rotation.coeffs();
    const Eigen::Vector4d qb = ib.cam_from_world.rotation.coeffs();
    for (int k = 0; k < 4; ++k) {
      bool ok = quat_tol > 0 ? std::abs(qa[k] - qb[k]) <= quat_tol : Near(qa[k], qb[k], rel);
      if (!ok) return fail() << "image " << id << " quaternion coeff " << k << ": " << qa[k]
                             << " vs " << qb[k];
    }
    for (int k = 0; k < 3; ++k) {
      if (!Near(ia.cam_from_world.translation[k], ib.cam_from_world.translation[k], rel)) {
        return fail() << "image " << id << " translation " << k;
      }
    }
    for (size_t k = 0; k < ia.points2D.size(); ++k) {
      const Point2D& pa = ia.points2D[k];
      const Point2D& pb = ib.points2D[k];
      if (!Near(pa.xy.x(), pb.xy.x(), rel) || !Near(pa.xy.y(), pb.xy.y(), rel) ||
          pa.point3D_id != pb.point3D_id) {
        return fail() << "image " << id << " point2D " << k << " differs";
      }
    }
  }
  if (a.points3D.size() != b.points3D.size()) {
    return fail() << "points3D: " << a.points3D.size() << " vs " << b.points3D.size();
  }
  for (const auto& [id, pa] : a.points3D) {
    auto it = b.points3D.find(id);
    if (it == b.points3D.end()) return fail() << "point3D " << id << " missing";
    const Point3D& pb = it->second;
    for (int k = 0; k < 3; ++k) {
      if (!Near(pa.xyz[k], pb.xyz[k], rel)) return fail() << "point3D " << id << " xyz " << k;
    }
    if (pa.color != pb.color) return fail() << "point3D " << id << " color";
    if (!Near(pa.error, pb.error, rel)) return fail() << "point3D " << id << " error";
    if (pa.track.size() != pb.track.size()) return fail() << "point3D " << id << " track size";
    for (size_t k = 0; k < pa.track.size(); ++k) {
      if (pa.track[k].image_id != pb.track[k].image_id ||
          pa.track[k].point2D_idx != pb.track[k].point2D_idx) {
        return fail() << "point3D " << id << " track element " << k;
      }
    }
  }
  return ::testing::AssertionSuccess();
}

bool HaveColmap() {
  static const bool have = gth::testing::RunCommand("command -v colmap") == 0;
  return have;
}

std::string SharedDataDir() {
  const char* env = std::getenv("GTH_SHARED_DATA");
  std::string dir = env && *env ? env : gth::testing::SourcePath("../shared/data");
  std::error_code ec;
  return std::filesystem::is_directory(dir, ec) ? dir : std::string();
}

int RunColmap(const std::string& args, std::string* output) {
  return gth::testing::RunCommand("colmap " + args, output);
}

std::vector<std::array<double, 6>> ReadPlyVertices(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in) << path;
  std::string line;
  size_t count = 0;
  struct Prop {
    std::string type, name;
  };
  std::vector<Prop> props;
  bool in_vertex = false;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    if (word == "format") {
      std::string f;
      ls >> f;
      EXPECT_EQ(f, "binary_little_endian");
    } else if (word == "element") {
      std::string name;
      ls >> name >> count;
      in_vertex = name == "vertex";
      EXPECT_TRUE(in_vertex) << "unexpected element " << name;
    } else if (word == "property" && in_vertex) {
      Prop p;
      ls >> p.type >> p.name;
      props.push_back(p);
    } else if (word == "end_header") {
      break;
    }
  }
  auto size_of = [](const std::string& t) -> size_t {
    if (t == "float" || t == "float32" || t == "int" || t == "uint") return 4;
    if (t == "double" || t == "float64") return 8;
    if (t == "uchar" || t == "uint8" || t == "char") return 1;
    if (t == "short" || t == "ushort") return 2;
    ADD_FAILURE() << "PLY type " << t;
    return 0;
  };
  std::vector<std::array<double, 6>> out(count);
  for (size_t v = 0; v < count; ++v) {
    for (const Prop& p : props) {
      size_t n = size_of(p.type);
      unsigned char buf[8] = {0};
      in.read(reinterpret_cast<char*>(buf), static_cast<std::streamsize>(n));
      double value = 0;
      if (p.type == "float" || p.type == "float32") {
        float f;
        std::memcpy(&f, buf, 4);
        value = f;
      } else if (p.type == "double" || p.type == "float64") {
        std::memcpy(&value, buf, 8);
      } else if (n == 1) {
        value = buf[0];
      }
      static const std::map<std::string, int> slot = {{"x", 0},   {"y", 1},     {"z", 2},
                                                      {"red", 3}, {"green", 4}, {"blue", 5}};
      auto it = slot.find(p.name);
      if (it != slot.end()) out[v][static_cast<size_t>(it->second)] = value;
    }
  }
  EXPECT_TRUE(in) << path << ": PLY data truncated";
  in.peek();
  EXPECT_TRUE(in.eof()) << path << ": bytes after the PLY data";
  return out;
}

}  // namespace gth::colmap::testing
