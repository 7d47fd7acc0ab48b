#include "sfm/build_model.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "colmap_plugin/database.h"
#include "colmap_plugin/reconstruction_io.h"
#include "core/check.h"
#include "core/fs.h"
#include "test_util.h"

namespace gth::sfm {
namespace {

// Two frames, 518x392 network input of 640x480 originals, depth = 2 + u / 1000.
struct Scene {
  FramePredictions pred;
  std::vector<image::ImageGeometry> geom;
  std::vector<std::string> names{"a.png", "b.png"};
  Scene() {
    image::VggtBatch b = image::PreprocessVggt({image::RgbImage(640, 480, 10), image::RgbImage(640, 480, 20)}, {});
    geom = b.geometry;
    pred.width = 518;
    pred.height = 392;
    for (int f = 0; f < 2; ++f) {
      NetworkCamera c;
      c.cam_from_world.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.2 * f, Eigen::Vector3d::UnitY()));
      c.cam_from_world.translation = Eigen::Vector3d(-0.3 * f, 0, 0);
      c.fx = 450;
      c.fy = 455;
      c.cx = 259;
      c.cy = 196;
      pred.cameras.push_back(c);
    }
    pred.depth = Tensor({2, 392, 518});
    pred.depth_conf = Tensor({2, 392, 518});
    for (int f = 0; f < 2; ++f)
      for (int v = 0; v < 392; ++v)
        for (int u = 0; u < 518; ++u) {
          const int64_t i = (static_cast<int64_t>(f) * 392 + v) * 518 + u;
          pred.depth[i] = 2.0f + u / 1000.0f;
          pred.depth_conf[i] = 1.0f + (u + v) % 10;
        }
  }
};

TEST(BuildReconstruction, DepthPointsAreExactAndReprojectOntoTheirKeypoints) {
  Scene sc;
  BuildModelOptions o;
  o.conf_percentile = 0;
  o.max_points = 0;
  BuildModelStats st;
  colmap::Reconstruction rec = BuildReconstruction(o, sc.pred, sc.geom, sc.names, &st);
  ASSERT_EQ(rec.images.size(), 2u);
  ASSERT_EQ(rec.cameras.size(), 2u);
  EXPECT_EQ(st.points, 2 * 392 * 518);
  EXPECT_TRUE(colmap::ValidateReconstruction(rec).empty());
  // Point of pixel (u, v) = (100, 50) of frame 1: X = R^T (K^-1 [u v 1] d - t).
  const NetworkCamera& c = sc.pred.cameras[1];
  const double d = 2.0 + 100 / 1000.0;
  const Eigen::Vector3d xc((100 - c.cx) * d / c.fx, (50 - c.cy) * d / c.fy, d);
  const Eigen::Vector3d expect = c.cam_from_world.rotation.conjugate() * (xc - c.cam_from_world.translation);
  const colmap::Image& img = rec.images.at(2);
  const colmap::Point2D& obs = img.points2D[50 * 518 + 100];
  EXPECT_NEAR((rec.points3D.at(obs.point3D_id).xyz - expect).norm(), 0, 1e-6);
  // Keypoint = centre of network pixel (100, 50) in the original image.
  EXPECT_NEAR(obs.xy.x(), 100.5 * 640 / 518.0, 1e-9);
  EXPECT_NEAR(obs.xy.y(), 50.5 * 480 / 392.0, 1e-9);
  for (const auto& [id, p] : rec.points3D) EXPECT_LT(p.error, 1e-6) << id;
}

