#include "sfm/import.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>

#include "core/check.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/npy.h"
#include "core/safetensors.h"
#include "core/timer.h"
#include "image/image.h"
#include "image/list.h"
#include "sfm/pi3_predictions.h"
#include "sfm/stages.h"

namespace fs = std::filesystem;

namespace gth::sfm {

void ImportOptions::Check() const {
  GTH_USER_CHECK(!predictions.empty()) << "no predictions file given";
  GTH_USER_CHECK(!sfm.inputs.image_dir.empty()) << "no image folder given (--images)";
  sfm.inputs.Check();
  sfm.output.Check();
  GTH_USER_CHECK(target_size > 0 && target_size % 14 == 0)
      << "--target-size must be a positive multiple of 14, got " << target_size;
  sfm.model.Check();
  sfm.cameras.Check(sfm.model);
  sfm.pose_priors.Check();
  if (sfm.refine) sfm.refine_options.Check();
}

namespace {

const char* LayoutName(ImportLayout l) {
  switch (l) {
    case ImportLayout::kCrop: return "crop";
    case ImportLayout::kPad: return "pad";
    case ImportLayout::kResize: return "resize";
    case ImportLayout::kAuto: break;
  }
  return "auto";
}

// The arrays of a predictions file, .npz/.npy or .safetensors (told apart by their first bytes).
class PredictionArrays {
 public:
  explicit PredictionArrays(const std::string& path) : path_(path) {
    uint8_t head[9] = {};
    {
      std::ifstream in(path, std::ios::binary);
      GTH_USER_CHECK(in) << path << ": cannot open (" << std::strerror(errno) << ")";
      in.read(reinterpret_cast<char*>(head), sizeof(head));
    }
    // safetensors: an 8-byte little-endian header length, then the JSON header.
    GTH_USER_CHECK(head[8] == '{' || (head[0] == 'P' && head[1] == 'K') || head[0] == 0x93)
        << path << ": not a predictions file (.npz, .npy or .safetensors)";
    if (head[8] == '{') {
      st_.emplace(SafetensorsFile::Open(path));
      format_ = "safetensors";
    } else {
      npy_ = std::make_unique<NpyArrays>(NpyArrays::Open(path));
      format_ = "npz";
    }
  }
  const std::string& format() const { return format_; }
  bool Has(const std::string& key) const { return st_ ? st_->Has(key) : npy_->Has(key); }
  std::string Names() const {
    std::string out;
    if (st_)
      for (const TensorInfo& t : st_->tensors()) out += (out.empty() ? "" : ", ") + t.name;
    else
      for (const std::string& n : npy_->names()) out += (out.empty() ? "" : ", ") + n;
    return out;
  }
  void Require(const std::string& key, const std::string& why) const {
    GTH_USER_CHECK(Has(key)) << path_ << ": no array '" << key << "' (" << why << "; the file holds: " << Names()
                             << ")";
  }
  Shape ShapeOf(const std::string& key) const { return st_ ? st_->Info(key).shape : npy_->Info(key).shape; }
  // The array as float32: a floating-point dtype with only finite values.
  Tensor Get(const std::string& key) const {
    const DType dtype = st_ ? st_->Info(key).dtype : npy_->Info(key).dtype;
    GTH_USER_CHECK(dtype == DType::kF16 || dtype == DType::kBF16 || dtype == DType::kF32 || dtype == DType::kF64)
        << path_ << ": '" << key << "' is " << DTypeName(dtype)
        << "; predictions must be floating point (float16, bfloat16, float32 or float64)";
    Tensor t = st_ ? st_->GetFloat(key) : npy_->GetFloat(key);
    const float* p = t.data();
    for (int64_t i = 0; i < t.numel(); ++i)
      GTH_USER_CHECK(std::isfinite(p[i])) << path_ << ": '" << key << "' holds " << (std::isnan(p[i]) ? "NaN" : "infinite")
                                          << " values (first at element " << i << " of shape "
                                          << ShapeToString(t.shape()) << ")";
    return t;
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_, format_;
  std::optional<SafetensorsFile> st_;
  std::unique_ptr<NpyArrays> npy_;
};

// The frame count and map size every array must agree on, and which array set them.
struct Dims {
  int64_t s = 0, h = 0, w = 0;
  std::string from;
};

// `key`'s shape as [S, rest...] matching `pattern` (kH, kW: the maps' size; other entries
// fixed), after dropping a leading batch axis of 1 and, with `trailing_one`, a last axis of 1.
constexpr int64_t kH = -2, kW = -3;
Shape FrameShape(const PredictionArrays& a, const std::string& key, const Shape& pattern, bool trailing_one, Dims* d) {
  Shape shape = a.ShapeOf(key);
  const Shape as_read = shape;
  const size_t want = pattern.size() + 1;
  // The trailing axis first: a single frame's [1, H, W, 1] is then [S = 1, H, W].
  if (trailing_one && shape.size() > want && shape.back() == 1) shape.pop_back();
  if (shape.size() > want && shape.front() == 1) shape.erase(shape.begin());
  std::string expect = "[S";
  for (int64_t p : pattern) expect += p == kH ? ", H" : p == kW ? ", W" : ", " + std::to_string(p);
  expect += trailing_one ? "(, 1)]" : "]";
  bool ok = shape.size() == want;
  for (size_t i = 0; ok && i < pattern.size(); ++i) ok = pattern[i] < 0 || shape[i + 1] == pattern[i];
  GTH_USER_CHECK(ok) << a.path() << ": '" << key << "' has shape " << ShapeToString(as_read) << "; expected "
                     << expect << " (with an optional leading batch axis of 1)";
  if (d->from.empty()) {
    d->s = shape[0];
    d->from = key;
  }
  GTH_USER_CHECK(shape[0] == d->s) << a.path() << ": '" << key << "' has " << shape[0] << " frames but '" << d->from
                                   << "' has " << d->s;
  for (size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] != kH && pattern[i] != kW) continue;
    int64_t& dim = pattern[i] == kH ? d->h : d->w;
    if (dim == 0) dim = shape[i + 1];
    GTH_USER_CHECK(shape[i + 1] == dim) << a.path() << ": '" << key << "' has maps of " << ShapeToString(shape)
                                        << " but the other maps are " << d->h << " x " << d->w << " (H x W)";
  }
  return shape;
}

// What was read, for the report.
struct ImportedPredictions {
  FramePredictions predictions;
  std::string cameras_from;
  std::vector<std::string> keys;
};

// Shapes and keys only (no array data read): the network, the arrays to read and their shapes.
struct ImportPlan {
  ImportNetwork network = ImportNetwork::kVggt;
  Dims dims;
  bool demo_cameras = false;  // VGGT's extrinsic / intrinsic
  std::vector<std::pair<std::string, Shape>> arrays;  // key, shape as [S, ...]
};

ImportPlan PlanImport(const PredictionArrays& a, const ImportOptions& o) {
  ImportPlan p;
  const bool vggt = a.Has("pose_enc") || (a.Has("extrinsic") && a.Has("intrinsic"));
  const bool pi3 = a.Has("camera_poses") && a.Has("local_points");
  p.network = o.network;
  if (p.network == ImportNetwork::kAuto) {
    GTH_USER_CHECK(vggt || pi3) << a.path()
                                << ": neither VGGT predictions (pose_enc, or extrinsic and intrinsic) nor Pi3's "
                                   "(camera_poses, local_points, points, conf); the file holds: "
                                << a.Names();
    GTH_USER_CHECK(!(vggt && pi3)) << a.path() << ": holds both VGGT and Pi3 arrays: pass --model vggt or --model pi3";
    p.network = vggt ? ImportNetwork::kVggt : ImportNetwork::kPi3;
  }
  const bool pointmap = o.sfm.model.points == PointSource::kPointMap;
  auto add = [&](const std::string& key, const Shape& pattern, bool trailing_one) {
    p.arrays.emplace_back(key, FrameShape(a, key, pattern, trailing_one, &p.dims));
  };
  if (p.network == ImportNetwork::kVggt) {
    // The maps first: they fix S, H and W for the messages about the cameras.
    if (pointmap) {
      a.Require("world_points", "VGGT's point head, for --points pointmap");
      a.Require("world_points_conf", "VGGT's point confidence, for --points pointmap");
      add("world_points", {kH, kW, 3}, false);
      add("world_points_conf", {kH, kW}, true);
      // The depth maps, when saved too, find each point's other views (the tracks).
      if (a.Has("depth")) add("depth", {kH, kW}, true);
    } else {
      a.Require("depth", "VGGT's depth head, for --points depth");
      a.Require("depth_conf", "VGGT's depth confidence, for --points depth");
      add("depth", {kH, kW}, true);
      add("depth_conf", {kH, kW}, true);
    }
    p.demo_cameras = a.Has("extrinsic") && a.Has("intrinsic");
    if (p.demo_cameras) {
      // [S, 3, 4] as the demo writes it, or homogeneous [S, 4, 4].
      const Shape e = a.ShapeOf("extrinsic");
      add("extrinsic", {e.size() >= 2 && e[e.size() - 2] == 4 ? 4 : 3, 4}, false);
      add("intrinsic", {3, 3}, false);
    } else {
      a.Require("pose_enc", "VGGT's camera head (or the demo's extrinsic and intrinsic)");
      add("pose_enc", {9}, false);
    }
  } else {
    a.Require("local_points", "Pi3's camera-frame points");
    a.Require("points", "Pi3's world points");
    a.Require("conf", "Pi3's confidence logits");
    a.Require("camera_poses", "Pi3's camera-to-world poses");
    add("local_points", {kH, kW, 3}, false);
    add("points", {kH, kW, 3}, false);
    add("conf", {kH, kW}, true);
    add("camera_poses", {4, 4}, false);
  }
  return p;
}

// A rigid transform from the first three rows of a row-major [R | t] with 4 columns; R must be a
// rotation.
colmap::Rigid3d RigidOf(const float* m, const std::string& label) {
  Eigen::Matrix3d r;
  Eigen::Vector3d t;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) r(i, j) = m[4 * i + j];
    t(i) = m[4 * i + 3];
  }
  const double off = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  GTH_USER_CHECK(off < 1e-3 && r.determinant() > 0)
      << label << " is not a rotation (|R^T R - I| = " << off << ", det " << r.determinant() << ")";
  colmap::Rigid3d out;
  out.rotation = Eigen::Quaterniond(r).normalized();
  out.translation = t;
  return out;
}

