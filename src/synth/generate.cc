#include "synth/generate.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "colmap_plugin/reconstruction_io.h"
#include "core/check.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/npy.h"
#include "core/timer.h"
#include "synth/render.h"
#include "synth/scene.h"

namespace gth::synth {

namespace {

namespace fs = std::filesystem;

constexpr int kSheetColumns = 4, kSheetRows = 2, kSheetScale = 4;

std::string FrameStem(int i) {
  char name[32];
  std::snprintf(name, sizeof(name), "frame_%05d", i);
  return name;
}

colmap::Reconstruction MakeModel(const SynthOptions& options,
                                 const std::vector<colmap::Rigid3d>& poses) {
  colmap::Reconstruction rec;
  colmap::Camera& camera = rec.cameras[1];
  camera.camera_id = 1;
  camera.model_id = colmap::CameraModelId::kPinhole;
  camera.width = options.width;
  camera.height = options.height;
  camera.params = {options.Focal(), options.Focal(), options.width / 2.0, options.height / 2.0};
  for (size_t i = 0; i < poses.size(); ++i) {
    colmap::Image& image = rec.images[static_cast<colmap::image_t>(i + 1)];
    image.image_id = static_cast<colmap::image_t>(i + 1);
    image.camera_id = 1;
    image.name = FrameStem(static_cast<int>(i)) + ".png";
    image.cam_from_world = poses[i];
  }
  return rec;
}

// Where the sampled surface points are seen: a point is seen by a frame when it projects into
// the image and the ray through the centre of the pixel it falls in meets the point's own plane
// at the rendered depth (so nothing nearer hides it there).
class PointObserver {
 public:
  PointObserver(const TexturedScene& scene, std::vector<SurfacePoint> points)
      : scene_(scene), points_(std::move(points)), seen_(points_.size()) {}

  void Observe(colmap::image_t image_id,
               const colmap::Camera& camera,
               const colmap::Rigid3d& cam_from_world,
               const std::vector<float>& depth) {
    const double f = camera.params[0], cx = camera.params[2], cy = camera.params[3];
    const int w = static_cast<int>(camera.width), h = static_cast<int>(camera.height);
    for (size_t k = 0; k < points_.size(); ++k) {
      const Eigen::Vector3d x = cam_from_world * points_[k].point;
      if (x.z() <= 0) continue;
      const Eigen::Vector2d px(f * x.x() / x.z() + cx, f * x.y() / x.z() + cy);
      if (!(px.x() >= 0 && px.x() < w && px.y() >= 0 && px.y() < h)) continue;
      const int col = static_cast<int>(px.x()), row = static_cast<int>(px.y());
      const float d = depth[static_cast<size_t>(row) * w + col];
      if (d <= 0) continue;
      const TexturedRectangle& rect = scene_.rectangles[points_[k].rectangle];
      const Eigen::Vector3d normal = cam_from_world.rotation * rect.normal;
      const Eigen::Vector3d ray((col + 0.5 - cx) / f, (row + 0.5 - cy) / f, 1);
      const double along = normal.dot(ray);
      if (std::abs(along) < 1e-12) continue;
      const double plane_depth = normal.dot(cam_from_world * rect.origin) / along;
      if (std::abs(d - plane_depth) > 1e-4 * plane_depth) continue;
      seen_[k].push_back({image_id, px});
    }
  }

  // The points seen twice or more into `rec` (ids 1..), with their tracks and points2D.
  void AddTo(colmap::Reconstruction* rec) const {
    colmap::point3D_t next_id = 1;
    for (size_t k = 0; k < points_.size(); ++k) {
      if (seen_[k].size() < 2) continue;
      const SurfacePoint& p = points_[k];
      colmap::Point3D& point = rec->points3D[next_id];
      point.xyz = p.point;
      const std::array<uint8_t, 3> bgr = SurfaceColor(scene_.rectangles[p.rectangle], p.a, p.b);
      point.color << bgr[2], bgr[1], bgr[0];
      point.error = 0;
      for (const auto& [image_id, xy] : seen_[k]) {
        colmap::Image& image = rec->images.at(image_id);
        point.track.push_back({image_id, static_cast<uint32_t>(image.points2D.size())});
        image.points2D.push_back({xy, next_id});
      }
      ++next_id;
    }
  }

