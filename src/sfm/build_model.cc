#include "sfm/build_model.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <list>
#include <map>
#include <numeric>
#include <random>
#include <unordered_map>

#include "colmap_plugin/database.h"
#include "colmap_plugin/reconstruction_io.h"
#include "core/check.h"
#include "refine/camera_models.h"

namespace gth::sfm {

void BuildModelOptions::Check() const {
  GTH_USER_CHECK(conf_percentile >= 0 && conf_percentile < 100)
      << "--conf-percentile must be in [0, 100), got " << conf_percentile;
  GTH_USER_CHECK(conf_threshold >= 0) << "--conf-threshold must be >= 0, got " << conf_threshold;
  GTH_USER_CHECK(max_points >= 0) << "--max-points must be >= 0, got " << max_points;
  GTH_USER_CHECK(max_track_views >= 0) << "--track-views must be >= 0, got " << max_track_views;
  GTH_USER_CHECK(track_depth_tolerance > 0) << "track depth tolerance must be positive";
  GTH_USER_CHECK(min_track_length >= 1)
      << "--min-track-length must be >= 1, got " << min_track_length;
  GTH_USER_CHECK(!CameraParamNames(camera_model).empty())
      << "--camera-model must be SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL or OPENCV, got "
      << colmap::CameraModelName(camera_model);
}

namespace {

struct Candidate {
  int frame, u, v;
  float conf;
  Eigen::Vector3d xyz;
};

// Keeps the most confident candidate per voxel; the voxel size is searched so that about
// `budget` voxels are occupied.
std::vector<Candidate> VoxelSubsample(std::vector<Candidate> c, int64_t budget) {
  if (static_cast<int64_t>(c.size()) <= budget) return c;
  Eigen::Vector3d lo = c[0].xyz, hi = c[0].xyz;
  for (const Candidate& p : c) {
    lo = lo.cwiseMin(p.xyz);
    hi = hi.cwiseMax(p.xyz);
  }
  const double extent = std::max((hi - lo).maxCoeff(), 1e-12);
  auto pick = [&](double size) {
    std::unordered_map<uint64_t, size_t> best;
    best.reserve(c.size());
    for (size_t i = 0; i < c.size(); ++i) {
      const Eigen::Vector3d q = ((c[i].xyz - lo) / size).array().floor();
      // Exact key: sizes are >= extent / 4096, so each index fits in 21 bits.
      const uint64_t key = static_cast<uint64_t>(q.x()) | (static_cast<uint64_t>(q.y()) << 21) |
                           (static_cast<uint64_t>(q.z()) << 42);
      auto [it, inserted] = best.emplace(key, i);
      if (!inserted && c[i].conf > c[it->second].conf) it->second = i;
    }
    std::vector<size_t> idx;
    for (const auto& [k, i] : best) idx.push_back(i);
    std::sort(idx.begin(), idx.end());
    return idx;
  };
  // Bisection on log(size): more voxels for smaller sizes.
  double small = extent / 4096, large = extent;
  std::vector<size_t> chosen = pick(large);
  for (int it = 0; it < 24; ++it) {
    const double mid = std::sqrt(small * large);
    std::vector<size_t> idx = pick(mid);
    if (static_cast<int64_t>(idx.size()) > budget)
      small = mid;
    else {
      large = mid;
      chosen = std::move(idx);
    }
  }
  std::vector<Candidate> out;
  for (size_t i : chosen) out.push_back(c[i]);
  return out;
}

// Frame maps on demand with the most recent `capacity` kept: the tracks of one frame's points
// look into that frame's most related frames, so consecutive points reuse them.
class MapCache {
 public:
  MapCache(const FramePredictions& pred, size_t capacity) : pred_(pred), capacity_(capacity) {}
  const FrameMaps& Get(int frame) {
    auto it = index_.find(frame);
    if (it != index_.end()) {
      lru_.splice(lru_.begin(), lru_, it->second);
      return it->second->second;
    }
    if (lru_.size() >= capacity_) {
      index_.erase(lru_.back().first);
      lru_.pop_back();
    }
    lru_.emplace_front(frame, pred_.Maps(frame));
    index_[frame] = lru_.begin();
    return lru_.front().second;
  }