TEST(BuildReconstruction, ConfidenceFiltersAndBudget) {
  Scene sc;
  BuildModelOptions o;
  o.conf_threshold = 5.5;  // confidences 1..10 uniformly: keeps 6..10
  o.conf_percentile = 0;
  o.max_points = 0;
  BuildModelStats st;
  BuildReconstruction(o, sc.pred, sc.geom, sc.names, &st);
  EXPECT_NEAR(static_cast<double>(st.after_confidence) / st.candidate_pixels, 0.5, 0.01);
  o.conf_threshold = 0;
  // The 80th percentile of ten equally common values 1..10 is 8 (numpy's linear interpolation),
  // and pixels at the cut-off stay (conf >= cut-off, as VGGT's demos filter): 8, 9, 10 remain.
  o.conf_percentile = 80;
  BuildReconstruction(o, sc.pred, sc.geom, sc.names, &st);
  EXPECT_NEAR(st.confidence_cutoff, 8.0, 1e-6);
  EXPECT_NEAR(static_cast<double>(st.after_confidence) / st.candidate_pixels, 0.3, 0.01);
  for (Subsample sub : {Subsample::kVoxel, Subsample::kUniform}) {
    o.max_points = 5000;
    o.subsample = sub;
    colmap::Reconstruction rec = BuildReconstruction(o, sc.pred, sc.geom, sc.names, &st);
    EXPECT_LE(rec.points3D.size(), 5000u);
    EXPECT_GT(rec.points3D.size(), 4000u);
    EXPECT_TRUE(colmap::ValidateReconstruction(rec).empty());
  }
}

TEST(BuildReconstruction, CameraModelsAndSharedCamera) {
  Scene sc;
  BuildModelOptions o;
  o.max_points = 10;
  o.camera_model = colmap::CameraModelId::kSimplePinhole;
  o.shared_camera = true;
  colmap::Reconstruction rec = BuildReconstruction(o, sc.pred, sc.geom, sc.names, nullptr);
  ASSERT_EQ(rec.cameras.size(), 1u);
  const colmap::Camera& cam = rec.cameras.at(1);
  EXPECT_EQ(cam.model_id, colmap::CameraModelId::kSimplePinhole);
  EXPECT_NEAR(cam.params[0], (450 * 640 / 518.0 + 455 * 480 / 392.0) / 2, 1e-9);
  EXPECT_EQ(cam.width, 640u);
  for (const auto& [id, img] : rec.images) EXPECT_EQ(img.camera_id, 1u);
  // Different sizes cannot share a camera.
  sc.geom[1].original_width = 800;
  EXPECT_THROW(BuildReconstruction(o, sc.pred, sc.geom, sc.names, nullptr), Error);
}

// Where a camera-frame point falls through an OPENCV camera (fx, fy, cx, cy, k1, k2, p1, p2), as
// COLMAP's camera_models.h defines it.
Eigen::Vector2d ProjectOpenCv(const std::vector<double>& p, const Eigen::Vector3d& xc) {
  const double x = xc.x() / xc.z(), y = xc.y() / xc.z(), r2 = x * x + y * y;
  const double radial = 1 + p[4] * r2 + p[5] * r2 * r2;
  const double xd = x * radial + 2 * p[6] * x * y + p[7] * (r2 + 2 * x * x);
  const double yd = y * radial + p[6] * (r2 + 2 * y * y) + 2 * p[7] * x * y;
  return {p[0] * xd + p[2], p[1] * yd + p[3]};
}

// The network's focal length of the Scene's frames in original pixels (geometric mean).
double SceneNetworkFocal() { return std::sqrt(450 * 640 / 518.0 * 455 * 480 / 392.0); }