ImportedPredictions ReadPredictions(const PredictionArrays& a, const ImportPlan& p,
                                    const std::vector<image::ImageGeometry>& geometry, bool tracks, RunLog* log) {
  ImportedPredictions r;
  const int s = static_cast<int>(p.dims.s), h = static_cast<int>(p.dims.h), w = static_cast<int>(p.dims.w);
  std::map<std::string, Tensor> t;
  for (const auto& [key, shape] : p.arrays) {
    t[key] = a.Get(key).Reshape(shape);
    r.keys.push_back(key);
  }
  FramePredictions& fp = r.predictions;
  if (p.network == ImportNetwork::kPi3) {
    Pi3ConversionOptions conv;
    conv.content = geometry;
    std::vector<Notice> warnings;
    fp = Pi3ToFramePredictions(t["local_points"], t["points"], t["conf"], t["camera_poses"], conv, &warnings);
    for (Notice& n : warnings) log->Warn(std::move(n));
    r.cameras_from = "camera_poses, intrinsics fitted to local_points";
    return r;
  }
  fp.width = w;
  fp.height = h;
  if (p.demo_cameras) {
    const Tensor& e = t["extrinsic"];
    for (int f = 0; f < s; ++f) {
      const std::string label = a.path() + ": 'extrinsic' of frame " + std::to_string(f);
      NetworkCamera cam;
      cam.cam_from_world = RigidOf(e.data() + f * e.dim(1) * 4, label);
      const float* k = t["intrinsic"].data() + 9 * f;
      cam.fx = k[0];
      cam.fy = k[4];
      cam.cx = k[2];
      cam.cy = k[5];
      GTH_USER_CHECK(cam.fx > 0 && cam.fy > 0 && std::abs(k[1]) <= 1e-6 * cam.fx && k[8] == 1.0f)
          << a.path() << ": 'intrinsic' of frame " << f
          << " is not a pinhole matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0";
      fp.cameras.push_back(cam);
    }
    r.cameras_from = "extrinsic, intrinsic";
  } else {
    std::vector<Notice> warnings;
    fp.cameras = DecodePoseEncoding(t["pose_enc"], w, h, &warnings);
    for (Notice& n : warnings) log->Warn(std::move(n));
    r.cameras_from = "pose_enc";
  }
  if (t.count("depth")) fp.depth = t["depth"];
  if (t.count("depth_conf")) fp.depth_conf = t["depth_conf"];
  if (t.count("world_points")) {
    fp.world_points = t["world_points"];
    fp.points_conf = t["world_points_conf"];
    if (!t.count("depth") && tracks)
      log->Warn(a.path() + ": no 'depth' array: the points are seen in one view each (tracks need the depth maps)");
  }
  return r;
}