 private:
  const FramePredictions& pred_;
  size_t capacity_;
  std::list<std::pair<int, FrameMaps>> lru_;
  std::unordered_map<int, std::list<std::pair<int, FrameMaps>>::iterator> index_;
};

// Calls fn(u, v, index in the frame, confidence) for every finite confidence on image content.
template <typename Fn>
void ForEachContentConfidence(
    const image::ImageGeometry& g, int h, int w, const Tensor& conf, Fn fn) {
  GTH_CHECK(conf.numel() == int64_t{h} * w)
      << "confidence map " << ShapeToString(conf.shape()) << ", expected " << h << "x" << w;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      if (!g.Contains(u + 0.5, v + 0.5)) continue;
      const int64_t i = int64_t{v} * w + u;
      const float c = conf[i];
      if (std::isfinite(c)) fn(u, v, i, c);
    }
}

// Float <-> unsigned key with the same order (finite values).
uint32_t OrderKey(float x) {
  uint32_t b;
  std::memcpy(&b, &x, sizeof(b));
  return (b & 0x80000000u) ? ~b : (b | 0x80000000u);
}
float FromOrderKey(uint32_t k) {
  const uint32_t b = (k & 0x80000000u) ? (k & 0x7fffffffu) : ~k;
  float x;
  std::memcpy(&x, &b, sizeof(x));
  return x;
}

// The order statistics `ranks` (0-based, ascending) of every frame's content confidences, exactly,
// in two passes over the frames: a histogram of the keys' high 16 bits, then of the low 16 bits
// within the bins that hold the ranks. Memory: the histograms, whatever the number of frames.
std::vector<float> ConfidenceOrderStatistics(
    const std::function<void(const std::function<void(float)>&)>& for_all,
    const std::vector<int64_t>& ranks) {
  std::vector<int64_t> hi(65536, 0);
  for_all([&](float c) { ++hi[OrderKey(c) >> 16]; });
  std::vector<uint32_t> bin(ranks.size());
  std::vector<int64_t> before(ranks.size());  // values in lower bins
  for (size_t r = 0; r < ranks.size(); ++r) {
    int64_t seen = 0;
    uint32_t b = 0;
    while (seen + hi[b] <= ranks[r]) seen += hi[b++];
    bin[r] = b;
    before[r] = seen;
  }
  std::map<uint32_t, std::vector<int64_t>> lo;
  for (uint32_t b : bin) lo[b].assign(65536, 0);
  for_all([&](float c) {
    const uint32_t k = OrderKey(c);
    auto it = lo.find(k >> 16);
    if (it != lo.end()) ++it->second[k & 0xffffu];
  });
  std::vector<float> out;
  for (size_t r = 0; r < ranks.size(); ++r) {
    const std::vector<int64_t>& h = lo.at(bin[r]);
    int64_t seen = before[r];
    uint32_t b = 0;
    while (seen + h[b] <= ranks[r]) seen += h[b++];
    out.push_back(FromOrderKey((bin[r] << 16) | b));
  }
  return out;
}

}  // namespace

FrameMaps FramePredictions::Maps(int frame) const {
  const bool held = depth.numel() > 0 || world_points.numel() > 0;
  if (!held) {
    GTH_CHECK(load_maps) << "frame predictions hold no maps and no way to read them";
    return load_maps(frame);
  }
  const int64_t hw = int64_t{height} * width;
  auto slice = [&](const Tensor& t, int64_t per, Shape shape) {
    if (t.numel() == 0) return Tensor();
    GTH_CHECK(t.numel() == static_cast<int64_t>(cameras.size()) * per) << ShapeToString(t.shape());
    return Tensor::View(const_cast<float*>(t.data()) + frame * per, std::move(shape), nullptr);
  };
  return {slice(depth, hw, {height, width}), slice(depth_conf, hw, {height, width}),
          slice(world_points, 3 * hw, {height, width, 3}), slice(points_conf, hw, {height, width})};
}