TEST(BuildReconstruction, GivenCamerasAreExportedExactlyAndTheirRaysCarryTheRescaledDepth) {
  Scene sc;
  BuildModelOptions o;
  o.conf_percentile = 0;
  o.max_points = 0;
  o.shared_camera = true;
  const std::vector<double> params{1520.4, 1525.9, 302.32, 246.87, -0.05, 0.01, 0.001, -0.002};
  std::vector<KnownIntrinsics> known(2);
  for (KnownIntrinsics& k : known) {
    colmap::Camera cam;
    cam.camera_id = 1;
    cam.model_id = colmap::CameraModelId::kOpenCV;
    cam.width = 640;
    cam.height = 480;
    cam.params = params;
    k = {cam, 0, true, "--camera-params"};
  }
  BuildModelStats st;
  const colmap::Reconstruction rec = BuildReconstruction(o, sc.pred, sc.geom, sc.names, &st, known);
  ASSERT_EQ(rec.cameras.size(), 1u);
  EXPECT_EQ(rec.cameras.at(1).model_id, colmap::CameraModelId::kOpenCV);
  EXPECT_EQ(rec.cameras.at(1).params, params);  // bit for bit
  EXPECT_TRUE(colmap::ValidateReconstruction(rec).empty());
  // Every observation is where its point projects through the given (distorted) camera.
  double worst = 0;
  for (const auto& [id, pt] : rec.points3D)
    for (const auto& el : pt.track) {
      const colmap::Image& img = rec.images.at(el.image_id);
      worst = std::max(worst, (ProjectOpenCv(params, img.cam_from_world * pt.xyz) - img.points2D[el.point2D_idx].xy).norm());
    }
  EXPECT_LT(worst, 1e-6);
  // The point of network pixel (100, 50) of frame 1 lies at the network's depth times the known
  // focal over the network's.
  const double scale = std::sqrt(1520.4 * 1525.9) / SceneNetworkFocal();
  const colmap::Image& img = rec.images.at(2);
  const colmap::Point2D& obs = img.points2D[50 * 518 + 100];
  const double d = 2.0f + 100 / 1000.0f;  // as the float map holds it
  EXPECT_NEAR((img.cam_from_world * rec.points3D.at(obs.point3D_id).xyz).z(), d * scale, 1e-9);
  ASSERT_EQ(st.focals.size(), 2u);
  EXPECT_NEAR(st.focals[1].first, std::sqrt(1520.4 * 1525.9), 1e-9);
  EXPECT_NEAR(st.focals[1].second, SceneNetworkFocal(), 1e-9);
}

TEST(BuildReconstruction, KnownFocalReplacesTheNetworksAndRescalesItsFrameOnly) {
  Scene sc;
  BuildModelOptions o;
  o.conf_percentile = 0;
  o.max_points = 0;
  std::vector<KnownIntrinsics> known(2);
  known[0] = {std::nullopt, 800, false, "EXIF"};  // frame 1 keeps the network's camera
  BuildModelStats st;
  const colmap::Reconstruction rec = BuildReconstruction(o, sc.pred, sc.geom, sc.names, &st, known);
  const colmap::Camera& cam = rec.cameras.at(1);
  EXPECT_EQ(cam.params[0], 800);
  EXPECT_EQ(cam.params[1], 800);
  EXPECT_NEAR(cam.params[2], 259.5 * 640 / 518.0, 1e-9);  // the network's principal point
  EXPECT_NEAR(rec.cameras.at(2).params[0], 450 * 640 / 518.0, 1e-9);
  const double d = 2.0f + 100 / 1000.0f;  // as the float map holds it
  for (int f = 0; f < 2; ++f) {
    const colmap::Image& img = rec.images.at(f + 1);
    const colmap::Point2D& obs = img.points2D[50 * 518 + 100];
    const Eigen::Vector3d xc = img.cam_from_world * rec.points3D.at(obs.point3D_id).xyz;
    EXPECT_NEAR(xc.z(), f == 0 ? d * 800 / SceneNetworkFocal() : d, 1e-9) << f;
  }
  for (const auto& [id, p] : rec.points3D) EXPECT_LT(p.error, 1e-6) << id;
  EXPECT_EQ(st.focals[1].first, 0);  // not known
}

