#include "synth/trajectory.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <random>

#include "core/check.h"
#include "refine/camera_models.h"
#include "synth/scene.h"

namespace gth::synth {

namespace {

constexpr double kDeg = M_PI / 180;

// A smooth random function with values in [-1, 1]: three sines of random phase and weight at
// `base`, 2 `base` and 3 `base` radians a unit of x, so periodic with period 2 pi / base.
class SmoothWave {
 public:
  SmoothWave(double base, std::mt19937_64& rng) : base_(base) {
    std::uniform_real_distribution<double> weight(0.3, 1), phase(0, 2 * M_PI);
    double total = 0;
    for (int k = 0; k < 3; ++k) {
      weights_[k] = weight(rng) / (k + 1);
      phases_[k] = phase(rng);
      total += weights_[k];
    }
    for (double& w : weights_) w /= total;
  }
  double operator()(double x) const {
    double sum = 0;
    for (int k = 0; k < 3; ++k) sum += weights_[k] * std::sin((k + 1) * base_ * x + phases_[k]);
    return sum;
  }

 private:
  double base_;
  std::array<double, 3> weights_, phases_;
};

// A walker's smooth random sway along the path (s in metres): of the eye height, the heading
// and the pitch. Pose: the camera at `ground` (x, y), heading `yaw_rad` (from +x), swayed.
struct Sway {
  SmoothWave height, yaw, pitch;
  explicit Sway(double base, std::mt19937_64& rng)
      : height(base, rng), yaw(base, rng), pitch(base, rng) {}
  colmap::Rigid3d Pose(const Eigen::Vector2d& ground, double yaw_rad, double s) const {
    constexpr double kEyeHeight = 1.6, kPitchDeg = -8;
    const Eigen::Vector3d center(ground.x(), ground.y(), kEyeHeight + 0.05 * height(s));
    const double y = yaw_rad + 4 * kDeg * yaw(s);
    const double p = (kPitchDeg + 3 * pitch(s)) * kDeg;
    return LookAt(center, center + Eigen::Vector3d(std::cos(y) * std::cos(p),
                                                   std::sin(y) * std::cos(p), std::sin(p)));
  }
};

// A polyline densely sampling a path, with its cumulative length, sampled again evenly by
// length.
struct DensePath {
  std::vector<Eigen::Vector2d> points;
  std::vector<double> yaw;     // heading at each point, radians
  std::vector<double> length;  // from the first point