namespace {

// A COLMAP camera of the chosen model for pinhole intrinsics p = (fx, fy, cx, cy): the
// single-focal models take the mean focal length, distortion terms are zero.
colmap::Camera MakeCamera(colmap::CameraModelId model,
                          colmap::camera_t id,
                          const Eigen::Vector4d& p,
                          const image::ImageGeometry& g) {
  colmap::Camera cam;
  cam.camera_id = id;
  cam.model_id = model;
  cam.width = static_cast<uint64_t>(g.original_width);
  cam.height = static_cast<uint64_t>(g.original_height);
  if (refine::GetCameraModelInfo(model).focal_idx.size() == 2)
    cam.params = {p[0], p[1], p[2], p[3]};
  else
    cam.params = {(p[0] + p[1]) / 2, p[2], p[3]};
  cam.params.resize(colmap::CameraModelNumParams(model), 0.0);
  return cam;
}

// The geometric mean of a camera's focal lengths (fx fy or f f).
double FocalOf(const colmap::Camera& cam) {
  const std::vector<int> idx = refine::GetCameraModelInfo(cam.model_id).focal_idx;
  return std::sqrt(cam.params[idx.front()] * cam.params[idx.back()]);
}

// At most o.max_points candidates: by voxel where asked, then a seeded random choice kept in
// (frame, row, column) order.
std::vector<Candidate> SubsampleCandidates(const BuildModelOptions& o,
                                           std::vector<Candidate> cand) {
  if (o.max_points > 0 && static_cast<int64_t>(cand.size()) > o.max_points) {
    if (o.subsample == Subsample::kVoxel) cand = VoxelSubsample(std::move(cand), o.max_points);
    if (static_cast<int64_t>(cand.size()) > o.max_points) {
      std::mt19937_64 rng(o.seed);
      std::shuffle(cand.begin(), cand.end(), rng);
      cand.resize(o.max_points);
      std::sort(cand.begin(), cand.end(), [](const Candidate& a, const Candidate& b) {
        return std::tie(a.frame, a.v, a.u) < std::tie(b.frame, b.v, b.u);
      });
    }
  }
  return cand;
}

// BuildReconstruction's steps, in its order, and what they share: the inputs, the frames'
// maps (read frame by frame through a cache), and the model and statistics being built.
struct ModelBuilder {
  ModelBuilder(const BuildModelOptions& options,
               const FramePredictions& predictions,
               const std::vector<image::ImageGeometry>& geometries,
               BuildModelStats& stats)
      : o(options),
        pred(predictions),
        geometry(geometries),
        st(stats),
        s(static_cast<int>(predictions.cameras.size())),
        h(predictions.height),
        w(predictions.width),
        use_points(options.points == PointSource::kPointMap),
        maps(predictions, 32) {}

  // The confidence of the chosen point source.
  const Tensor& Conf(const FrameMaps& m) const { return use_points ? m.points_conf : m.depth_conf; }

  // fn(c) for every content confidence, frame by frame.
  void ForAllConfidences(const std::function<void(float)>& fn) {
    for (int f = 0; f < s; ++f)
      ForEachContentConfidence(geometry[f], h, w, Conf(maps.Get(f)),
                               [&](int, int, int64_t, float c) { fn(c); });
  }

