#include "synthetic_scene.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <cstdlib>
#include <random>
#include <sstream>

#include "core/check.h"
#include "core/geometry.h"
#include "core/parallel.h"
#include "refine/camera_models.h"
#include "test_util.h"

namespace gth::refine::testing {

namespace {

colmap::Rigid3d LookAt(const Eigen::Vector3d& center, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - center).normalized();
  Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ());
  if (x.norm() < 1e-9) x = Eigen::Vector3d::UnitX();
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d world_from_cam;
  world_from_cam << x, y, z;
  colmap::Rigid3d pose;
  pose.rotation = Eigen::Quaterniond(world_from_cam.transpose());
  pose.translation = -(world_from_cam.transpose() * center);
  return pose;
}

Eigen::Vector3d RandomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Vector3d v = gth::testing::Draw3([&] { return n(rng); }, [&] { return n(rng); }, [&] { return n(rng); });
  return v.normalized();
}

// A random multi-scale texture: blobs and bars of log-uniform size (mostly small, so that most
// SIFT keypoints are small-scale and their positions barely drift under perspective) over a
// smooth random background, lightly blurred.
cv::Mat RandomTexture(int size, cv::RNG& rng) {
  cv::Mat tex(size, size, CV_8UC3);
  rng.fill(tex, cv::RNG::UNIFORM, cv::Scalar::all(40), cv::Scalar::all(215));
  cv::GaussianBlur(tex, tex, cv::Size(0, 0), size / 80.0);
  const int num_marks = size * size / 300;
  for (int i = 0; i < num_marks; ++i) {
    const cv::Point c(rng.uniform(0, size), rng.uniform(0, size));
    const cv::Scalar color(rng.uniform(0, 256), rng.uniform(0, 256), rng.uniform(0, 256));
    const int r = static_cast<int>(std::exp(rng.uniform(std::log(2.0), std::log(size / 24.0))));
    if (i % 3 == 0) {
      cv::rectangle(tex, cv::Rect(c.x, c.y, r, r * rng.uniform(1, 3)), color, cv::FILLED);
    } else {
      cv::circle(tex, c, r, color, i % 5 == 0 ? 2 : cv::FILLED, cv::LINE_AA);
    }
  }
  cv::GaussianBlur(tex, tex, cv::Size(0, 0), 0.8);
  return tex;
}

const cv::Mat& Texture(const TexturedRectangle& r) {
  return *static_cast<const cv::Mat*>(r.texture.get());
}

TexturedRectangle MakeRectangle(const Eigen::Vector3d& origin,
                                const Eigen::Vector3d& u,
                                const Eigen::Vector3d& v,
                                int texture_size,
                                cv::RNG& rng) {
  TexturedRectangle r;
  r.origin = origin;
  r.u = u;
  r.v = v;
  r.normal = u.cross(v).normalized();
  r.texture = std::make_shared<cv::Mat>(RandomTexture(texture_size, rng));
  return r;
}

void AddBox(const Eigen::Vector3d& lo,
            const Eigen::Vector3d& hi,
            cv::RNG& rng,
            std::vector<TexturedRectangle>* out) {
  const Eigen::Vector3d d = hi - lo;
  const Eigen::Vector3d ex(d.x(), 0, 0), ey(0, d.y(), 0), ez(0, 0, d.z());
  const std::vector<std::array<Eigen::Vector3d, 3>> faces = {
      {lo, ex, ez}, {lo + ey, ex, ez}, {lo, ey, ez}, {lo + ex, ey, ez}, {lo + ez, ex, ey}};
  for (const auto& f : faces) out->push_back(MakeRectangle(f[0], f[1], f[2], 512, rng));
}

// Nearest hit along center + t ray, t > 0.
const TexturedRectangle* Intersect(const TexturedScene& scene,
                                   const Eigen::Vector3d& center,
                                   const Eigen::Vector3d& ray,
                                   double* t_hit,
                                   double* a_hit,
                                   double* b_hit) {
  double best = 1e30;
  const TexturedRectangle* hit = nullptr;
  for (const TexturedRectangle& rect : scene.rectangles) {
    const double denom = rect.normal.dot(ray);
    if (std::abs(denom) < 1e-12) continue;
    const double t = rect.normal.dot(rect.origin - center) / denom;
    if (t <= 0 || t >= best) continue;
    const Eigen::Vector3d q = center + t * ray - rect.origin;
    const double a = q.dot(rect.u) / rect.u.squaredNorm();
    const double b = q.dot(rect.v) / rect.v.squaredNorm();
    if (a < 0 || a > 1 || b < 0 || b > 1) continue;
    best = t;
    hit = &rect;
    *a_hit = a;
    *b_hit = b;
  }
  *t_hit = best;
  return hit;
}

}  // namespace

