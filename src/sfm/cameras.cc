#include "sfm/cameras.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <locale>
#include <sstream>

#include "core/check.h"
#include "refine/camera_models.h"

namespace gth::sfm {

std::vector<NetworkCamera> DecodePoseEncoding(const Tensor& pose_enc, int width, int height,
                                              std::vector<Notice>* warnings) {
  GTH_CHECK(pose_enc.ndim() == 2 && pose_enc.dim(1) == 9) << ShapeToString(pose_enc.shape());
  std::vector<NetworkCamera> cams(pose_enc.dim(0));
  for (int64_t f = 0; f < pose_enc.dim(0); ++f) {
    const float* e = pose_enc.data() + f * 9;
    const double x = e[3], y = e[4], z = e[5], w = e[6];
    const double n2 = x * x + y * y + z * z + w * w;
    GTH_USER_CHECK(n2 > 0 && std::isfinite(n2)) << "frame " << f << ": the network predicted a degenerate rotation";
    const double s = 2.0 / n2;
    Eigen::Matrix3d r;
    r << 1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w),
         s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w),
         s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y);
    NetworkCamera& c = cams[f];
    c.cam_from_world.rotation = Eigen::Quaterniond(r).normalized();
    c.cam_from_world.translation = Eigen::Vector3d(e[0], e[1], e[2]);
    double fov[2] = {e[7], e[8]};  // vertical, horizontal
    std::string clamped;  // both fields of view in one notice: one per frame
    for (int k = 0; k < 2; ++k) {
      double& v = fov[k];
      if (v >= kMinFov && v <= kMaxFov) continue;
      clamped += (clamped.empty() ? "" : " and ") + std::to_string(v) + (k == 0 ? " rad vertical" : " rad horizontal");
      v = std::isfinite(v) ? std::clamp(v, kMinFov, kMaxFov) : kMaxFov / 2;
    }
    if (warnings && !clamped.empty()) {
      const std::string frame = "frame " + std::to_string(f);
      warnings->push_back({"frames whose predicted field of view is outside [1, 179] degrees (clamped)", frame,
                           frame + ": predicted field of view " + clamped + " is outside [1, 179] degrees; clamped"});
    }
    const double fov_h = fov[0], fov_w = fov[1];
    c.fx = (width / 2.0) / std::tan(fov_w / 2.0);
    c.fy = (height / 2.0) / std::tan(fov_h / 2.0);
    c.cx = width / 2.0;
    c.cy = height / 2.0;
  }
  return cams;
}

Eigen::Vector4d PinholeInOriginal(const NetworkCamera& c, const image::ImageGeometry& g) {
  // A camera point maps to network pixel-index coordinate fx X/Z + cx, i.e. continuous coordinate
  // fx X/Z + cx + 0.5; NetworkToOriginal is affine per axis with slope ScaleX / ScaleY.
  const image::Point2 pp = image::NetworkToOriginal(g, {c.cx + 0.5, c.cy + 0.5});
  return {c.fx * g.ScaleX(), c.fy * g.ScaleY(), pp.x, pp.y};
}

Eigen::Vector3d UnprojectPixel(const NetworkCamera& c, int u, int v, double depth) {
  const Eigen::Vector3d cam((u - c.cx) * depth / c.fx, (v - c.cy) * depth / c.fy, depth);
  return c.cam_from_world.rotation.conjugate() * (cam - c.cam_from_world.translation);
}

Eigen::Vector2d NetworkPixelToOriginal(const image::ImageGeometry& g, int u, int v) {
  const image::Point2 p = image::NetworkToOriginal(g, {u + 0.5, v + 0.5});
  return {p.x, p.y};
}

std::string CameraParamNames(colmap::CameraModelId model) {
  switch (model) {
    case colmap::CameraModelId::kSimplePinhole:
      return "f,cx,cy";
    case colmap::CameraModelId::kPinhole:
      return "fx,fy,cx,cy";
    case colmap::CameraModelId::kSimpleRadial:
      return "f,cx,cy,k";
    case colmap::CameraModelId::kRadial:
      return "f,cx,cy,k1,k2";
    case colmap::CameraModelId::kOpenCV:
      return "fx,fy,cx,cy,k1,k2,p1,p2";
    default:
      return "";
  }
}

void CheckCameraParams(const std::vector<double>& params, colmap::CameraModelId model, const std::string& what) {
  const std::string names = CameraParamNames(model);
  GTH_USER_CHECK(!names.empty()) << what << ": camera model " << colmap::CameraModelName(model)
                                 << " is not one of SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV";
  const refine::CameraModelInfo info = refine::GetCameraModelInfo(model);
  GTH_USER_CHECK(static_cast<int>(params.size()) == info.num_params)
      << what << ": " << info.name << " takes " << info.num_params << " values (" << names << "), got "
      << params.size();
  for (double p : params) GTH_USER_CHECK(std::isfinite(p)) << what << ": " << p << " is not finite";
  for (int i : info.focal_idx)
    GTH_USER_CHECK(params[i] > 0) << what << ": the focal length must be positive, got " << params[i];
}

std::vector<double> ParseCameraParams(const std::string& text, colmap::CameraModelId model) {
  std::vector<double> params;
  std::istringstream in(text);
  in.imbue(std::locale::classic());
  for (std::string item; std::getline(in, item, ',');) {
    const size_t b = item.find_first_not_of(" \t"), e = item.find_last_not_of(" \t");
    const std::string word = b == std::string::npos ? std::string() : item.substr(b, e - b + 1);
    size_t used = 0;
    double v = 0;
    try {
      v = std::stod(word, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    GTH_USER_CHECK(!word.empty() && used == word.size())
        << "--camera-params: '" << word << "' is not a number (give " << CameraParamNames(model)
        << ", comma-separated)";
    params.push_back(v);
  }
  CheckCameraParams(params, model);
  return params;
}

FocalComparison CompareFocals(const std::vector<std::pair<double, double>>& focals) {
  FocalComparison c;
  for (size_t i = 0; i < focals.size(); ++i) {
    const auto [given, network] = focals[i];
    if (!(given > 0 && network > 0)) continue;
    ++c.known;
    const double off = std::max(given / network, network / given) - 1;
    c.over += off > kFocalDisagreementBound;
    if (c.at < 0 || off > c.largest) {
      c.largest = off;
      c.at = static_cast<int>(i);
    }
  }
  return c;
}

std::string FocalDisagreementWarning(const std::vector<std::pair<double, double>>& focals,
                                     const std::vector<std::string>& names) {
  const FocalComparison c = CompareFocals(focals);
  if (c.over == 0) return "";
  std::ostringstream line;
  line << std::fixed << std::setprecision(1) << "the network's focal length differs from the known one by more than "
       << std::lround(100 * kFocalDisagreementBound) << "% in " << c.over << " of " << c.known
       << " image(s) (most: " << names[c.at] << ", known " << focals[c.at].first << " px, network "
       << focals[c.at].second << " px): the known camera is used (docs/cameras.md)";
  return line.str();
}

}  // namespace gth::sfm