// The images in frame order: --image-list, or the folder's files sorted by name bytes (the
// official demos' sorted(glob(...)) and sorted(os.listdir(...))).
std::vector<std::string> ImagePaths(const ImportOptions& o) {
  std::vector<image::SkippedFile> skipped;
  std::vector<std::string> listed = image::ListImages(o.sfm.inputs.image_dir, &skipped);
  if (o.image_list.empty()) {
    std::sort(listed.begin(), listed.end(), [](const std::string& a, const std::string& b) {
      return fs::path(a).filename().string() < fs::path(b).filename().string();
    });
    return listed;
  }
  std::ifstream in(o.image_list);
  GTH_USER_CHECK(in) << o.image_list << ": cannot open (" << std::strerror(errno) << ")";
  std::vector<std::string> out;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (line.empty()) continue;
    const fs::path p = fs::path(o.sfm.inputs.image_dir) / line;
    std::error_code ec;
    GTH_USER_CHECK(fs::is_regular_file(p, ec))
        << o.image_list << ":" << n << ": no image '" << line << "' in " << o.sfm.inputs.image_dir;
    out.push_back(p.string());
  }
  GTH_USER_CHECK(!out.empty()) << o.image_list << ": names no image";
  return out;
}

bool SameGeometry(const std::vector<image::ImageGeometry>& a, const std::vector<image::ImageGeometry>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (std::memcmp(&a[i], &b[i], sizeof(a[i])) != 0) return false;
  return true;
}