colmap::Reconstruction MakeRing(const RingOptions& options) {
  colmap::Reconstruction rec;
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> jitter(-1, 1);
  for (int i = 0; i < options.num_images; ++i) {
    const colmap::camera_t camera_id = options.shared_camera ? 1 : i + 1;
    if (!rec.cameras.count(camera_id)) {
      colmap::Camera camera;
      camera.camera_id = camera_id;
      camera.model_id = options.model;
      camera.width = options.width;
      camera.height = options.height_px;
      const double cx = options.width / 2.0, cy = options.height_px / 2.0;
      switch (options.model) {
        case colmap::CameraModelId::kSimplePinhole:
          camera.params = {options.focal, cx, cy};
          break;
        case colmap::CameraModelId::kSimpleRadial:
          camera.params = {options.focal, cx, cy, 0};
          break;
        default:
          camera.params = {options.focal, options.focal, cx, cy};
          break;
      }
      rec.cameras[camera_id] = camera;
    }
    const double step = options.arc_deg >= 360
                            ? options.arc_deg / options.num_images
                            : options.arc_deg / std::max(1, options.num_images - 1);
    const double angle = (i * step) * M_PI / 180.0;
    const Eigen::Vector3d center(options.radius * std::cos(angle), options.radius * std::sin(angle),
                                 options.height + options.height_jitter * jitter(rng));
    const Eigen::Vector3d target =
        options.target +
        options.target_jitter * gth::testing::Draw3([&] { return jitter(rng); }, [&] { return jitter(rng); }, [&] { return 0.5 * jitter(rng); });
    colmap::Image image;
    image.image_id = i + 1;
    image.camera_id = camera_id;
    char name[32];
    std::snprintf(name, sizeof(name), "img_%03d.png", i);
    image.name = name;
    image.cam_from_world = LookAt(center, target);
    rec.images[image.image_id] = image;
  }
  return rec;
}

void AddProjectedPoints(
    int num_points, double extent, double noise_px, uint64_t seed, colmap::Reconstruction* rec) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> xy(-extent, extent), z(0, 2 * extent);
  std::normal_distribution<double> noise(0, noise_px);
  colmap::point3D_t next_id = rec->points3D.empty() ? 1 : rec->points3D.rbegin()->first + 1;
  for (int p = 0; p < num_points; ++p) {
    const Eigen::Vector3d x = gth::testing::Draw3([&] { return xy(rng); }, [&] { return xy(rng); }, [&] { return z(rng); });
    colmap::Point3D point;
    point.xyz = x;
    std::vector<std::pair<colmap::image_t, Eigen::Vector2d>> seen;
    for (auto& [id, image] : rec->images) {
      const colmap::Camera& camera = rec->cameras.at(image.camera_id);
      Eigen::Vector2d px;
      if (!ProjectPoint(camera, image.cam_from_world, x, &px)) continue;
      if (px.x() < 0 || px.y() < 0 || px.x() >= camera.width || px.y() >= camera.height) continue;
      seen.emplace_back(id, px + gth::testing::Draw2([&] { return noise(rng); }, [&] { return noise(rng); }));
    }
    if (seen.size() < 2) continue;
    for (const auto& [id, px] : seen) {
      colmap::Image& image = rec->images.at(id);
      colmap::Point2D p2;
      p2.xy = px;
      p2.point3D_id = next_id;
      point.track.push_back({id, static_cast<uint32_t>(image.points2D.size())});
      image.points2D.push_back(p2);
    }
    rec->points3D[next_id++] = point;
  }
}

TexturedScene MakeTexturedScene(uint64_t seed) {
  cv::RNG rng(seed);
  TexturedScene scene;
  scene.rectangles.push_back(MakeRectangle(Eigen::Vector3d(-2.5, -2.5, 0), Eigen::Vector3d(5, 0, 0),
                                           Eigen::Vector3d(0, 5, 0), 2048, rng));
  AddBox({-1.2, -0.9, 0}, {-0.2, 0.3, 0.9}, rng, &scene.rectangles);
  AddBox({0.3, -0.2, 0}, {1.1, 0.9, 1.3}, rng, &scene.rectangles);
  AddBox({-0.4, 0.6, 0}, {0.2, 1.4, 0.5}, rng, &scene.rectangles);
  return scene;
}

bool RayCast(const TexturedScene& scene,
             const colmap::Camera& camera,
             const colmap::Rigid3d& cam_from_world,
             const Eigen::Vector2d& pixel,
             Eigen::Vector3d* point_in_world) {
  const Eigen::Vector2d n = PixelToNormalized(camera, pixel);
  const Eigen::Vector3d ray =
      cam_from_world.rotation.conjugate() * Eigen::Vector3d(n.x(), n.y(), 1);
  const Eigen::Vector3d center = CameraCenter(cam_from_world);
  double t, a, b;
  if (!Intersect(scene, center, ray, &t, &a, &b)) return false;
  *point_in_world = center + t * ray;
  return true;
}

