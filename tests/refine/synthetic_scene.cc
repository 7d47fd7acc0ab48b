#include "synthetic_scene.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <map>
#include <optional>
#include <random>
#include <sstream>

#include "core/geometry.h"
#include "refine/camera_models.h"
#include "test_util.h"

namespace gth::refine::testing {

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