  void Add(const Eigen::Vector2d& p, double heading) {
    length.push_back(points.empty() ? 0 : length.back() + (p - points.back()).norm());
    points.push_back(p);
    yaw.push_back(heading);
  }
  // The point (and heading) at length s, linearly between the samples.
  void At(double s, Eigen::Vector2d* p, double* heading) const {
    const size_t j = std::min<size_t>(
        std::max<size_t>(std::upper_bound(length.begin(), length.end(), s) - length.begin(), 1),
        points.size() - 1);
    const double span = length[j] - length[j - 1];
    const double f = span > 0 ? std::clamp((s - length[j - 1]) / span, 0.0, 1.0) : 0;
    *p = points[j - 1] + f * (points[j] - points[j - 1]);
    // Headings are unwrapped along the path, so interpolating them is safe.
    *heading = yaw[j - 1] + f * (yaw[j] - yaw[j - 1]);
  }
};

std::vector<colmap::Rigid3d> OrbitPoses(int num_frames, uint64_t seed) {
  RingOptions ring;
  ring.num_images = num_frames;
  ring.radius = Courtyard::kPathRadius;
  ring.height = 2.3;
  ring.target = Eigen::Vector3d(0, 0, 0.6);
  ring.target_jitter = 0.5;
  ring.height_jitter = 0.3;
  ring.smooth_jitter = true;
  ring.seed = seed;
  return RingPoses(ring);
}

// Once around a rounded square (a superellipse |x|^4 + |y|^4 = a^4, which stays within the free
// ring) with a gentle random wobble, counter-clockwise, looking ahead and 15 degrees towards the
// middle so that the central objects are in view as well as the outer ones.
std::vector<colmap::Rigid3d> LoopPoses(int num_frames, uint64_t seed) {
  std::mt19937_64 rng(seed);
  constexpr double kHalfSide = 5.3, kWobble = 0.3, kInwardDeg = 15;
  const SmoothWave wobble(2, rng);
  constexpr int kDense = 20000;
  std::vector<Eigen::Vector2d> ring(kDense);
  for (int i = 0; i < kDense; ++i) {
    const double phi = 2 * M_PI * i / kDense;
    const double c = std::cos(phi), s = std::sin(phi);
    const double r =
        kHalfSide / std::pow(std::pow(c, 4) + std::pow(s, 4), 0.25) + kWobble * wobble(phi);
    ring[i] = Eigen::Vector2d(r * c, r * s);
  }
  DensePath path;
  double heading = 0;
  for (int i = 0; i <= kDense; ++i) {
    const Eigen::Vector2d d = ring[(i + 1) % kDense] - ring[(i + kDense - 1) % kDense];
    const double h = std::atan2(d.y(), d.x());
    heading = i == 0 ? h : heading + std::remainder(h - heading, 2 * M_PI);  // unwrapped
    path.Add(ring[i % kDense], heading);
  }
  const double total = path.length.back();
  const Sway sway(2 * M_PI / total * 3, rng);  // three sways a lap: periodic, the loop closes
  std::vector<colmap::Rigid3d> poses;
  for (int i = 0; i < num_frames; ++i) {
    const double s = total * i / num_frames;
    Eigen::Vector2d p;
    double heading;
    path.At(s, &p, &heading);
    poses.push_back(sway.Pose(p, heading + kInwardDeg * kDeg, s));
  }
  return poses;
}

// A walker steering for a point 2 m ahead on the ring's middle (give or take a random 0.7 m),
// turning at most on a 0.6 m radius, and turning back after a random 15 to 35 m: each U-turn
// swings towards the ring's middle, so the walk stays within about 1.6 m of it.
std::vector<colmap::Rigid3d> WalkPoses(int num_frames, uint64_t seed) {
  std::mt19937_64 rng(seed);
  constexpr double kLength = 120, kStep = 0.02, kLookahead = 2, kOffset = 0.7, kMinTurn = 0.6;
  std::uniform_real_distribution<double> leg(15, 35);
  const SmoothWave offset(2 * M_PI / 23, rng);
  const double radius = Courtyard::kPathRadius;
  Eigen::Vector2d p(radius, 0);
  double heading = M_PI / 2;  // counter-clockwise
  int direction = 1;
  double next_turn = leg(rng);
  int u_turn = 0;  // the side of a U-turn in progress (+1 left), 0 when none
  DensePath path;
  path.Add(p, heading);
  const int steps = static_cast<int>(std::lround(kLength / kStep));
  for (int k = 1; k <= steps; ++k) {
    const double s = k * kStep;
    if (s >= next_turn) {
      direction = -direction;
      next_turn += leg(rng);
      // Outside the ring's middle the U-turn turns towards the courtyard's centre, inside it
      // away: either way it swings across the middle. centre_side: +1 when the centre is on the
      // left of the heading.
      const Eigen::Vector2d h(std::cos(heading), std::sin(heading));
      const int centre_side = h.x() * -p.y() - h.y() * -p.x() >= 0 ? 1 : -1;
      u_turn = p.norm() > radius ? centre_side : -centre_side;
    }
    const double angle = std::atan2(p.y(), p.x()) + direction * kLookahead / radius;
    const double r = radius + kOffset * offset(s);
    const Eigen::Vector2d carrot(r * std::cos(angle), r * std::sin(angle));
    const Eigen::Vector2d to_carrot = carrot - p;
    const double delta =
        std::remainder(std::atan2(to_carrot.y(), to_carrot.x()) - heading, 2 * M_PI);
    double curvature;
    if (std::abs(delta) > M_PI / 2) {
      curvature = (u_turn != 0 ? u_turn : (delta > 0 ? 1 : -1)) / kMinTurn;
    } else {
      u_turn = 0;
      // Pure pursuit: the arc through the carrot.
      curvature = std::clamp(2 * std::sin(delta) / to_carrot.norm(), -1 / kMinTurn, 1 / kMinTurn);
    }
    heading += curvature * kStep;
    p += kStep * Eigen::Vector2d(std::cos(heading), std::sin(heading));
    path.Add(p, heading);
  }
  const Sway sway(2 * M_PI / 31, rng);
  const double total = path.length.back();
  std::vector<colmap::Rigid3d> poses;
  for (int i = 0; i < num_frames; ++i) {
    const double s = num_frames > 1 ? total * i / (num_frames - 1) : 0;
    Eigen::Vector2d q;
    double h;
    path.At(s, &q, &h);
    poses.push_back(sway.Pose(q, h, s));
  }
  return poses;
}

}  // namespace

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

std::vector<colmap::Rigid3d> RingPoses(const RingOptions& options) {
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> jitter(-1, 1);
  std::vector<SmoothWave> waves;  // height, target x, y, z
  if (options.smooth_jitter) {
    for (int k = 0; k < 4; ++k) waves.emplace_back(1, rng);
  }
  const double step = options.arc_deg >= 360
                          ? options.arc_deg / options.num_images
                          : options.arc_deg / std::max(1, options.num_images - 1);
  std::vector<colmap::Rigid3d> poses;
  for (int i = 0; i < options.num_images; ++i) {
    const double angle = (i * step) * kDeg;
    // Drawn in the order the tests' scenes were made with: the height, then the target's z, y, x.
    std::array<double, 4> j;  // height, target x, y, z
    if (!waves.empty()) {
      for (int k = 0; k < 4; ++k) j[k] = waves[k](angle);
    } else {
      j[0] = jitter(rng);
      j[3] = jitter(rng);
      j[2] = jitter(rng);
      j[1] = jitter(rng);
    }
    const Eigen::Vector3d center(options.radius * std::cos(angle), options.radius * std::sin(angle),
                                 options.height + options.height_jitter * j[0]);
    const Eigen::Vector3d target =
        options.target + options.target_jitter * Eigen::Vector3d(j[1], j[2], 0.5 * j[3]);
    poses.push_back(LookAt(center, target));
  }
  return poses;
}

colmap::Reconstruction MakeRing(const RingOptions& options) {
  colmap::Reconstruction rec;
  const std::vector<colmap::Rigid3d> poses = RingPoses(options);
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
    colmap::Image image;
    image.image_id = i + 1;
    image.camera_id = camera_id;
    char name[32];
    std::snprintf(name, sizeof(name), "img_%03d.png", i);
    image.name = name;
    image.cam_from_world = poses[i];
    rec.images[image.image_id] = image;
  }
  return rec;
}