// Track candidates for an import (no frame descriptors): frames whose optical axes agree most.
Eigen::MatrixXf ViewingDirectionSimilarity(const std::vector<NetworkCamera>& cameras) {
  const int s = static_cast<int>(cameras.size());
  std::vector<Eigen::Vector3d> axis;
  for (const NetworkCamera& c : cameras) axis.push_back(c.cam_from_world.rotation.inverse() * Eigen::Vector3d::UnitZ());
  Eigen::MatrixXf sim(s, s);
  for (int i = 0; i < s; ++i)
    for (int j = 0; j < s; ++j) sim(i, j) = static_cast<float>(axis[i].dot(axis[j]));
  return sim;
}

// 8 x 8 block means (R, G, B in [0, 1]) of a picture given as value(x, y, channel) over
// [0, width) x [0, height).
constexpr int kThumb = 8;
using Thumbnail = std::array<float, kThumb * kThumb * 3>;
template <typename Value>
Thumbnail BlockMeans(int width, int height, Value&& value) {
  Thumbnail t{};
  std::array<int, kThumb * kThumb> count{};
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const int b = (y * kThumb / height) * kThumb + x * kThumb / width;
      for (int c = 0; c < 3; ++c) t[3 * b + c] += value(x, y, c);
      ++count[b];
    }
  for (int b = 0; b < kThumb * kThumb; ++b)
    for (int c = 0; c < 3; ++c) t[3 * b + c] /= std::max(1, count[b]);
  return t;
}

