#include "refine/verification.h"

#include <ceres/ceres.h>

#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <random>

#include "core/check.h"
#include "core/geometry.h"
#include "core/log.h"
#include "core/parallel.h"
#include "refine/bundle_adjustment.h"
#include "refine/camera_models.h"

namespace gth::refine {

namespace {

// Sampson distance of one correspondence under E = [t]x R, scaled to pixels; parameters are the
// rotation as an Eigen quaternion (x, y, z, w) and the translation direction.
struct SampsonError {
  SampsonError(const Eigen::Vector2d& x1, const Eigen::Vector2d& x2, double scale)
      : x1_(x1), x2_(x2), scale_(scale) {}
  template <typename T>
  bool operator()(const T* const rotation, const T* const translation, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q(rotation);
    const Eigen::Matrix<T, 3, 3> r = q.toRotationMatrix();
    Eigen::Matrix<T, 3, 3> skew;
    skew << T(0), -translation[2], translation[1], translation[2], T(0), -translation[0],
        -translation[1], translation[0], T(0);
    const Eigen::Matrix<T, 3, 3> e = skew * r;
    const Eigen::Matrix<T, 3, 1> h1(T(x1_.x()), T(x1_.y()), T(1));
    const Eigen::Matrix<T, 3, 1> h2(T(x2_.x()), T(x2_.y()), T(1));
    const Eigen::Matrix<T, 3, 1> line2 = e * h1;
    const Eigen::Matrix<T, 3, 1> line1 = e.transpose() * h2;
    const T denominator = line2[0] * line2[0] + line2[1] * line2[1] + line1[0] * line1[0] +
                          line1[1] * line1[1] + T(1e-30);
    residual[0] = T(scale_) * h2.dot(line2) / ceres::sqrt(denominator);
    return true;
  }
  Eigen::Vector2d x1_, x2_;
  double scale_;
};

// Prior on the relative pose: deviation from the initial rotation (angle-axis, radians) and
// translation direction (chord, ~radians), divided by sigma and scaled by sqrt(weight).
struct PosePriorError {
  PosePriorError(const Eigen::Quaterniond& rotation,
                 const Eigen::Vector3d& translation,
                 double sigma_rad,
                 double weight)
      : inverse_(rotation.conjugate()),
        translation_(translation),
        scale_(std::sqrt(weight) / sigma_rad) {}
  template <typename T>
  bool operator()(const T* const rotation, const T* const translation, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q(rotation);
    const Eigen::Quaternion<T> delta = inverse_.cast<T>() * q;
    const T sign = delta.w() < T(0) ? T(-1) : T(1);
    for (int i = 0; i < 3; ++i) {
      residual[i] = T(scale_) * T(2) * sign * delta.vec()[i];
      residual[3 + i] = T(scale_) * (translation[i] - T(translation_[i]));
    }
    return true;
  }
  Eigen::Quaterniond inverse_;
  Eigen::Vector3d translation_;
  double scale_;
};

// Rays meeting at a smaller angle give no reliable depth sign (see FractionInFront).
constexpr double kCheiralityMinAngleDeg = 1.0;

}  // namespace

bool RefineRelativePose(const std::vector<Eigen::Vector2d>& x1,
                        const std::vector<Eigen::Vector2d>& x2,
                        double focal,
                        double start_px,
                        double end_px,
                        double prior_sigma_deg,
                        Eigen::Matrix3d* rotation,
                        Eigen::Vector3d* translation) {
  if (x1.size() < 6 || x1.size() != x2.size() || !(translation->norm() > 0)) return false;
  Eigen::Quaterniond q(*rotation);
  q.normalize();
  Eigen::Vector3d t = translation->normalized();
  const Eigen::Quaterniond prior_rotation = q;
  const Eigen::Vector3d prior_translation = t;
  // Scales start_px, start_px / 2, ..., end_px. (A last pass without the prior, or with a much
  // wider one, removes its small bias on well-determined pairs but lets weak pairs drift to
  // spurious minima again: on the lego scene that costs more than the bias.)
  for (double scale = start_px;; scale = std::max(end_px, scale / 2)) {
    ceres::Problem::Options problem_options;
    problem_options.loss_function_ownership = ceres::TAKE_OWNERSHIP;
    ceres::Problem problem(problem_options);
    ceres::LossFunction* loss = new ceres::CauchyLoss(scale);
    for (size_t i = 0; i < x1.size(); ++i) {
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<SampsonError, 1, 4, 3>(
                                   new SampsonError(x1[i], x2[i], focal)),
                               loss, q.coeffs().data(), t.data());
    }
    if (prior_sigma_deg > 0) {
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<PosePriorError, 6, 4, 3>(
              new PosePriorError(prior_rotation, prior_translation, prior_sigma_deg * M_PI / 180.0,
                                 static_cast<double>(x1.size()))),
          nullptr, q.coeffs().data(), t.data());
    }
    problem.SetManifold(q.coeffs().data(), new ceres::EigenQuaternionManifold);
    problem.SetManifold(t.data(), new ceres::SphereManifold<3>);
    ceres::Solver::Options options;
    options.linear_solver_type = ceres::DENSE_QR;
    options.max_num_iterations = 30;
    options.num_threads = 1;
    options.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
    if (!summary.IsSolutionUsable() || !q.coeffs().allFinite() || !t.allFinite()) return false;
    if (scale <= end_px) break;
  }
  *rotation = q.normalized().toRotationMatrix();
  *translation = t.normalized();
  return true;
}