  void AddCamerasAndImages(const std::vector<std::string>& names,
                           const std::vector<KnownIntrinsics>& known);
  // Frame f's world point at network pixel (u, v), depth d: along the network's ray, or the known
  // camera's undistorted ray at depth d rescaled.
  Eigen::Vector3d Unproject(int f, int u, int v, double d) const;
  // Where the world point x falls in frame f's network input (pixel-index coordinates) and its
  // depth there in the network's own scale; false behind the camera.
  bool ProjectToNetwork(int f, const Eigen::Vector3d& x, double* u, double* v, double* depth) const;
  const colmap::Camera& CameraOf(int f) const { return rec.cameras.at(rec.images.at(f + 1).camera_id); }
  double ConfidenceCutoff(int64_t n);
  std::vector<Candidate> CollectCandidates(int64_t n, double cutoff);
  void AddPoints(const std::vector<Candidate>& cand);
  void AddTrackObservations(double cutoff);

  const BuildModelOptions& o;
  const FramePredictions& pred;
  const std::vector<image::ImageGeometry>& geometry;
  BuildModelStats& st;
  const int s, h, w;  // s frames of h x w network pixels
  const bool use_points;
  MapCache maps;
  colmap::Reconstruction rec;
  // Per frame: known focal over the network's (the depth's rescaling), 0 where the network's
  // camera is used.
  std::vector<double> depth_scale;
};

// Cameras and images: one camera per frame, or one shared camera with the mean intrinsics; a
// known camera as given, a known focal in place of the network's. Then each known frame's depth
// scale: the network saw the image with its own focal, and what it put at depth d with that
// focal is at depth d f_known / f_network with the known one (the same extent across the view,
// and the parallax of its baselines explained by the known focal).
void ModelBuilder::AddCamerasAndImages(const std::vector<std::string>& names,
                                       const std::vector<KnownIntrinsics>& known) {
  auto known_at = [&](int f) { return known.empty() ? KnownIntrinsics() : known[f]; };
  const bool given = known_at(0).camera.has_value();
  std::vector<Eigen::Vector4d> network(s), pinhole(s);
  for (int f = 0; f < s; ++f) {
    network[f] = pinhole[f] = PinholeInOriginal(pred.cameras[f], geometry[f]);
    if (known_at(f).focal > 0) pinhole[f].head<2>().setConstant(known[f].focal);
  }
  if (o.shared_camera && !given) {
    for (int f = 1; f < s; ++f)
      GTH_USER_CHECK(geometry[f].original_width == geometry[0].original_width &&
                     geometry[f].original_height == geometry[0].original_height)
          << "--shared-camera needs images of one size, but " << names[0] << " is "
          << geometry[0].original_width << "x" << geometry[0].original_height << " and " << names[f]
          << " is " << geometry[f].original_width << "x" << geometry[f].original_height;
    Eigen::Vector4d mean = Eigen::Vector4d::Zero();
    for (const auto& p : pinhole) mean += p / s;
    rec.cameras[1] = MakeCamera(o.camera_model, 1, mean, geometry[0]);
  }
  for (int f = 0; f < s; ++f) {
    colmap::camera_t cid = o.shared_camera ? 1 : static_cast<colmap::camera_t>(f + 1);
    if (given) {
      GTH_CHECK(known[f].camera) << "given cameras for some frames only";
      cid = known[f].camera->camera_id;
      rec.cameras[cid] = *known[f].camera;
    } else if (!o.shared_camera) {
      rec.cameras[cid] = MakeCamera(o.camera_model, cid, pinhole[f], geometry[f]);
    }
    colmap::Image& img = rec.images[f + 1];
    img.image_id = static_cast<colmap::image_t>(f + 1);
    img.camera_id = cid;
    img.name = names[f];
    img.cam_from_world = pred.cameras[f].cam_from_world;
  }
  depth_scale.assign(s, 0);
  st.focals.assign(s, {0, 0});
  for (int f = 0; f < s; ++f) {
    const double net = std::sqrt(network[f][0] * network[f][1]);
    st.focals[f] = {0, net};
    if (!known_at(f).known()) continue;
    st.focals[f].first = FocalOf(CameraOf(f));
    depth_scale[f] = st.focals[f].first / net;
  }
}

Eigen::Vector3d ModelBuilder::Unproject(int f, int u, int v, double d) const {
  const NetworkCamera& c = pred.cameras[f];
  if (!(depth_scale[f] > 0)) return UnprojectPixel(c, u, v, d);
  const Eigen::Vector2d n =
      refine::PixelToNormalized(CameraOf(f), NetworkPixelToOriginal(geometry[f], u, v));
  const Eigen::Vector3d in_cam = d * depth_scale[f] * Eigen::Vector3d(n.x(), n.y(), 1);
  return c.cam_from_world.rotation.conjugate() * (in_cam - c.cam_from_world.translation);
}

bool ModelBuilder::ProjectToNetwork(int f, const Eigen::Vector3d& x, double* u, double* v,
                                    double* depth) const {
  const NetworkCamera& c = pred.cameras[f];
  const Eigen::Vector3d xc = c.cam_from_world * x;
  if (!(xc.z() > 0)) return false;
  if (!(depth_scale[f] > 0)) {
    *u = c.fx * xc.x() / xc.z() + c.cx;
    *v = c.fy * xc.y() / xc.z() + c.cy;
    *depth = xc.z();
    return true;
  }
  Eigen::Vector2d p;
  if (!refine::ProjectPoint(CameraOf(f), c.cam_from_world, x, &p)) return false;
  const image::Point2 q = image::OriginalToNetwork(geometry[f], {p.x(), p.y()});
  *u = q.x - 0.5;  // pixel-index coordinates, as the network's own projection gives them
  *v = q.y - 0.5;
  *depth = xc.z() / depth_scale[f];
  return true;
}

// The confidence cut-off: the threshold, raised to the percentile of the n content confidences
// where one is asked for.
double ModelBuilder::ConfidenceCutoff(int64_t n) {
  auto for_all = [&](const std::function<void(float)>& fn) { ForAllConfidences(fn); };
  double cutoff = o.conf_threshold;
  if (o.conf_percentile > 0 && n > 0) {
    // Linear interpolation between the order statistics around the percentile's rank.
    const double rank = o.conf_percentile / 100.0 * (n - 1);
    const int64_t lo = static_cast<int64_t>(rank);
    const std::vector<float> v = ConfidenceOrderStatistics(
        for_all, lo + 1 < n ? std::vector<int64_t>{lo, lo + 1} : std::vector<int64_t>{lo});
    double value = v[0];
    if (v.size() > 1) value += (rank - lo) * (v[1] - value);
    cutoff = std::max(cutoff, value);
  }
  return cutoff;
}

// The candidates among the n content pixels: confident enough, with a finite 3D point; above
// the cap they are thinned evenly. A sample of all n confidences is kept for the report.
std::vector<Candidate> ModelBuilder::CollectCandidates(int64_t n, double cutoff) {
  const int64_t sample_step = std::max<int64_t>(1, n / 10000);
  const int64_t cap = o.max_points > 0 ? kMaxCandidatesPerPoint * o.max_points
                                       : std::numeric_limits<int64_t>::max();
  std::vector<Candidate> cand;
  std::vector<int64_t> order;  // each candidate's index among all confident pixels
  int64_t seen = 0, confident = 0, stride = 1;
  for (int f = 0; f < s; ++f) {
    const FrameMaps& m = maps.Get(f);
    ForEachContentConfidence(geometry[f], h, w, Conf(m), [&](int u, int v, int64_t i, float c) {
      if (seen++ % sample_step == 0) st.confidence_sample.push_back(c);
      if (c < cutoff) return;
      Eigen::Vector3d xyz;
      if (!use_points) {
        const float d = m.depth[i];
        if (!(d > 0) || !std::isfinite(d)) return;
        xyz = Unproject(f, u, v, d);
      } else {
        const float* p = m.world_points.data() + i * 3;
        xyz = Eigen::Vector3d(p[0], p[1], p[2]);
      }
      if (!xyz.allFinite()) return;
      const int64_t index = confident++;
      if (index % stride != 0) return;
      cand.push_back({f, u, v, c, xyz});
      order.push_back(index);
      if (static_cast<int64_t>(cand.size()) > cap) {  // thin evenly: every other kept one
        stride *= 2;
        size_t k = 0;
        for (size_t j = 0; j < cand.size(); ++j)
          if (order[j] % stride == 0) {
            cand[k] = cand[j];
            order[k++] = order[j];
          }
        cand.resize(k);
        order.resize(k);
      }
    });
  }
  st.after_confidence = confident;
  return cand;
}

// Points with their single observation; error = reprojection error through the COLMAP camera.
void ModelBuilder::AddPoints(const std::vector<Candidate>& cand) {
  colmap::point3D_t next_id = 1;
  for (const Candidate& p : cand) {
    colmap::Image& img = rec.images.at(p.frame + 1);
    const colmap::Camera& cam = rec.cameras.at(img.camera_id);
    const Eigen::Vector2d kp = NetworkPixelToOriginal(geometry[p.frame], p.u, p.v);
    colmap::Point3D pt;
    pt.xyz = p.xyz;
    Eigen::Vector2d projected;
    pt.error = refine::ProjectPoint(cam, img.cam_from_world, p.xyz, &projected)
                   ? (projected - kp).norm()
                   : -1;
    pt.color << 128, 128, 128;  // until ColourPoints
    colmap::Point2D obs;
    obs.xy = kp;
    obs.point3D_id = next_id;
    pt.track.push_back({img.image_id, static_cast<uint32_t>(img.points2D.size())});
    img.points2D.push_back(obs);
    rec.points3D[next_id++] = std::move(pt);
  }
  st.points = static_cast<int64_t>(rec.points3D.size());
  st.observations = st.points;
}

// Extra observations where the point is visible in related frames (depth-consistent).
void ModelBuilder::AddTrackObservations(double cutoff) {
  if (!(o.max_track_views > 0 && s > 0 && maps.Get(0).depth.numel() &&
        !pred.track_candidates.empty()))
    return;
  GTH_CHECK_EQ(static_cast<int>(pred.track_candidates.size()), s);
  for (auto& [id, pt] : rec.points3D) {
    const int f = static_cast<int>(pt.track[0].image_id) - 1;
    int added = 0;
    for (int j : pred.track_candidates[f]) {
      if (added >= o.max_track_views) break;
      if (j == f) continue;
      double u, v, depth;
      if (!ProjectToNetwork(j, pt.xyz, &u, &v, &depth)) continue;
      const int ui = static_cast<int>(std::lround(u)), vi = static_cast<int>(std::lround(v));
      if (ui < 0 || vi < 0 || ui >= w || vi >= h || !geometry[j].Contains(u + 0.5, v + 0.5))
        continue;
      const FrameMaps& mj = maps.Get(j);
      const int64_t px = static_cast<int64_t>(vi) * w + ui;
      const float d = mj.depth[px];
      if (!(Conf(mj)[px] >= cutoff) || !(std::fabs(d - depth) <= o.track_depth_tolerance * d))
        continue;
      // The observation is where the point projects through image j's COLMAP camera.
      colmap::Image& img = rec.images.at(j + 1);
      colmap::Point2D obs;
      if (!refine::ProjectPoint(CameraOf(j), img.cam_from_world, pt.xyz, &obs.xy)) continue;
      obs.point3D_id = id;
      pt.track.push_back({img.image_id, static_cast<uint32_t>(img.points2D.size())});
      img.points2D.push_back(obs);
      ++added;
    }
    st.observations += added;
  }
}

}  // namespace

