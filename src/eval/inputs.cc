#include "eval/inputs.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "colmap_plugin/reconstruction_io.h"
#include "core/check.h"
#include "core/safetensors.h"
#include "core/text_io.h"

namespace fs = std::filesystem;

namespace gth::eval {

std::vector<NamedPose> LoadReferencePoses(const std::string& path,
                                          const std::optional<DatasetKind>& dataset,
                                          const DatasetOptions& options) {
  if (dataset) {
    DatasetSequence seq = ReadDatasetSequence(*dataset, path, options);
    std::vector<NamedPose> poses = SequencePoses(seq);
    GTH_USER_CHECK(!poses.empty())
        << path << ": the " << DatasetKindName(*dataset) << " sequence has no ground-truth poses";
    return poses;
  }
  std::error_code ec;
  GTH_USER_CHECK(fs::is_directory(path, ec))
      << path << ": not a COLMAP model folder (pass --dataset for a dataset sequence)";
  return PosesFromReconstruction(colmap::ReadReconstruction(path));
}

std::vector<NamedPose> LoadPredictedPoses(const std::string& path,
                                          const std::vector<NamedPose>& reference) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return PosesFromReconstruction(colmap::ReadReconstruction(path));
  std::vector<StampedPose> traj = ReadTumTrajectory(path);
  GTH_USER_CHECK(traj.size() == reference.size())
      << path << ": " << traj.size() << " poses, but the reference has " << reference.size()
      << " frames (a TUM trajectory is matched by order)";
  std::vector<NamedPose> out;
  for (size_t i = 0; i < traj.size(); ++i) {
    NamedPose p;
    p.name = reference[i].name;
    p.world_from_cam = traj[i].world_from_cam;
    out.push_back(p);
  }
  return out;
}

std::vector<DepthMap> LoadDepthTensor(const std::string& path, const std::string& key) {
  SafetensorsFile file = SafetensorsFile::Open(path);
  GTH_USER_CHECK(file.Has(key)) << path << ": no tensor '" << key << "'";
  Tensor t = file.GetFloat(key);
  const Shape& s = t.shape();
  GTH_USER_CHECK((s.size() == 3) || (s.size() == 4 && s[3] == 1))
      << path << ": tensor '" << key << "' has shape " << ShapeToString(s)
      << ", expected [N, H, W] or [N, H, W, 1]";
  const int64_t n = s[0], h = s[1], w = s[2];
  std::vector<DepthMap> maps(n);
  for (int64_t i = 0; i < n; ++i) {
    maps[i].width = static_cast<int>(w);
    maps[i].height = static_cast<int>(h);
    maps[i].values.assign(t.data() + i * h * w, t.data() + (i + 1) * h * w);
  }
  return maps;
}

namespace {
std::vector<Eigen::Isometry3d> LoadPoseTensor(const SafetensorsFile& file,
                                              const std::string& path) {
  const bool w2c = !file.Has("world_from_cam");
  const std::string key = w2c ? "cam_from_world" : "world_from_cam";
  GTH_USER_CHECK(file.Has(key)) << path << ": no tensor 'world_from_cam' or 'cam_from_world'";
  Tensor t = file.GetFloat(key);
  const Shape& s = t.shape();
  GTH_USER_CHECK(s.size() == 3 && (s[1] == 3 || s[1] == 4) && s[2] == 4)
      << path << ": tensor '" << key << "' has shape " << ShapeToString(s)
      << ", expected [N, 4, 4] or [N, 3, 4]";
  std::vector<Eigen::Isometry3d> out;
  for (int64_t i = 0; i < s[0]; ++i) {
    Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
    const float* m = t.data() + i * s[1] * 4;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) p.linear()(r, c) = m[r * 4 + c];
      p.translation()(r) = m[r * 4 + 3];
    }
    out.push_back(w2c ? p.inverse() : p);
  }
  return out;
}
}  // namespace