const char* VerificationMethodName(VerificationMethod method) {
  switch (method) {
    case VerificationMethod::kInitialPose:
      return "initial_pose";
    case VerificationMethod::kRefinedPose:
      return "refined_pose";
    case VerificationMethod::kRansac:
      return "ransac";
    case VerificationMethod::kGuided:
      return "guided";
    default:
      return "rejected";
  }
}

Eigen::Matrix3d EssentialFromPose(const Eigen::Matrix3d& rotation,
                                  const Eigen::Vector3d& translation) {
  Eigen::Matrix3d skew;
  skew << 0, -translation.z(), translation.y(), translation.z(), 0, -translation.x(),
      -translation.y(), translation.x(), 0;
  return skew * rotation;
}

double SampsonDistance(const Eigen::Matrix3d& essential,
                       const Eigen::Vector2d& x1,
                       const Eigen::Vector2d& x2) {
  const Eigen::Vector3d h1 = x1.homogeneous();
  const Eigen::Vector3d h2 = x2.homogeneous();
  const Eigen::Vector3d line2 = essential * h1;
  const Eigen::Vector3d line1 = essential.transpose() * h2;
  const double numerator = h2.dot(line2);
  const double denominator = line2.head<2>().squaredNorm() + line1.head<2>().squaredNorm();
  if (!(denominator > 0)) return std::numeric_limits<double>::infinity();
  return std::abs(numerator) / std::sqrt(denominator);
}

bool EssentialEightPoint(const std::vector<Eigen::Vector2d>& x1,
                         const std::vector<Eigen::Vector2d>& x2,
                         Eigen::Matrix3d* essential) {
  const size_t n = x1.size();
  if (n < 8 || x2.size() != n) return false;
  // Each correspondence gives one row of A vec(E) = 0, vec row-major.
  Eigen::MatrixXd a(std::max<size_t>(n, 9), 9);
  a.setZero();
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p = x1[i].homogeneous();
    const Eigen::Vector3d q = x2[i].homogeneous();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) a(i, 3 * r + c) = q[r] * p[c];
    }
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
  const Eigen::VectorXd e = svd.matrixV().col(8);
  if (!e.allFinite()) return false;
  Eigen::Matrix3d raw;
  raw << e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7], e[8];
  Eigen::JacobiSVD<Eigen::Matrix3d> svd_e(raw, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d s = svd_e.singularValues();
  const double mean = 0.5 * (s[0] + s[1]);
  if (!(mean > 0)) return false;
  *essential =
      svd_e.matrixU() * Eigen::Vector3d(1, 1, 0).asDiagonal() * svd_e.matrixV().transpose();
  return essential->allFinite();
}