float MeanAbsDifference(const Thumbnail& a, const Thumbnail& b) {
  float d = 0;
  for (size_t i = 0; i < a.size(); ++i) d += std::abs(a[i] - b[i]);
  return d / static_cast<float>(a.size());
}

// VGGT's outputs carry the network input they were made from (`images` [S, 3, H, W] in [0, 1]):
// each frame's image content is compared with the part of each original photograph it shows, at
// 8 x 8 blocks, so that images in another order than the predictions (natural instead of sorted
// names, another folder) are refused instead of giving a wrong model.
void CheckSavedInput(const PredictionArrays& a, const ImportPlan& plan, const std::vector<image::ImageGeometry>& geometry,
                     const std::vector<std::string>& paths, const image::LoadOptions& load, RunLog* log) {
  Dims dims = plan.dims;
  try {
    FrameShape(a, "images", {3, kH, kW}, false, &dims);
  } catch (const Error& e) {
    log->Warn(std::string(e.what()) + ": the order of the images is not checked against it");
    return;
  }
  // 12 bytes a pixel as float32: a very long sequence is not checked rather than held.
  if (ShapeNumel(a.ShapeOf("images")) > (int64_t{1} << 28)) {
    log->Warn(a.path() + ": 'images' is too large to check the order of the images against (more than 1 GB)");
    return;
  }
  const Tensor saved = a.Get("images");
  const int s = static_cast<int>(plan.dims.s), h = static_cast<int>(plan.dims.h), w = static_cast<int>(plan.dims.w);
  std::vector<Thumbnail> input, original;
  for (int f = 0; f < s; ++f) {
    const image::ImageGeometry& g = geometry[f];
    const float* img = saved.data() + static_cast<int64_t>(f) * 3 * h * w;
    input.push_back(BlockMeans(g.resized_width, g.visible_height, [&](int x, int y, int c) {
      return img[(static_cast<int64_t>(c) * h + g.pad_top + y) * w + g.pad_left + x];
    }));
    // The original's rows the network saw (crop mode drops some).
    const image::RgbImage rgb = image::LoadImage(paths[f], load).rgb;
    const int y0 = static_cast<int>(std::floor(g.crop_top * g.ScaleY()));
    const int y1 = std::max(y0 + 1, static_cast<int>(std::ceil((g.crop_top + g.visible_height) * g.ScaleY())));
    original.push_back(BlockMeans(rgb.width, std::min(y1, rgb.height) - y0, [&](int x, int y, int c) {
      return rgb.Row(y0 + y)[3 * x + c] / 255.0f;
    }));
  }
  for (int f = 0; f < s; ++f) {
    const float own = MeanAbsDifference(input[f], original[f]);
    int best = f;
    float other = own;
    for (int j = 0; j < s; ++j) {
      const float d = MeanAbsDifference(input[f], original[j]);
      if (d < other) best = j, other = d;
    }
    const std::string name = fs::path(paths[f]).filename().string();
    GTH_USER_CHECK(best == f || own < 0.02f || other > 0.5f * own)
        << a.path() << ": frame " << f << "'s saved network input ('images') shows "
        << fs::path(paths[best]).filename().string() << " rather than " << name
        << ", the image paired with it: the images are not in the predictions' order (--image-list gives it)";
    GTH_USER_CHECK(own < 0.15f) << a.path() << ": frame " << f << "'s saved network input ('images') does not show "
                                << name << " (mean difference " << own
                                << " of 1): another folder, or another preprocessing (--mode)";
  }
}

}  // namespace