TEST(BuildReconstruction, ColoursFromTheOriginalsAndNothingFromPadding) {
  image::VggtPreprocessOptions po;
  po.mode = image::VggtMode::kPad;
  image::RgbImage a(480, 640, 0);
  for (int y = 0; y < 640; ++y)
    for (int x = 0; x < 480; ++x) a.Pixel(x, y)[0] = static_cast<uint8_t>(x / 2);
  image::VggtBatch b = image::PreprocessVggt({a}, po);
  FramePredictions p;
  p.width = p.height = 518;
  p.cameras.push_back(NetworkCamera{{}, 400, 400, 259, 259});
  p.depth = Tensor::Full({1, 518, 518}, 3.0f);
  p.depth_conf = Tensor::Full({1, 518, 518}, 2.0f);
  BuildModelOptions o;
  o.conf_percentile = 0;
  o.max_points = 0;
  colmap::Reconstruction rec = BuildReconstruction(o, p, b.geometry, {"a.png"}, nullptr);
  ColourPoints(&rec, [&](int frame) {
    EXPECT_EQ(frame, 0);
    return a;
  });
  EXPECT_EQ(rec.points3D.size(), 518u * 392u);  // 63 white columns each side excluded
  for (const auto& pt : rec.images.at(1).points2D) {
    const colmap::Point3D& q = rec.points3D.at(pt.point3D_id);
    EXPECT_EQ(q.color[0], static_cast<uint8_t>(static_cast<int>(pt.xy.x()) / 2));
  }
}

// Three cameras looking at one plane z = 4 (world): every depth map is exactly consistent.
FramePredictions PlaneScene(std::vector<image::ImageGeometry>* geom) {
  image::VggtBatch b = image::PreprocessVggt(std::vector<image::RgbImage>(3, image::RgbImage(640, 480, 50)), {});
  *geom = b.geometry;
  FramePredictions p;
  p.width = 518;
  p.height = 392;
  p.depth = Tensor({3, 392, 518});
  p.depth_conf = Tensor::Full({3, 392, 518}, 2.0f);
  for (int f = 0; f < 3; ++f) {
    NetworkCamera c{{}, 450, 450, 259, 196};
    c.cam_from_world.translation = Eigen::Vector3d(-0.2 * f, 0, 0);  // centre at x = 0.2 f
    p.cameras.push_back(c);
    for (int64_t i = 0; i < 392 * 518; ++i) p.depth[f * 392 * 518 + i] = 4.0f;  // fronto-parallel
    std::vector<int> others;
    for (int j = 0; j < 3; ++j)
      if (j != f) others.push_back(j);
    p.track_candidates.push_back(others);
  }
  return p;
}

TEST(BuildReconstruction, MultiViewTracksWhereDepthAgrees) {
  std::vector<image::ImageGeometry> geom;
  FramePredictions p = PlaneScene(&geom);
  BuildModelOptions o;
  o.conf_percentile = 0;
  o.max_points = 3000;
  BuildModelStats st;
  colmap::Reconstruction rec = BuildReconstruction(o, p, geom, {"a.png", "b.png", "c.png"}, &st);
  EXPECT_TRUE(colmap::ValidateReconstruction(rec).empty());
  EXPECT_GT(st.observations, 2 * st.points);  // most points are seen by the other two cameras
  // Every observation is the projection of its point through that image's COLMAP camera.
  for (const auto& [id, pt] : rec.points3D)
    for (const auto& el : pt.track) {
      const colmap::Image& img = rec.images.at(el.image_id);
      const colmap::Camera& cam = rec.cameras.at(img.camera_id);
      const Eigen::Vector3d x = img.cam_from_world * pt.xyz;
      const Eigen::Vector2d proj(cam.params[0] * x.x() / x.z() + cam.params[2], cam.params[1] * x.y() / x.z() + cam.params[3]);
      EXPECT_LT((proj - img.points2D[el.point2D_idx].xy).norm(), 1e-6);
    }
  // Depth maps that disagree (frames see planes at 4, 8 and 16) give single-view points only.
  for (int64_t i = 392 * 518; i < p.depth.numel(); ++i) p.depth[i] = i < 2 * 392 * 518 ? 8.0f : 16.0f;
  BuildReconstruction(o, p, geom, {"a.png", "b.png", "c.png"}, &st);
  EXPECT_LT(st.observations, st.points * 1.05);
}