 private:
  const TexturedScene& scene_;
  std::vector<SurfacePoint> points_;
  std::vector<std::vector<std::pair<colmap::image_t, Eigen::Vector2d>>> seen_;
};

// Eight frames evenly spaced (the first and the last among them) at a quarter of their size.
class ContactSheet {
 public:
  ContactSheet(int num_frames, int width, int height)
      : num_frames_(num_frames),
        thumb_(width / kSheetScale, height / kSheetScale),
        sheet_(
            thumb_.height * kSheetRows, thumb_.width * kSheetColumns, CV_8UC3, cv::Scalar::all(0)) {
  }
  void Offer(int frame, const RenderedView& view) {
    constexpr int kCount = kSheetColumns * kSheetRows;
    for (int k = 0; k < kCount; ++k) {
      if (static_cast<int>(std::lround(k * (num_frames_ - 1.0) / (kCount - 1))) != frame) continue;
      const cv::Mat image(view.height, view.width, CV_8UC3, const_cast<uint8_t*>(view.bgr.data()));
      const cv::Rect cell((k % kSheetColumns) * thumb_.width, (k / kSheetColumns) * thumb_.height,
                          thumb_.width, thumb_.height);
      cv::Mat thumbnail = sheet_(cell);
      cv::resize(image, thumbnail, thumb_, 0, 0, cv::INTER_AREA);
    }
  }
  void Write(const std::string& path) const {
    // A small picture to look at and to put in documents: the smallest file.
    GTH_USER_CHECK(cv::imwrite(path, sheet_, {cv::IMWRITE_PNG_COMPRESSION, 9}))
        << path << ": cannot write the image";
  }

