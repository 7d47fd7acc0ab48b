#include "colmap_plugin/reconstruction.h"

#include <array>
#include <cmath>
#include <sstream>
#include <unordered_map>

namespace gth::colmap {

namespace {

struct ModelInfo {
  CameraModelId id;
  const char* name;
  int num_params;
};

// COLMAP's model table: ids, names as written in cameras.txt, parameter counts.
constexpr std::array<ModelInfo, 11> kModels = {{
    {CameraModelId::kSimplePinhole, "SIMPLE_PINHOLE", 3},
    {CameraModelId::kPinhole, "PINHOLE", 4},
    {CameraModelId::kSimpleRadial, "SIMPLE_RADIAL", 4},
    {CameraModelId::kRadial, "RADIAL", 5},
    {CameraModelId::kOpenCV, "OPENCV", 8},
    {CameraModelId::kOpenCVFisheye, "OPENCV_FISHEYE", 8},
    {CameraModelId::kFullOpenCV, "FULL_OPENCV", 12},
    {CameraModelId::kFOV, "FOV", 5},
    {CameraModelId::kSimpleRadialFisheye, "SIMPLE_RADIAL_FISHEYE", 4},
    {CameraModelId::kRadialFisheye, "RADIAL_FISHEYE", 5},
    {CameraModelId::kThinPrismFisheye, "THIN_PRISM_FISHEYE", 12},
}};

const ModelInfo* FindModel(CameraModelId model) {
  int index = static_cast<int>(model);
  if (index < 0 || index >= static_cast<int>(kModels.size())) return nullptr;
  return &kModels[static_cast<size_t>(index)];
}

bool AllFinite(const Eigen::Quaterniond& q) {
  return std::isfinite(q.w()) && std::isfinite(q.x()) && std::isfinite(q.y()) &&
         std::isfinite(q.z());
}

// A unit copy; the identity for a zero or non-finite quaternion (ValidateReconstruction reports
// those, this only keeps the helpers from producing NaNs).
Eigen::Quaterniond Normalized(const Eigen::Quaterniond& q) {
  double norm = q.norm();
  if (!(norm > 0) || !std::isfinite(norm)) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(q.coeffs() / norm);
}

}  // namespace

const char* CameraModelName(CameraModelId model) {
  const ModelInfo* info = FindModel(model);
  return info ? info->name : "UNKNOWN";
}

int CameraModelNumParams(CameraModelId model) {
  const ModelInfo* info = FindModel(model);
  return info ? info->num_params : -1;
}

std::optional<CameraModelId> CameraModelFromId(int64_t id) {
  if (id < 0 || id >= static_cast<int64_t>(kModels.size())) return std::nullopt;
  return kModels[static_cast<size_t>(id)].id;
}

std::optional<CameraModelId> CameraModelFromName(std::string_view name) {
  for (const ModelInfo& info : kModels) {
    if (name == info.name) return info.id;
  }
  return std::nullopt;
}

Eigen::Matrix3d CalibrationMatrix(const Camera& camera) {
  Eigen::Matrix3d k = Eigen::Matrix3d::Identity();
  const std::vector<double>& p = camera.params;
  switch (camera.model_id) {
    case CameraModelId::kSimplePinhole:
    case CameraModelId::kSimpleRadial:
    case CameraModelId::kRadial:
    case CameraModelId::kSimpleRadialFisheye:
    case CameraModelId::kRadialFisheye:
      if (p.size() >= 3) {
        k(0, 0) = k(1, 1) = p[0];
        k(0, 2) = p[1];
        k(1, 2) = p[2];
      }
      break;
    default:
      if (p.size() >= 4) {
        k(0, 0) = p[0];
        k(1, 1) = p[1];
        k(0, 2) = p[2];
        k(1, 2) = p[3];
      }
      break;
  }
  return k;
}

Eigen::Matrix3x4d Rigid3d::ToMatrix() const {
  Eigen::Matrix3x4d m;
  m.leftCols<3>() = Normalized(rotation).toRotationMatrix();
  m.col(3) = translation;
  return m;
}

Rigid3d Rigid3d::Inverse() const {
  Rigid3d inverse;
  inverse.rotation = Normalized(rotation).conjugate();
  inverse.translation = -(inverse.rotation * translation);
  return inverse;
}

Eigen::Vector3d Image::ProjectionCenter() const { return cam_from_world.Inverse().translation; }

uint64_t Reconstruction::NumObservations() const {
  uint64_t n = 0;
  for (const auto& [id, point] : points3D) n += point.track.size();
  return n;
}

namespace {

using W = ModelProblem::Where;

// The problems found so far, at most `max` of them.
struct ProblemList {
  std::vector<ModelProblem> problems;
  size_t max;
  bool full() const { return problems.size() >= max; }
  void add(W where, const std::string& message) {
    if (!full()) problems.push_back({where, message});
  }
};

// Ids, model and parameters of every camera.
void CheckCameras(const Reconstruction& rec, ProblemList* out) {
  for (const auto& [id, camera] : rec.cameras) {
    if (out->full()) return;
    std::ostringstream m;
    m << "camera " << id << ": ";
    if (camera.camera_id != id) {
      out->add(W::kCameras, m.str() + "stored under key " + std::to_string(id) +
                                " but camera_id is " + std::to_string(camera.camera_id));
    }
    int expected = CameraModelNumParams(camera.model_id);
    if (expected < 0) {
      out->add(W::kCameras, m.str() + "unknown camera model id " +
                                std::to_string(static_cast<int>(camera.model_id)));
    } else if (static_cast<int>(camera.params.size()) != expected) {
      out->add(W::kCameras, m.str() + "model " + CameraModelName(camera.model_id) + " takes " +
                                std::to_string(expected) + " parameters, got " +
                                std::to_string(camera.params.size()));
    }
    for (double p : camera.params) {
      if (!std::isfinite(p)) {
        out->add(W::kCameras, m.str() + "non-finite parameter");
        break;
      }
    }
  }
}

// The key of an observation (image_id, point2D_idx) in ObservationOwners' map.
uint64_t ObservationKey(image_t image_id, uint64_t idx) {
  return (static_cast<uint64_t>(image_id) << 32) | (idx & 0xffffffffu);
}

// (image_id, point2D_idx) -> the point3D whose track lists it, checking each track element
// against its image on the way. Built first so that the images can be checked against the
// tracks in one pass.
std::unordered_map<uint64_t, point3D_t> ObservationOwners(const Reconstruction& rec,
                                                          ProblemList* out) {
  std::unordered_map<uint64_t, point3D_t> observation_owner;
  observation_owner.reserve(static_cast<size_t>(rec.NumObservations()));
  for (const auto& [point_id, point] : rec.points3D) {
    if (out->full()) return observation_owner;
    std::string prefix = "point3D " + std::to_string(point_id);
    if (point_id == kInvalidPoint3DId) {
      out->add(W::kPoints3D,
               prefix + ": id " + std::to_string(point_id) + " is reserved for 'no point3D'");
    }
    for (size_t e = 0; e < point.track.size(); ++e) {
      const TrackElement& el = point.track[e];
      std::string where = prefix + ", track element " + std::to_string(e) + ": ";
      auto image_it = rec.images.find(el.image_id);
      if (image_it == rec.images.end()) {
        out->add(W::kPoints3D, where + "image " + std::to_string(el.image_id) + " does not exist");
        continue;
      }
      const Image& image = image_it->second;
      if (el.point2D_idx >= image.points2D.size()) {
        out->add(W::kPoints3D, where + "point2D index " + std::to_string(el.point2D_idx) +
                                   " is out of range (image " + std::to_string(el.image_id) +
                                   " has " + std::to_string(image.points2D.size()) + " points2D)");
        continue;
      }
      auto [it, inserted] =
          observation_owner.emplace(ObservationKey(el.image_id, el.point2D_idx), point_id);
      if (!inserted) {
        out->add(W::kPoints3D, where + "observation (image " + std::to_string(el.image_id) +
                                   ", point2D " + std::to_string(el.point2D_idx) +
                                   ") is already in the track of point3D " +
                                   std::to_string(it->second));
        continue;
      }
      point3D_t back = image.points2D[el.point2D_idx].point3D_id;
      if (back != point_id) {
        out->add(W::kPoints3D,
                 where + "image " + std::to_string(el.image_id) + " point2D " +
                     std::to_string(el.point2D_idx) + " refers to point3D " +
                     (back == kInvalidPoint3DId ? std::string("-1 (none)") : std::to_string(back)) +
                     ", not to this one");
      }
    }
  }
  return observation_owner;
}

// Ids, camera, name and pose of every image, and its points2D against the tracks.
void CheckImages(const Reconstruction& rec,
                 const std::unordered_map<uint64_t, point3D_t>& observation_owner,
                 ProblemList* out) {
  std::unordered_map<std::string, image_t> names;
  names.reserve(rec.images.size());
  for (const auto& [id, image] : rec.images) {
    if (out->full()) return;
    std::string prefix = "image " + std::to_string(id) + ": ";
    if (image.image_id != id) {
      out->add(W::kImages, prefix + "stored under key " + std::to_string(id) + " but image_id is " +
                               std::to_string(image.image_id));
    }
    if (rec.cameras.count(image.camera_id) == 0) {
      out->add(W::kImages,
               prefix + "camera " + std::to_string(image.camera_id) + " does not exist");
    }
    if (image.name.empty()) {
      out->add(W::kImages, prefix + "empty name");
    } else if (image.name.find('\0') != std::string::npos) {
      out->add(W::kImages, prefix + "name contains a NUL byte");
    } else {
      auto [it, inserted] = names.emplace(image.name, id);
      if (!inserted) {
        out->add(W::kImages, prefix + "name '" + image.name + "' is also the name of image " +
                                 std::to_string(it->second));
      }
    }
    const Rigid3d& pose = image.cam_from_world;
    if (!AllFinite(pose.rotation) || !pose.translation.allFinite()) {
      out->add(W::kImages, prefix + "non-finite pose");
    } else if (!(pose.rotation.norm() > 1e-12)) {
      out->add(W::kImages, prefix + "zero quaternion");
    }
    for (size_t k = 0; k < image.points2D.size(); ++k) {
      point3D_t pid = image.points2D[k].point3D_id;
      if (pid == kInvalidPoint3DId) continue;
      std::string where = prefix + "point2D " + std::to_string(k) + ": ";
      if (rec.points3D.count(pid) == 0) {
        out->add(W::kImages, where + "point3D " + std::to_string(pid) + " does not exist");
        continue;
      }
      auto it =
          k > 0xffffffffu ? observation_owner.end() : observation_owner.find(ObservationKey(id, k));
      if (it == observation_owner.end() || it->second != pid) {
        out->add(W::kImages, where + "refers to point3D " + std::to_string(pid) +
                                 ", whose track does not list it");
      }
    }
  }
}

}  // namespace

// Each step stops at its next element once the list is full.
std::vector<ModelProblem> ValidateReconstruction(const Reconstruction& rec, size_t max_problems) {
  ProblemList out{{}, max_problems};
  CheckCameras(rec, &out);
  const std::unordered_map<uint64_t, point3D_t> observation_owner = ObservationOwners(rec, &out);
  CheckImages(rec, observation_owner, &out);
  return out.problems;
}

}  // namespace gth::colmap