std::vector<PointCloudView> LoadPointCloudViews(const DatasetSequence& seq,
                                                const std::string& prediction_path) {
  GTH_USER_CHECK(seq.fx > 0 && seq.fy > 0)
      << seq.name << ": the " << DatasetKindName(seq.kind)
      << " protocol has no intrinsics for the point-cloud evaluation";
  SafetensorsFile file = SafetensorsFile::Open(prediction_path);
  GTH_USER_CHECK(file.Has("world_points")) << prediction_path << ": no tensor 'world_points'";
  Tensor pts = file.GetFloat("world_points");
  const Shape& s = pts.shape();
  GTH_USER_CHECK(s.size() == 4 && s[3] == 3)
      << prediction_path << ": tensor 'world_points' has shape " << ShapeToString(s)
      << ", expected [N, H, W, 3]";
  GTH_USER_CHECK(static_cast<size_t>(s[0]) == seq.frames.size())
      << prediction_path << ": " << s[0] << " predicted frames for " << seq.frames.size()
      << " frames of " << seq.name;
  std::vector<Eigen::Isometry3d> poses = LoadPoseTensor(file, prediction_path);
  GTH_USER_CHECK(poses.size() == seq.frames.size())
      << prediction_path << ": " << poses.size() << " predicted poses for " << seq.frames.size()
      << " frames";
  std::vector<PointCloudView> views;
  const int64_t h = s[1], w = s[2];
  for (size_t i = 0; i < seq.frames.size(); ++i) {
    const DatasetFrame& f = seq.frames[i];
    GTH_USER_CHECK(f.world_from_cam) << f.image_path << ": no ground-truth pose";
    DepthMap d = ReadDatasetDepth(seq, f);
    PointCloudView v;
    v.gt_width = d.width;
    v.gt_height = d.height;
    v.gt_depth = std::move(d.values);
    v.fx = seq.fx;
    v.fy = seq.fy;
    v.cx = seq.cx;
    v.cy = seq.cy;
    v.gt_world_from_cam = *f.world_from_cam;
    v.pred_width = static_cast<int>(w);
    v.pred_height = static_cast<int>(h);
    v.pred_points.resize(static_cast<size_t>(h * w));
    const float* p = pts.data() + i * h * w * 3;
    for (int64_t k = 0; k < h * w; ++k)
      v.pred_points[k] = Eigen::Vector3d(p[3 * k], p[3 * k + 1], p[3 * k + 2]);
    v.pred_world_from_cam = poses[i];
    views.push_back(std::move(v));
  }
  return views;
}

namespace {
std::string Num(double v, const char* f = "%.6g") {
  if (!std::isfinite(v)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), f, v);
  return buf;
}

void Row(std::ostringstream& s, const std::string& name, const std::string& value) {
  char buf[256];
  std::snprintf(buf, sizeof(buf), "  %-42s %s\n", name.c_str(), value.c_str());
  s << buf;
}
}  // namespace

std::string FormatComparisonText(const ModelComparison& c) {
  std::ostringstream s;
  const TrajectoryMetrics& t = c.trajectory;
  const RelativePoseMetrics& p = c.pairs;
  Row(s, "registered",
      std::to_string(c.num_registered) + " / " + std::to_string(c.num_reference) +
          (c.unregistered.empty() ? "" : " (metrics over the registered images)"));
  if (!c.unregistered.empty()) {
    std::string names;
    for (size_t i = 0; i < c.unregistered.size(); ++i) names += (i ? ", " : "") + c.unregistered[i];
    Row(s, "unregistered", names);
  }
  if (!c.extra.empty()) Row(s, "not in the reference (ignored)", std::to_string(c.extra.size()));
  if (!t.valid) {
    Row(s, "trajectory metrics", "n/a: " + t.invalid_reason);
  } else {
    Row(s, "Sim(3) scale (reference / prediction)", Num(t.gt_from_pred.scale));
    Row(s, "ATE RMSE", Num(t.ate_rmse));
    Row(s, "position error mean / median / max",
        Num(t.ate_mean) + " / " + Num(t.ate_median) + " / " + Num(t.ate_max));
    Row(s, "rotation error mean / median / max (deg)",
        Num(t.rot_mean_deg, "%.4f") + " / " + Num(t.rot_median_deg, "%.4f") + " / " +
            Num(t.rot_max_deg, "%.4f"));
    Row(s, "RPE-trans RMSE / mean (" + std::to_string(t.rpe_pairs) + " pairs)",
        Num(t.rpe_trans_rmse) + " / " + Num(t.rpe_trans_mean));
    Row(s, "RPE-rot RMSE [paper protocol] (deg)", Num(t.rpe_rot_rmse_deg, "%.4f"));
    Row(s, "RPE-rot mean (deg)", Num(t.rpe_rot_mean_deg, "%.4f"));
  }
  Row(s, "pairs: registered / all",
      std::to_string(p.num_registered_pairs) + " / " + std::to_string(p.num_pairs));
  Row(s, "RRE mean / median (deg, registered pairs)",
      Num(p.rre_mean_deg, "%.4f") + " / " + Num(p.rre_median_deg, "%.4f"));
  Row(s, "RTE mean / median (deg, registered pairs)",
      Num(p.rte_mean_deg, "%.4f") + " / " + Num(p.rte_median_deg, "%.4f"));
  for (const auto& [th, v] : p.rra) {
    Row(s, "RRA@" + Num(th, "%g") + " / RTA@" + Num(th, "%g") + " (all pairs)",
        Num(v, "%.4f") + " / " + Num(p.rta.at(th), "%.4f"));
  }
  for (auto it = p.auc.rbegin(); it != p.auc.rend(); ++it) {
    Row(s, "AUC@" + std::to_string(it->first) + " registered / all pairs",
        Num(p.auc_registered.at(it->first), "%.4f") + " / " + Num(it->second, "%.4f"));
  }
  if (!c.focal_rel_errors.empty()) {
    Row(s, "focal length relative error (mean)",
        Num(100 * Mean(c.focal_rel_errors), "%+.3f") + " %");
  }
  return s.str();
}