TEST(WriteModelFiles, ColmapTriangulatesFromOurDatabaseAndModel) {
  if (testing::RunCommand("colmap -h > /dev/null") != 0) GTEST_SKIP() << "colmap not on PATH";
  std::vector<image::ImageGeometry> geom;
  FramePredictions p = PlaneScene(&geom);
  BuildModelOptions o;
  o.conf_percentile = 0;
  o.max_points = 500;
  colmap::Reconstruction rec = BuildReconstruction(o, p, geom, {"a.png", "b.png", "c.png"}, nullptr);
  TempDirectory tmp;
  const colmap::Reconstruction multi_view = DropShortTracks(rec, 2);
  EXPECT_LT(multi_view.points3D.size(), rec.points3D.size());  // the single-view points are dropped
  EXPECT_GT(multi_view.points3D.size(), 200u);
  EXPECT_TRUE(colmap::ValidateReconstruction(multi_view).empty());
  WriteSparseModel(tmp.path().string(), multi_view, false);
  WriteTrackDatabase(tmp.path().string(), multi_view);
  const colmap::Database db = colmap::ReadDatabase((tmp.path() / "database.db").string());
  EXPECT_EQ(db.images.size(), 3u);
  const colmap::Reconstruction model = colmap::ReadReconstruction((tmp.path() / "sparse/0").string());
  for (const auto& [id, pt] : model.points3D) EXPECT_GE(pt.track.size(), 2u);
  EXPECT_EQ(db.keypoints.at(2).rows(), static_cast<int>(model.images.at(2).points2D.size()));
  EXPECT_FALSE(db.two_view_geometries.empty());
  std::filesystem::create_directories(tmp.path() / "tri");
  std::string log;
  ASSERT_EQ(testing::RunCommand("colmap point_triangulator --database_path " + (tmp.path() / "database.db").string() +
                                    " --image_path " + tmp.path().string() + " --input_path " +
                                    (tmp.path() / "sparse/0").string() + " --output_path " + (tmp.path() / "tri").string(),
                                &log),
            0)
      << log;
  colmap::Reconstruction tri = colmap::ReadReconstruction((tmp.path() / "tri").string());
  EXPECT_GT(tri.points3D.size(), 100u);
  // COLMAP's triangulation of our tracks lands on the plane z = 4.
  for (const auto& [id, pt] : tri.points3D) EXPECT_NEAR(pt.xyz.z(), 4.0, 1e-3);
}