std::vector<image::ImageGeometry> ImportGeometry(const std::vector<std::array<int, 2>>& sizes, int width, int height,
                                                 ImportLayout layout, int target_size, ImportLayout* chosen) {
  GTH_CHECK(!sizes.empty());
  auto vggt = [&](image::VggtMode mode) -> std::optional<std::vector<image::ImageGeometry>> {
    image::VggtPreprocessOptions pre;
    pre.mode = mode;
    pre.target_size = target_size;
    try {
      return image::VggtGeometry(sizes, pre);
    } catch (const Error&) {
      return std::nullopt;  // a size the loader refuses cannot be what the arrays came from
    }
  };
  auto resize = [&]() {
    std::vector<image::ImageGeometry> out;
    for (const auto& sz : sizes) {
      image::ImageGeometry g;
      g.original_width = sz[0];
      g.original_height = sz[1];
      g.resized_width = g.tensor_width = width;
      g.resized_height = g.visible_height = g.tensor_height = height;
      out.push_back(g);
    }
    return out;
  };
  auto fits = [&](const std::optional<std::vector<image::ImageGeometry>>& g) {
    return g && (*g)[0].tensor_width == width && (*g)[0].tensor_height == height;
  };
  auto size_of = [](const std::optional<std::vector<image::ImageGeometry>>& g) {
    return g ? std::to_string((*g)[0].tensor_width) + "x" + std::to_string((*g)[0].tensor_height)
             : std::string("no size (an image too elongated)");
  };
  const std::string arrays = std::to_string(width) + "x" + std::to_string(height);
  const std::string first = std::to_string(sizes[0][0]) + "x" + std::to_string(sizes[0][1]);
  if (layout == ImportLayout::kResize) {
    *chosen = layout;
    return resize();
  }
  if (layout == ImportLayout::kCrop || layout == ImportLayout::kPad) {
    const auto g = vggt(layout == ImportLayout::kCrop ? image::VggtMode::kCrop : image::VggtMode::kPad);
    GTH_USER_CHECK(fits(g)) << "the predictions' maps are " << arrays << " (W x H), but VGGT's loader in "
                            << LayoutName(layout) << " mode at " << target_size << " gives " << size_of(g)
                            << " for these images (first " << first << "): check --mode, --target-size and the images";
    *chosen = layout;
    return *g;
  }
  const auto crop = vggt(image::VggtMode::kCrop), pad = vggt(image::VggtMode::kPad);
  int pw = 0, ph = 0;
  image::Pi3LoaderSize(sizes[0][0], sizes[0][1], &pw, &ph);
  const bool pi3 = pw == width && ph == height;
  std::vector<ImportLayout> matches;
  if (fits(crop)) matches.push_back(ImportLayout::kCrop);
  if (fits(pad) && !(fits(crop) && SameGeometry(*crop, *pad))) matches.push_back(ImportLayout::kPad);
  if (pi3) matches.push_back(ImportLayout::kResize);
  GTH_USER_CHECK(!matches.empty())
      << "the predictions' maps are " << arrays << " (W x H), which no known preprocessing of these images (first "
      << first << ") gives: VGGT's crop " << size_of(crop) << ", pad " << size_of(pad) << " at " << target_size
      << ", Pi3's loader " << pw << "x" << ph << "; pass --mode (crop, pad or resize) and --target-size";
  GTH_USER_CHECK(matches.size() == 1)
      << "the predictions' maps (" << arrays << ") fit both " << LayoutName(matches[0]) << " and "
      << LayoutName(matches[1]) << " preprocessing of these images: pass --mode " << LayoutName(matches[0])
      << " or --mode " << LayoutName(matches[1]);
  *chosen = matches[0];
  return matches[0] == ImportLayout::kCrop ? *crop : matches[0] == ImportLayout::kPad ? *pad : resize();
}