colmap::Reconstruction BuildReconstruction(const BuildModelOptions& o,
                                           const FramePredictions& pred,
                                           const std::vector<image::ImageGeometry>& geometry,
                                           const std::vector<std::string>& names,
                                           BuildModelStats* stats,
                                           const std::vector<KnownIntrinsics>& known) {
  o.Check();
  const int s = static_cast<int>(pred.cameras.size());
  GTH_CHECK(static_cast<int>(geometry.size()) == s && static_cast<int>(names.size()) == s);
  BuildModelStats local;
  BuildModelStats& st = stats ? *stats : local;
  st = BuildModelStats();

  GTH_CHECK(known.empty() || static_cast<int>(known.size()) == s);
  ModelBuilder b(o, pred, geometry, st);
  b.AddCamerasAndImages(names, known);
  // Candidate pixels: on image content, finite, confident enough. The maps are read frame by
  // frame: the confidences' statistics, then the candidates.
  int64_t n = 0;
  b.ForAllConfidences([&](float) { ++n; });
  st.candidate_pixels = n;
  const double cutoff = b.ConfidenceCutoff(n);
  st.confidence_cutoff = cutoff;
  std::vector<Candidate> cand = SubsampleCandidates(o, b.CollectCandidates(n, cutoff));
  b.AddPoints(cand);
  b.AddTrackObservations(cutoff);
  return std::move(b.rec);
}