const char* TrajectoryName(Trajectory trajectory) {
  switch (trajectory) {
    case Trajectory::kOrbit:
      return "orbit";
    case Trajectory::kLoop:
      return "loop";
    case Trajectory::kWalk:
      return "walk";
  }
  return "?";
}

std::optional<Trajectory> TrajectoryFromName(const std::string& name) {
  for (Trajectory t : {Trajectory::kOrbit, Trajectory::kLoop, Trajectory::kWalk}) {
    if (name == TrajectoryName(t)) return t;
  }
  return std::nullopt;
}

std::vector<colmap::Rigid3d> CourtyardTrajectory(Trajectory trajectory,
                                                 int num_frames,
                                                 uint64_t seed) {
  GTH_CHECK_GE(num_frames, 1);
  switch (trajectory) {
    case Trajectory::kOrbit:
      return OrbitPoses(num_frames, seed);
    case Trajectory::kLoop:
      return LoopPoses(num_frames, seed);
    case Trajectory::kWalk:
      return WalkPoses(num_frames, seed);
  }
  GTH_FAIL() << "unknown trajectory";
  return {};
}

PathStats SummarizePath(const std::vector<colmap::Rigid3d>& poses) {
  PathStats stats;
  if (poses.empty()) return stats;
  std::vector<Eigen::Vector3d> centers, views;
  std::vector<double> along;
  for (const colmap::Rigid3d& pose : poses) {
    centers.push_back(refine::CameraCenter(pose));
    views.push_back(refine::ViewingDirection(pose));
    along.push_back(
        along.empty() ? 0 : along.back() + (centers.back() - centers[centers.size() - 2]).norm());
  }
  stats.length = along.back();
  stats.closure = (centers.back() - centers.front()).norm();
  stats.min_radius = stats.max_radius = centers[0].head<2>().norm();
  const double min_cos = std::cos(PathStats::kRevisitAngleDeg * kDeg);
  for (size_t j = 0; j < centers.size(); ++j) {
    const double r = centers[j].head<2>().norm();
    stats.min_radius = std::min(stats.min_radius, r);
    stats.max_radius = std::max(stats.max_radius, r);
    for (size_t i = 0; i < j && along[j] - along[i] >= PathStats::kRevisitSeparation; ++i) {
      if ((centers[i] - centers[j]).norm() < PathStats::kRevisitDistance &&
          views[i].dot(views[j]) > min_cos) {
        ++stats.revisits;
        break;
      }
    }
  }
  return stats;
}

}  // namespace gth::synth