nlohmann::json RunImport(const ImportOptions& io) {
  io.Check();
  SfmOptions o = io.sfm;
  RunLog log;
  Stages stages(&log);
  // Keys and shapes first (headers only), then the images, then the arrays' data.
  const PredictionArrays arrays(io.predictions);
  const ImportPlan plan = PlanImport(arrays, io);
  StagedDirectory out(o.output.dir, o.output.overwrite, {o.inputs.image_dir, io.predictions, io.image_list});
  o.inputs.image_paths = ImagePaths(io);
  GTH_USER_CHECK(static_cast<int64_t>(o.inputs.image_paths.size()) == plan.dims.s)
      << io.predictions << ": '" << plan.dims.from << "' has " << plan.dims.s << " frames but " << o.inputs.image_dir
      << " has " << o.inputs.image_paths.size()
      << " images (frame i is the i-th file name in sorted order; --image-list gives another)";
  InputChecks checks = InputChecksFor(o);
  checks.megaloc_input = false;  // no descriptors: the predictions are made
  const InputImages inputs = ReadInputs(o.inputs, checks, nullptr, &log);
  GTH_USER_CHECK(static_cast<int64_t>(inputs.paths.size()) == plan.dims.s)
      << o.inputs.image_dir << ": " << inputs.paths.size() << " readable images for " << plan.dims.s
      << " frames of predictions";
  stages.Done("decode");
  const KnownCameras known = ReadKnownCameras(o.cameras, o.pose_priors, o.model, inputs);
  ImportLayout layout = ImportLayout::kAuto;
  const std::vector<image::ImageGeometry> geometry =
      ImportGeometry(inputs.sizes, static_cast<int>(plan.dims.w), static_cast<int>(plan.dims.h), io.layout,
                     io.target_size, &layout);
  GTH_LOG(kInfo) << "predictions: " << (plan.network == ImportNetwork::kPi3 ? "Pi3" : "VGGT") << ", " << plan.dims.s
                 << " frames of " << plan.dims.w << "x" << plan.dims.h << ", " << LayoutName(layout)
                 << " preprocessing";
  o.network.mode = layout == ImportLayout::kPad ? image::VggtMode::kPad : image::VggtMode::kCrop;
  o.network.kind = plan.network == ImportNetwork::kPi3 ? NetworkKind::kPi3 : NetworkKind::kVggt;
  if (plan.network == ImportNetwork::kVggt && arrays.Has("images")) {
    CheckSavedInput(arrays, plan, geometry, inputs.paths, checks.Reread(), &log);
  }
  ImportedPredictions imported = ReadPredictions(arrays, plan, geometry, o.model.max_track_views > 0, &log);
  stages.Done("read_predictions");
  const Eigen::MatrixXf related = ViewingDirectionSimilarity(imported.predictions.cameras);
  ModelResult model = BuildModel(o.model, checks.Reread(), std::move(imported.predictions), geometry,
                                 inputs.paths, inputs.names, related, known, &log);
  stages.Done("build_model");
  nlohmann::json refine;
  if (o.refine) {
    refine = RefineModel(o.refine_options, o.inputs.image_dir, o.output.text, out.path(), known, &model, &log);
    stages.Done("refine");
  } else {
    MoveToPosePriors(known.poses, &model);
  }
  const Descriptors descriptors{Eigen::MatrixXf(), "none (imported predictions)", false};
  nlohmann::json imported_json = {{"predictions", io.predictions},
                                   {"format", arrays.format()},
                                   {"network", plan.network == ImportNetwork::kPi3 ? "pi3" : "vggt"},
                                   {"cameras_from", imported.cameras_from},
                                   {"arrays", imported.keys},
                                   {"preprocessing", LayoutName(layout)},
                                   {"target_size", io.target_size},
                                   {"image_order", io.image_list.empty() ? "file names sorted" : io.image_list}};
  const RunSummary run{inputs,  {static_cast<int>(plan.dims.w), static_cast<int>(plan.dims.h)},
                       descriptors, {},
                       {},      nullptr,
                       nullptr, model,
                       known,   refine,
                       &stages,
                       imported_json};
  const nlohmann::json report = WriteOutputs(o, out.path(), run, &log);
  out.Commit();
  return report;
}

}  // namespace gth::sfm