void RenderTexturedScene(const TexturedScene& scene,
                         const colmap::Reconstruction& rec,
                         const std::string& dir) {
  std::filesystem::create_directories(dir);
  for (const auto& [id, image] : rec.images) {
    const colmap::Camera& camera = rec.cameras.at(image.camera_id);
    const int w = static_cast<int>(camera.width), h = static_cast<int>(camera.height);
    // 2x supersampling, then an area downscale (anti-aliasing).
    constexpr int kSuper = 2;
    cv::Mat big(h * kSuper, w * kSuper, CV_8UC3, cv::Scalar(20, 20, 20));
    const Eigen::Vector3d center = CameraCenter(image.cam_from_world);
    const Eigen::Quaterniond world_from_cam = image.cam_from_world.rotation.conjugate();
    ParallelFor(big.rows, 16, [&](int64_t row_begin, int64_t row_end) {
      for (int r = static_cast<int>(row_begin); r < row_end; ++r) {
        for (int c = 0; c < big.cols; ++c) {
          const Eigen::Vector2d pixel((c + 0.5) / kSuper, (r + 0.5) / kSuper);
          const Eigen::Vector2d n = PixelToNormalized(camera, pixel);
          const Eigen::Vector3d ray = world_from_cam * Eigen::Vector3d(n.x(), n.y(), 1);
          double t, a, b;
          const TexturedRectangle* hit = Intersect(scene, center, ray, &t, &a, &b);
          if (!hit) continue;
          // Bilinear texture lookup (texel centres at integer positions).
          const cv::Mat& tex = Texture(*hit);
          const double tx = a * (tex.cols - 1), ty = b * (tex.rows - 1);
          const int x0 = std::min(static_cast<int>(tx), tex.cols - 2);
          const int y0 = std::min(static_cast<int>(ty), tex.rows - 2);
          const double fx = tx - x0, fy = ty - y0;
          const cv::Vec3b& p00 = tex.at<cv::Vec3b>(y0, x0);
          const cv::Vec3b& p01 = tex.at<cv::Vec3b>(y0, x0 + 1);
          const cv::Vec3b& p10 = tex.at<cv::Vec3b>(y0 + 1, x0);
          const cv::Vec3b& p11 = tex.at<cv::Vec3b>(y0 + 1, x0 + 1);
          cv::Vec3b& out = big.at<cv::Vec3b>(r, c);
          for (int k = 0; k < 3; ++k) {
            const double value = (1 - fy) * ((1 - fx) * p00[k] + fx * p01[k]) +
                                 fy * ((1 - fx) * p10[k] + fx * p11[k]);
            out[k] = static_cast<uint8_t>(std::clamp(value + 0.5, 0.0, 255.0));
          }
        }
      }
    });
    cv::Mat out;
    cv::resize(big, out, cv::Size(w, h), 0, 0, cv::INTER_AREA);
    GTH_CHECK(cv::imwrite((std::filesystem::path(dir) / image.name).string(), out));
  }
}

double MedianBaseline(const colmap::Reconstruction& rec) {
  std::vector<Eigen::Vector3d> centers;
  for (const auto& [id, image] : rec.images) centers.push_back(CameraCenter(image.cam_from_world));
  std::vector<double> nearest;
  for (size_t i = 0; i < centers.size(); ++i) {
    double best = 1e300;
    for (size_t j = 0; j < centers.size(); ++j) {
      const double d = (centers[i] - centers[j]).norm();
      if (j != i && d > 1e-12 && d < best) best = d;
    }
    if (best < 1e300) nearest.push_back(best);
  }
  if (nearest.empty()) return 0;
  std::sort(nearest.begin(), nearest.end());
  return nearest[nearest.size() / 2];
}

double SceneScale(const colmap::Reconstruction& rec) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& [id, image] : rec.images) mean += CameraCenter(image.cam_from_world);
  mean /= std::max<size_t>(1, rec.images.size());
  double sum = 0;
  for (const auto& [id, image] : rec.images) {
    sum += (CameraCenter(image.cam_from_world) - mean).squaredNorm();
  }
  return std::sqrt(sum / std::max<size_t>(1, rec.images.size()));
}