double FractionInFront(const std::vector<Eigen::Vector2d>& x1,
                       const std::vector<Eigen::Vector2d>& x2,
                       const Eigen::Matrix3d& rotation,
                       const Eigen::Vector3d& translation,
                       double min_angle_deg,
                       int* num_counted) {
  const double min_cos = std::cos(min_angle_deg * M_PI / 180.0);
  int counted = 0, in_front = 0;
  for (size_t i = 0; i < x1.size() && i < x2.size(); ++i) {
    // The point d1 * x1 (camera 1) is d2 * x2 in camera 2: d2 x2 = d1 R x1 + t, solved for
    // (d1, d2) in the least-squares sense (the closest points of the two rays).
    const Eigen::Vector3d ray1 = rotation * x1[i].homogeneous();
    const Eigen::Vector3d ray2 = x2[i].homogeneous();
    if (ray1.normalized().dot(ray2.normalized()) > min_cos) continue;
    Eigen::Matrix<double, 3, 2> a;
    a << ray1, -ray2;
    const Eigen::Matrix2d normal = a.transpose() * a;
    const double det = normal.determinant();
    if (!(std::abs(det) > 0)) continue;
    const Eigen::Vector2d depths = normal.inverse() * (a.transpose() * -translation);
    ++counted;
    in_front += depths[0] > 0 && depths[1] > 0;
  }
  if (num_counted) *num_counted = counted;
  return counted > 0 ? static_cast<double>(in_front) / counted : 1.0;
}

bool RelativePoseFromEssential(const Eigen::Matrix3d& essential,
                               const std::vector<Eigen::Vector2d>& x1,
                               const std::vector<Eigen::Vector2d>& x2,
                               Eigen::Matrix3d* rotation,
                               Eigen::Vector3d* translation) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(essential, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d u = svd.matrixU();
  Eigen::Matrix3d v = svd.matrixV();
  if (u.determinant() < 0) u = -u;
  if (v.determinant() < 0) v = -v;
  Eigen::Matrix3d w;
  w << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  // E = [t]x R has four decompositions; the true one puts the points in front of both cameras.
  int best = -1;
  for (const Eigen::Matrix3d& r : {Eigen::Matrix3d(u * w * v.transpose()),
                                   Eigen::Matrix3d(u * w.transpose() * v.transpose())}) {
    for (const double sign : {1.0, -1.0}) {
      const Eigen::Vector3d t = sign * u.col(2);
      int counted = 0;
      const double fraction = FractionInFront(x1, x2, r, t, kCheiralityMinAngleDeg, &counted);
      const int in_front = static_cast<int>(std::lround(fraction * counted));
      if (in_front > best) {
        best = in_front;
        *rotation = r;
        *translation = t;
      }
    }
  }
  return best > 0 && rotation->allFinite() && translation->allFinite();
}