// A streamed run's maps come one frame at a time (from its checkpoint): the same model, bit for
// bit, as with every map held, over more frames than the track cache keeps; the percentile
// cutoff is the exact interpolated order statistic (ties, NaN and padding included).
TEST(BuildReconstruction, FrameByFrameMapsGiveTheSameModel) {
  constexpr int kFrames = 40, kW = 70;
  image::VggtPreprocessOptions pre;
  pre.target_size = kW;
  pre.mode = image::VggtMode::kPad;  // padding rows are not content
  const image::VggtBatch b = image::PreprocessVggt(std::vector<image::RgbImage>(kFrames, image::RgbImage(80, 50, 9)), pre);
  const int h = static_cast<int>(b.images.dim(2)), w = static_cast<int>(b.images.dim(3));
  FramePredictions held;
  held.width = w;
  held.height = h;
  held.depth = Tensor({kFrames, h, w});
  held.depth_conf = Tensor({kFrames, h, w});
  uint64_t state = 7;
  auto next = [&] { return (state = state * 6364136223846793005ull + 1442695040888963407ull) >> 33; };
  for (int f = 0; f < kFrames; ++f) {
    NetworkCamera c{{}, 60, 60, w / 2.0, h / 2.0};
    c.cam_from_world.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.02 * f, Eigen::Vector3d::UnitY()));
    c.cam_from_world.translation = Eigen::Vector3d(-0.05 * f, 0, 0);
    held.cameras.push_back(c);
    std::vector<int> others;
    for (int j = 0; j < kFrames; ++j)
      if (j != f) others.push_back(j);
    std::stable_sort(others.begin(), others.end(), [&](int a, int bb) { return std::abs(a - f) < std::abs(bb - f); });
    held.track_candidates.push_back(others);
  }
  for (int64_t i = 0; i < held.depth.numel(); ++i) {
    held.depth[i] = 3.0f + (next() % 100) / 1000.0f;
    held.depth_conf[i] = next() % 50 == 0 ? NAN : 1.0f + (next() % 64) / 8.0f;  // many ties
  }
  FramePredictions streamed = held;
  streamed.depth = streamed.depth_conf = Tensor();
  int loads = 0;
  streamed.load_maps = [&](int f) {
    ++loads;
    FrameMaps m;
    m.depth = Tensor({h, w});
    m.depth_conf = Tensor({h, w});
    std::copy(held.depth.data() + int64_t{f} * h * w, held.depth.data() + int64_t{f + 1} * h * w, m.depth.data());
    std::copy(held.depth_conf.data() + int64_t{f} * h * w, held.depth_conf.data() + int64_t{f + 1} * h * w,
              m.depth_conf.data());
    return m;
  };
  std::vector<std::string> names;
  for (int f = 0; f < kFrames; ++f) names.push_back("f" + std::to_string(f) + ".png");
  for (int64_t max_points : {int64_t{0}, int64_t{2000}, int64_t{30}}) {  // 30: candidates thinned first
    BuildModelOptions o;
    o.conf_percentile = 37;
    o.max_points = max_points;
    o.track_depth_tolerance = 0.05;
    BuildModelStats sa, sb;
    const colmap::Reconstruction a = BuildReconstruction(o, held, b.geometry, names, &sa);
    const colmap::Reconstruction r = BuildReconstruction(o, streamed, b.geometry, names, &sb);
    // The cutoff against a plain sort of every content confidence.
    std::vector<float> all;
    for (int f = 0; f < kFrames; ++f)
      for (int v = 0; v < h; ++v)
        for (int u = 0; u < w; ++u) {
          const float c = held.depth_conf[(int64_t{f} * h + v) * w + u];
          if (b.geometry[f].Contains(u + 0.5, v + 0.5) && std::isfinite(c)) all.push_back(c);
        }
    std::sort(all.begin(), all.end());
    const double rank = 0.37 * (all.size() - 1);
    const size_t lo = static_cast<size_t>(rank);
    const double want = all[lo] + (rank - lo) * (all[lo + 1] - static_cast<double>(all[lo]));
    EXPECT_EQ(sa.confidence_cutoff, want);
    EXPECT_EQ(sb.confidence_cutoff, want);
    EXPECT_EQ(sa.candidate_pixels, static_cast<int64_t>(all.size()));
    EXPECT_EQ(sa.after_confidence, sb.after_confidence);
    EXPECT_EQ(sa.observations, sb.observations);
    EXPECT_EQ(sa.confidence_sample, sb.confidence_sample);
    ASSERT_EQ(a.points3D.size(), r.points3D.size());
    if (max_points > 0) {
      EXPECT_LE(static_cast<int64_t>(a.points3D.size()), max_points);
    }
    EXPECT_GT(sa.observations, sa.points) << "tracks exercised";
    for (const auto& [id, pt] : a.points3D) {
      const colmap::Point3D& q = r.points3D.at(id);
      EXPECT_EQ(pt.xyz, q.xyz);
      ASSERT_EQ(pt.track.size(), q.track.size());
      for (size_t k = 0; k < pt.track.size(); ++k) {
        EXPECT_EQ(pt.track[k].image_id, q.track[k].image_id);
        EXPECT_EQ(pt.track[k].point2D_idx, q.track[k].point2D_idx);
      }
    }
  }
  EXPECT_GT(loads, 3 * kFrames);  // several passes, and evictions from the 32-frame cache
}

}  // namespace
}  // namespace gth::sfm