std::string FormatPointCloudText(const PointCloudMetrics& m) {
  std::ostringstream s;
  Row(s, "points: predicted / GT", std::to_string(m.num_pred) + " / " + std::to_string(m.num_gt));
  Row(s, "Accuracy mean / median", Num(m.accuracy_mean) + " / " + Num(m.accuracy_median));
  Row(s, "Completeness mean / median",
      Num(m.completeness_mean) + " / " + Num(m.completeness_median));
  Row(s, "Normal consistency mean / median",
      Num(m.nc_mean, "%.4f") + " / " + Num(m.nc_median, "%.4f"));
  Row(s, "Chamfer (Acc + Comp) / 2", Num(m.chamfer));
  Row(s, "prediction scale factor", Num(m.normalization.pred_multiplier));
  if (m.icp_run) {
    Row(s, "ICP fitness / inlier RMSE / iterations",
        Num(m.icp.fitness, "%.4f") + " / " + Num(m.icp.inlier_rmse) + " / " +
            std::to_string(m.icp.iterations));
  }
  return s.str();
}

std::string FormatDepthText(const std::vector<std::string>& names,
                            const std::vector<DepthMetrics>& sequences,
                            const DepthMetrics& total) {
  std::ostringstream s;
  char buf[320];
  std::snprintf(buf, sizeof(buf), "  %-24s %10s %9s %9s %9s %9s %9s %8s %8s %8s\n", "sequence",
                "valid px", "scale", "AbsRel", "SqRel", "RMSE", "LogRMSE", "d<1.25", "d<1.25^2",
                "d<1.25^3");
  s << buf;
  auto line = [&](const std::string& name, const DepthMetrics& m, bool with_scale) {
    std::snprintf(buf, sizeof(buf), "  %-24s %10lld %9s %9s %9s %9s %9s %8s %8s %8s\n",
                  name.c_str(), static_cast<long long>(m.valid_pixels),
                  with_scale ? Num(m.scale, "%.4g").c_str() : "", Num(m.abs_rel, "%.4f").c_str(),
                  Num(m.sq_rel, "%.4f").c_str(), Num(m.rmse, "%.4f").c_str(),
                  Num(m.log_rmse, "%.4f").c_str(), Num(m.delta1, "%.4f").c_str(),
                  Num(m.delta2, "%.4f").c_str(), Num(m.delta3, "%.4f").c_str());
    s << buf;
  };
  for (size_t i = 0; i < sequences.size(); ++i) line(names[i], sequences[i], true);
  if (sequences.size() > 1) line("all (pixel-weighted)", total, false);
  return s.str();
}

}  // namespace gth::eval