void ColourPoints(colmap::Reconstruction* rec,
                  const std::function<image::RgbImage(int frame)>& load_original) {
  std::map<colmap::image_t, std::vector<colmap::Point3D*>> by_image;
  for (auto& [id, pt] : rec->points3D)
    if (!pt.track.empty()) by_image[pt.track[0].image_id].push_back(&pt);
  for (const auto& [image_id, points] : by_image) {
    const colmap::Image& img = rec->images.at(image_id);
    const image::RgbImage im = load_original(static_cast<int>(image_id) - 1);
    GTH_CHECK(!im.empty());
    for (colmap::Point3D* pt : points) {
      const Eigen::Vector2d& kp = img.points2D.at(pt->track[0].point2D_idx).xy;
      const int x = std::clamp(static_cast<int>(kp.x()), 0, im.width - 1);
      const int y = std::clamp(static_cast<int>(kp.y()), 0, im.height - 1);
      const uint8_t* rgb = im.Pixel(x, y);
      pt->color << rgb[0], rgb[1], rgb[2];
    }
  }
}

colmap::Reconstruction DropShortTracks(const colmap::Reconstruction& rec, int min_track_length) {
  colmap::Reconstruction out;
  out.cameras = rec.cameras;
  for (const auto& [id, img] : rec.images) {
    colmap::Image copy = img;
    copy.points2D.clear();
    out.images[id] = copy;
  }
  for (const auto& [id, pt] : rec.points3D) {
    if (static_cast<int>(pt.track.size()) < min_track_length) continue;
    colmap::Point3D p = pt;
    for (colmap::TrackElement& el : p.track) {
      colmap::Image& img = out.images.at(el.image_id);
      colmap::Point2D obs = rec.images.at(el.image_id).points2D.at(el.point2D_idx);
      el.point2D_idx = static_cast<uint32_t>(img.points2D.size());
      img.points2D.push_back(obs);
    }
    out.points3D[id] = std::move(p);
  }
  return out;
}

void WriteSparseModel(const std::string& dir, const colmap::Reconstruction& model, bool text) {
  const std::filesystem::path sparse = std::filesystem::path(dir) / "sparse" / "0";
  std::filesystem::create_directories(sparse);
  colmap::WriteReconstruction(sparse.string(), model,
                              text ? colmap::Format::kText : colmap::Format::kBinary);
}

void WriteTrackDatabase(const std::string& dir, const colmap::Reconstruction& model) {
  colmap::DatabaseFromReconstructionOptions dbo;
  dbo.matches_from_tracks = true;
  colmap::WriteDatabase(dir + "/database.db", colmap::DatabaseFromReconstruction(model, dbo));
}

}  // namespace gth::sfm