std::vector<char> RansacEssential(const std::vector<Eigen::Vector2d>& x1,
                                  const std::vector<Eigen::Vector2d>& x2,
                                  double max_error,
                                  double confidence,
                                  int min_iterations,
                                  int max_iterations,
                                  uint64_t seed,
                                  Eigen::Matrix3d* essential) {
  const int n = static_cast<int>(x1.size());
  std::vector<char> best_mask(n, 0);
  if (n < 8) return best_mask;
  std::mt19937_64 rng(seed);
  std::vector<int> indices(n);
  for (int i = 0; i < n; ++i) indices[i] = i;
  std::vector<Eigen::Vector2d> s1(8), s2(8);
  int best_count = 0;
  Eigen::Matrix3d best_e = Eigen::Matrix3d::Zero();
  auto count_inliers = [&](const Eigen::Matrix3d& e, std::vector<char>* mask) {
    int count = 0;
    for (int i = 0; i < n; ++i) {
      const bool inlier = SampsonDistance(e, x1[i], x2[i]) <= max_error;
      if (mask) (*mask)[i] = inlier;
      count += inlier;
    }
    return count;
  };
  int needed = max_iterations;
  for (int iter = 0; iter < std::min(needed, max_iterations); ++iter) {
    // Partial Fisher-Yates: eight distinct indices.
    for (int k = 0; k < 8; ++k) {
      const int j = std::uniform_int_distribution<int>(k, n - 1)(rng);
      std::swap(indices[k], indices[j]);
      s1[k] = x1[indices[k]];
      s2[k] = x2[indices[k]];
    }
    Eigen::Matrix3d e;
    if (!EssentialEightPoint(s1, s2, &e)) continue;
    const int count = count_inliers(e, nullptr);
    if (count > best_count) {
      best_count = count;
      best_e = e;
      const double w = static_cast<double>(count) / n;
      const double p_good = std::pow(w, 8);
      if (p_good >= 1) {
        needed = min_iterations;
      } else if (p_good > 0) {
        // log1p: for a tiny p_good, log(1 - p_good) rounds to 0 and k to -inf, whose conversion
        // to int is undefined (found by UBSan: it used to end the search at min_iterations).
        const double k = std::log(1 - confidence) / std::log1p(-p_good);
        needed = std::isfinite(k) && k < max_iterations
                     ? std::max(min_iterations, static_cast<int>(k))
                     : max_iterations;
      }
    }
  }
  if (best_count < 8) return best_mask;
  count_inliers(best_e, &best_mask);
  // Local refinement: refit on the inliers while that does not lose support.
  for (int round = 0; round < 3; ++round) {
    std::vector<Eigen::Vector2d> i1, i2;
    for (int i = 0; i < n; ++i) {
      if (best_mask[i]) {
        i1.push_back(x1[i]);
        i2.push_back(x2[i]);
      }
    }
    Eigen::Matrix3d refined;
    if (!EssentialEightPoint(i1, i2, &refined)) break;
    std::vector<char> mask(n, 0);
    const int count = count_inliers(refined, &mask);
    if (count < best_count) break;
    const bool same = count == best_count;
    best_count = count;
    best_mask = std::move(mask);
    best_e = refined;
    if (same) break;
  }
  if (essential) *essential = best_e;
  return best_mask;
}