 private:
  int num_frames_;
  cv::Size thumb_;
  cv::Mat sheet_;
};

std::string SummaryJson(const SynthOptions& options,
                        const TexturedScene& scene,
                        const SynthSummary& summary) {
  nlohmann::json j;
  j["generator"] = "gth-synth";
  j["scene"] = {{"name", "courtyard"},
                {"seed", options.seed},
                {"rectangles", scene.rectangles.size()},
                {"half_size_m", Courtyard::kHalfSize},
                {"wall_height_m", Courtyard::kWallHeight}};
  j["trajectory"] = {{"name", TrajectoryName(options.trajectory)},
                     {"frames", summary.num_frames},
                     {"length_m", summary.path.length},
                     {"closure_m", summary.path.closure},
                     {"min_radius_m", summary.path.min_radius},
                     {"max_radius_m", summary.path.max_radius},
                     {"revisits", summary.path.revisits}};
  j["camera"] = {{"model", "PINHOLE"},        {"width", options.width}, {"height", options.height},
                 {"fx", options.Focal()},     {"fy", options.Focal()},  {"cx", options.width / 2.0},
                 {"cy", options.height / 2.0}};
  j["images"] = "images/frame_NNNNN.png";
  if (options.depth) {
    j["depth"] = {{"files", "depth/frame_NNNNN.npy"},
                  {"dtype", "float32"},
                  {"shape", {options.height, options.width}},
                  {"meaning", "camera z in metres of the surface at each pixel centre; 0: sky"}};
  }
  j["gt"] = {{"model", "gt/ (COLMAP text: cameras.txt, images.txt, points3D.txt)"},
             {"points3D", summary.num_points},
             {"observations", summary.num_observations}};
  return j.dump(2) + "\n";
}

}  // namespace

void SynthOptions::Check() const {
  GTH_USER_CHECK(!output_dir.empty()) << "-o: an output folder is required";
  GTH_USER_CHECK(num_frames >= kMinFrames && num_frames <= kMaxFrames)
      << "--frames: must be from " << kMinFrames << " to " << kMaxFrames << ", not " << num_frames;
  GTH_USER_CHECK(width >= kMinSize && width <= kMaxSize && height >= kMinSize && height <= kMaxSize)
      << "--width, --height: must be from " << kMinSize << " to " << kMaxSize << ", not " << width
      << "x" << height;
  GTH_USER_CHECK(std::isfinite(focal) && focal >= 0) << "--focal: must be positive";
  GTH_USER_CHECK(num_points >= 0) << "--points: must not be negative";
  if (initial) {
    GTH_USER_CHECK(std::isfinite(initial->rotation_deg) && initial->rotation_deg >= 0 &&
                   std::isfinite(initial->center_percent) && initial->center_percent >= 0 &&
                   std::isfinite(initial->focal_percent) && initial->focal_percent > -100)
        << "--initial: rotation and centre errors must not be negative, the focal error above -100%";
  }
}

SynthSummary GenerateSequence(const SynthOptions& options) {
  options.Check();
  StagedDirectory out(options.output_dir, options.overwrite);
  SynthSummary summary;
  summary.num_frames = options.num_frames;

  Timer timer;
  const TexturedScene scene = MakeCourtyardScene(options.seed);
  summary.scene_seconds = timer.Seconds();
  const std::vector<colmap::Rigid3d> poses =
      CourtyardTrajectory(options.trajectory, options.num_frames, options.seed);
  summary.path = SummarizePath(poses);
  colmap::Reconstruction rec = MakeModel(options, poses);
  const colmap::Camera& camera = rec.cameras.at(1);

  const fs::path images_dir = out.path() / "images", depth_dir = out.path() / "depth",
                 gt_dir = out.path() / "gt";
  for (const fs::path& dir : {images_dir, gt_dir}) fs::create_directories(dir);
  if (options.depth) fs::create_directories(depth_dir);
  PointObserver observer(scene, SampleSurface(scene, options.num_points, options.seed));
  ContactSheet sheet(options.num_frames, options.width, options.height);
  Progress progress("gth-synth: render", options.num_frames);
  for (int i = 0; i < options.num_frames; ++i) {
    const colmap::Image& image = rec.images.at(static_cast<colmap::image_t>(i + 1));
    timer.Restart();
    const RenderedView view = Render(scene, camera, image.cam_from_world, true);
    observer.Observe(image.image_id, camera, image.cam_from_world, view.depth);
    summary.render_seconds += timer.Seconds();
    timer.Restart();
    WritePng(view, (images_dir / image.name).string());
    if (options.depth) {
      WriteNpyFloat32((depth_dir / (FrameStem(i) + ".npy")).string(), view.depth.data(),
                      {view.height, view.width});
    }
    sheet.Offer(i, view);
    summary.write_seconds += timer.Seconds();
    progress.Update(i + 1);
  }
  progress.Finish();

  observer.AddTo(&rec);
  summary.num_points = static_cast<int>(rec.points3D.size());
  summary.num_observations = rec.NumObservations();
  colmap::WriteReconstruction(gt_dir.string(), rec, colmap::Format::kText);
  if (options.initial) {
    const fs::path initial_dir = out.path() / "initial";
    fs::create_directories(initial_dir);
    colmap::WriteReconstruction(initial_dir.string(),
                                MakeInitialModel(rec, options.Focal(), *options.initial, options.seed),
                                colmap::Format::kText);
  }
  sheet.Write((out.path() / "contact_sheet.png").string());
  WriteTextFileAtomic((out.path() / "synth.json").string(), SummaryJson(options, scene, summary));
  out.Commit();
  return summary;
}

}  // namespace gth::synth