void PerturbPoses(double rotation_deg,
                  double translation,
                  uint64_t seed,
                  colmap::Reconstruction* rec) {
  std::mt19937_64 rng(seed);
  for (auto& [id, image] : rec->images) {
    const Eigen::Vector3d center = CameraCenter(image.cam_from_world);
    const Eigen::Quaterniond delta(Eigen::AngleAxisd(rotation_deg * M_PI / 180, RandomUnit(rng)));
    image.cam_from_world.rotation = (delta * image.cam_from_world.rotation).normalized();
    const Eigen::Vector3d moved = center + translation * RandomUnit(rng);
    image.cam_from_world.translation = -(image.cam_from_world.rotation * moved);
  }
}

std::string SharedDataDir() {
  const char* env = std::getenv("GTH_SHARED_DATA");
  if (env && *env) return env;
  return gth::testing::SourcePath("../shared/data");
}

std::vector<std::string> EnvWords(const char* name, const char* fallback) {
  const char* env = std::getenv(name);
  std::istringstream in(env && *env ? env : fallback);
  std::vector<std::string> words;
  for (std::string w; in >> w;) words.push_back(w);
  return words;
}

PoseErrors ComparePoses(const colmap::Reconstruction& est,
                        const colmap::Reconstruction& gt,
                        const std::set<std::string>& align_on) {
  std::map<std::string, const colmap::Image*> gt_by_name;
  for (const auto& [id, image] : gt.images) gt_by_name[image.name] = &image;
  std::vector<Eigen::Vector3d> src, dst, align_src, align_dst;
  std::vector<std::pair<const colmap::Image*, const colmap::Image*>> matched;
  for (const auto& [id, image] : est.images) {
    auto it = gt_by_name.find(image.name);
    if (it == gt_by_name.end()) continue;
    matched.emplace_back(&image, it->second);
    src.push_back(CameraCenter(image.cam_from_world));
    dst.push_back(CameraCenter(it->second->cam_from_world));
    if (align_on.empty() || align_on.count(image.name)) {
      align_src.push_back(src.back());
      align_dst.push_back(dst.back());
    }
  }
  PoseErrors errors;
  errors.num_images = static_cast<int>(matched.size());
  if (align_src.size() < 3) return errors;
  const std::optional<Sim3d> sim = EstimateSim3Umeyama(align_src, align_dst);
  if (!sim) {
    // Centres that fix no rotation: errors no bound can pass.
    errors.max_rotation_deg = errors.mean_rotation_deg = errors.max_position =
        errors.mean_position = errors.ate_rmse = std::numeric_limits<double>::infinity();
    return errors;
  }
  errors.scale = sim->scale;
  const size_t n = src.size();
  std::vector<Eigen::Matrix3d> r_est(n), r_gt(n);
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  double sum_sq = 0;
  for (size_t i = 0; i < n; ++i) {
    r_est[i] = matched[i].first->cam_from_world.rotation.normalized().toRotationMatrix();
    r_gt[i] = matched[i].second->cam_from_world.rotation.normalized().toRotationMatrix();
    if (align_on.empty() || align_on.count(matched[i].first->name)) {
      sum += r_gt[i].transpose() * r_est[i];
    }
    const double pos = (dst[i] - *sim * src[i]).norm();
    // The estimated orientation in gt's frame: R_cam_from_world_est * R^T.
    const double rot = RotationAngleDeg(r_gt[i].transpose() * r_est[i] * sim->rotation.transpose());
    errors.per_image.push_back({matched[i].first->name, rot, pos});
    errors.max_rotation_deg = std::max(errors.max_rotation_deg, rot);
    errors.mean_rotation_deg += rot / n;
    errors.max_position = std::max(errors.max_position, pos);
    errors.mean_position += pos / n;
    sum_sq += pos * pos;
  }
  errors.ate_rmse = std::sqrt(sum_sq / n);
  // The orientations' own alignment: the chordal mean Q of R_gt^T R_est (R_est = R_gt Q) over the
  // images of `align_on`.
  const Eigen::Matrix3d q = NearestRotation(sum);
  int pairs = 0;
  for (size_t i = 0; i < n; ++i) {
    const double rot = RotationAngleDeg(r_gt[i].transpose() * r_est[i] * q.transpose());
    errors.per_image[i].rotation_aligned_deg = rot;
    errors.mean_rotation_aligned_deg += rot / n;
    errors.max_rotation_aligned_deg = std::max(errors.max_rotation_aligned_deg, rot);
    for (size_t j = i + 1; j < n; ++j) {
      errors.mean_relative_rotation_deg += RotationAngleDeg(
          (r_gt[i] * r_gt[j].transpose()).transpose() * (r_est[i] * r_est[j].transpose()));
      ++pairs;
    }
  }
  errors.mean_relative_rotation_deg /= std::max(pairs, 1);
  return errors;
}

}  // namespace gth::refine::testing