namespace {

// One pair's matches in normalised coordinates, and the initial relative pose cam2_from_cam1.
struct PairGeometry {
  int n = 0;
  double focal = 0;  // pixels: the mean of the two cameras'
  std::vector<Eigen::Vector2d> x1, x2;
  Eigen::Matrix3d rotation;
  Eigen::Vector3d translation;
  bool has_baseline = false;  // a zero baseline (co-located cameras) defines no epipolar geometry
};

PairGeometry GeometryOf(const colmap::Image& image1,
                        const colmap::Image& image2,
                        const colmap::Camera& camera1,
                        const colmap::Camera& camera2,
                        const ImageFeatures& f1,
                        const ImageFeatures& f2,
                        const PairMatches& in) {
  PairGeometry g;
  g.n = static_cast<int>(in.matches.size());
  g.focal = 0.5 * (MeanFocalLength(camera1) + MeanFocalLength(camera2));
  g.x1.resize(g.n);
  g.x2.resize(g.n);
  for (int i = 0; i < g.n; ++i) {
    g.x1[i] = PixelToNormalized(camera1, f1.keypoints.at(in.matches[i].idx1));
    g.x2[i] = PixelToNormalized(camera2, f2.keypoints.at(in.matches[i].idx2));
  }
  const colmap::Rigid3d& pose1 = image1.cam_from_world;
  const colmap::Rigid3d& pose2 = image2.cam_from_world;
  const Eigen::Matrix3d r1 = pose1.rotation.normalized().toRotationMatrix();
  const Eigen::Matrix3d r2 = pose2.rotation.normalized().toRotationMatrix();
  g.rotation = r2 * r1.transpose();
  g.translation = pose2.translation - g.rotation * pose1.translation;
  const double baseline = (CameraCenter(pose1) - CameraCenter(pose2)).norm();
  const double scale = std::max(CameraCenter(pose1).norm(), CameraCenter(pose2).norm());
  g.has_baseline = baseline > 1e-9 * std::max(1.0, scale);
  return g;
}

// The matches within `max_error` (normalised) of the pose's epipolar geometry; returns the count.
int EpipolarInliers(const PairGeometry& g,
                    const Eigen::Matrix3d& e,
                    double max_error,
                    std::vector<char>* mask) {
  int count = 0;
  for (int i = 0; i < g.n; ++i) {
    (*mask)[i] = SampsonDistance(e, g.x1[i], g.x2[i]) <= max_error;
    count += (*mask)[i];
  }
  return count;
}

// The correspondences `mask` selects.
void MaskedPoints(const PairGeometry& g,
                  const std::vector<char>& mask,
                  std::vector<Eigen::Vector2d>* p1,
                  std::vector<Eigen::Vector2d>* p2) {
  for (int i = 0; i < g.n; ++i) {
    if (!mask[i]) continue;
    p1->push_back(g.x1[i]);
    p2->push_back(g.x2[i]);
  }
}

bool Accept(const VerificationOptions& options, int inliers, int n) {
  return inliers >= options.min_num_inliers &&
         static_cast<double>(inliers) / n >= options.min_inlier_ratio;
}

void SetRelativePose(VerificationMethod method,
                     const Eigen::Matrix3d& rotation,
                     const Eigen::Vector3d& translation,
                     VerifiedPair* out) {
  out->method = method;
  out->has_relative_pose = true;
  out->relative_rotation = rotation;
  out->relative_translation = translation;
}

// Step 2: the initial pose as a starting point, re-estimated robustly.
void VerifyByRefinedPose(const VerificationOptions& options,
                         const PairGeometry& g,
                         std::vector<char>* mask,
                         VerifiedPair* out) {
  const int n = g.n;
  Eigen::Matrix3d refined_rotation = g.rotation;
  Eigen::Vector3d refined_translation = g.translation;
  // Start the loss scale near the inliers' error under the initial pose: the quarter of the
  // matches that the initial pose explains best (a wide start lets outliers steer).
  std::vector<double> initial_errors(n);
  {
    const Eigen::Matrix3d e = EssentialFromPose(g.rotation, g.translation.normalized());
    for (int i = 0; i < n; ++i) initial_errors[i] = g.focal * SampsonDistance(e, g.x1[i], g.x2[i]);
  }
  std::nth_element(initial_errors.begin(), initial_errors.begin() + n / 4, initial_errors.end());
  const double start_px = std::clamp(2 * initial_errors[n / 4], options.ransac_max_error_px,
                                     options.refine_start_error_px);
  if (!RefineRelativePose(g.x1, g.x2, g.focal, start_px, options.ransac_max_error_px,
                          options.refine_prior_sigma_deg, &refined_rotation, &refined_translation))
    return;
  const int count = EpipolarInliers(g, EssentialFromPose(refined_rotation, refined_translation),
                                    options.ransac_max_error_px / g.focal, mask);
  // A minimum that the prior could not hold explains wrong matches: on an accurate model, the
  // pairs that reach this step are those whose matches the initial pose already rejects (repeated
  // structure), and their best epipolar fit lies tens of degrees away with about min_num_inliers
  // "inliers", 15-45% of them behind a camera. Genuine inliers triangulate in front of both
  // cameras.
  std::vector<Eigen::Vector2d> inliers1, inliers2;
  MaskedPoints(g, *mask, &inliers1, &inliers2);
  const bool cheiral = FractionInFront(inliers1, inliers2, refined_rotation, refined_translation,
                                       kCheiralityMinAngleDeg) >= options.min_front_ratio;
  if (Accept(options, count, n) && cheiral)
    SetRelativePose(VerificationMethod::kRefinedPose, refined_rotation, refined_translation, out);
}

// Step 3, the fallback: the pose is off (or the matches are); the geometry from the data.
void VerifyByRansac(const VerificationOptions& options,
                    const PairGeometry& g,
                    uint64_t seed,
                    std::vector<char>* mask,
                    VerifiedPair* out) {
  Eigen::Matrix3d essential;
  *mask = RansacEssential(g.x1, g.x2, options.ransac_max_error_px / g.focal,
                          options.ransac_confidence, options.ransac_min_iterations,
                          options.ransac_max_iterations, seed, &essential);
  const int count = static_cast<int>(std::count(mask->begin(), mask->end(), 1));
  if (!Accept(options, count, g.n)) return;
  // RANSAC knows nothing of the initial model: on repeated structure its best fit can be a
  // geometry that turns the pair by tens of degrees or puts the views back to back. A
  // feed-forward model is degrees off, so its relative rotation bounds the fit's, and genuine
  // inliers triangulate in front of both cameras.
  std::vector<Eigen::Vector2d> inliers1, inliers2;
  MaskedPoints(g, *mask, &inliers1, &inliers2);
  Eigen::Matrix3d ransac_rotation;
  Eigen::Vector3d ransac_translation;
  if (!RelativePoseFromEssential(essential, inliers1, inliers2, &ransac_rotation,
                                 &ransac_translation))
    return;
  const double change_deg = RotationAngleDeg(ransac_rotation * g.rotation.transpose());
  if (change_deg <= options.ransac_max_rotation_change_deg &&
      FractionInFront(inliers1, inliers2, ransac_rotation, ransac_translation,
                      kCheiralityMinAngleDeg) >= options.min_front_ratio)
    SetRelativePose(VerificationMethod::kRansac, ransac_rotation, ransac_translation, out);
}

// One pair through the three steps (verification.h).
VerifiedPair VerifyPair(const VerificationOptions& options,
                        const colmap::Reconstruction& rec,
                        const FeatureMap& features,
                        const PairMatches& in,
                        int64_t index) {
  VerifiedPair out;
  out.pair = in.pair;
  out.num_matches = static_cast<int>(in.matches.size());
  auto image1 = rec.images.find(in.pair.image_id1);
  auto image2 = rec.images.find(in.pair.image_id2);
  auto f1 = features.find(in.pair.image_id1);
  auto f2 = features.find(in.pair.image_id2);
  if (out.num_matches < std::max(8, options.min_num_inliers) || image1 == rec.images.end() ||
      image2 == rec.images.end() || f1 == features.end() || f2 == features.end())
    return out;
  const PairGeometry g =
      GeometryOf(image1->second, image2->second, rec.cameras.at(image1->second.camera_id),
                 rec.cameras.at(image2->second.camera_id), f1->second, f2->second, in);
  // 1. The initial relative pose.
  std::vector<char> mask(g.n, 0);
  int count = 0;
  if (g.has_baseline)
    count = EpipolarInliers(g, EssentialFromPose(g.rotation, g.translation.normalized()),
                            options.initial_pose_max_error_px / g.focal, &mask);
  out.initial_pose_inlier_ratio = static_cast<double>(count) / g.n;
  if (count >= options.min_num_inliers &&
      out.initial_pose_inlier_ratio >= options.initial_pose_min_inlier_ratio)
    SetRelativePose(VerificationMethod::kInitialPose, g.rotation, g.translation.normalized(), &out);
  // 2. and 3.
  if (out.method == VerificationMethod::kRejected && options.refine_initial_pose && g.has_baseline)
    VerifyByRefinedPose(options, g, &mask, &out);
  if (out.method == VerificationMethod::kRejected && options.ransac)
    VerifyByRansac(options, g, options.seed + index, &mask, &out);
  if (out.method != VerificationMethod::kRejected) {
    for (int i = 0; i < g.n; ++i) {
      if (mask[i]) out.inliers.push_back(in.matches[i]);
    }
  }
  return out;
}

}  // namespace

std::vector<VerifiedPair> VerifyMatches(const VerificationOptions& options,
                                        const colmap::Reconstruction& rec,
                                        const FeatureMap& features,
                                        const std::vector<PairMatches>& matches) {
  options.Check();
  QuietCeresLogging();
  std::vector<VerifiedPair> result(matches.size());
  Progress progress("refine: verification", static_cast<int64_t>(matches.size()));
  std::atomic<int64_t> done{0};
  ParallelFor(static_cast<int64_t>(matches.size()), 1, [&](int64_t begin, int64_t end) {
    for (int64_t p = begin; p < end; ++p) {
      result[p] = VerifyPair(options, rec, features, matches[p], p);
      const int64_t now = ++done;
      if (ThreadIndex() == 0) progress.Update(now);
    }
  });
  progress.Finish();
  return result;
}

}  // namespace gth::refine
