// gth-eval: pose, point-cloud and video-depth metrics against ground truth
// (gotohunt_method.md section 6). Argument parsing and messages only; the work is in gth_eval.
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "core/check.h"
#include "core/fs.h"
#include "core/log.h"
#include "eval/datasets.h"
#include "eval/depth_metrics.h"
#include "eval/inputs.h"
#include "eval/model_eval.h"
#include "eval/point_cloud_metrics.h"
#include "eval/point_io.h"
#include "eval/report_json.h"

namespace {

constexpr const char* kUsage = R"(usage: gth-eval <command> [options]

Commands:
  poses   camera pose metrics of a prediction against ground truth
  points  point-cloud metrics (Accuracy, Completeness, Normal Consistency)
  depth   video-depth metrics (AbsRel, SqRel, RMSE, LogRMSE, delta)

gth-eval poses --gt <ref> --pred <pred> [options]
  --gt PATH            ground truth: a COLMAP model folder (.bin or .txt), or a dataset sequence
                       folder with --dataset
  --pred PATH          prediction: a COLMAP model folder (images matched by name), or a TUM
                       trajectory file "t tx ty tz qx qy qz qw" (matched to the GT frames by order)
  --dataset KIND       the --gt layout: 7scenes, nrgbd, tum, tum-dynamics, bonn
  --kf-every N         keep every N-th dataset frame (default: the protocol's; 7scenes 2, nrgbd 5,
                       others 1)
  --max-frames N       keep at most N dataset frames after sampling (default: all)
  --no-align           no Sim(3) alignment (the prediction is already in the GT frame)
  --no-scale           SE(3) instead of Sim(3) alignment
  --rpe-delta N        RPE frame offset (default 1)
  Metrics (over the registered images, in GT units): ATE = RMSE of camera-centre errors after an
  Umeyama Sim(3) alignment of the centres; rotation error per image; RPE-trans and RPE-rot between
  consecutive frames, RMSE (the paper protocol's, as evo) and mean; relative rotation and
  translation-direction errors over all pairs with RRA/RTA@5/15/30 and AUC@30/15/5/3 (pairs with
  an unregistered image count as failures under "all pairs").

gth-eval points --gt <ref> --pred <pred> [options]
  --gt PATH            a PLY file or a COLMAP model folder (its points3D); with --dataset, a
                       7scenes or nrgbd sequence folder (depth-view protocol)
  --pred PATH          a PLY file or a COLMAP model folder; with --dataset, a safetensors file with
                       world_points [N,H,W,3] and world_from_cam (or cam_from_world) [N,4,4]
  --dataset KIND       7scenes or nrgbd: the depth-view protocol (GT depth back-projected, 224x224
                       centre crop); --kf-every and --max-frames as for poses
  --no-normalize       skip the median-z shift and median-norm scale of the prediction
  --no-icp             skip the point-to-point ICP
  --icp-threshold D    ICP correspondence distance in GT units (default 0.1)
  --icp-iterations N   ICP iterations at most (default 30)
  --knn K              neighbours for the PCA normals (default 30)
  --crop N             centre crop in pixels for the depth-view protocol, 0 = none (default 224)

gth-eval depth --gt <ref> --pred <pred.safetensors> [--gt <ref> --pred <...>]... [options]
  --gt PATH            a dataset sequence folder (with --dataset) or a safetensors file with a
                       'depth' tensor [N,H,W] in metres; repeat --gt/--pred for several sequences
  --pred PATH          a safetensors file with a 'depth' tensor [N,H,W] (camera z, any scale),
                       one map per GT frame in order; resized to the GT with bicubic interpolation
  --dataset KIND       7scenes, nrgbd, tum, tum-dynamics (no depth), bonn
  --align MODE         scale (one median ratio per sequence, the default), scale&shift (L1 by
                       Adam, 1000 steps at lr 1e-4) or metric (none)
  --max-depth D        GT depths >= D are invalid (default: 70 bonn, 10 7scenes/nrgbd, 80 other)
  --no-max-depth       no depth cap
  --kf-every N, --max-frames N  dataset frame sampling as for poses

Common options:
  --json FILE          also write the results as JSON (atomically)
  --quiet              no progress messages
  -h, --help           this help

Exit status: 0 on success, 1 on any error (message "gth-eval: error: ...").
)";

struct Args {
  std::string command;
  std::vector<std::string> gt, pred;
  std::optional<std::string> dataset;
  gth::eval::DatasetOptions dataset_options;
  bool align = true, scale = true;
  int rpe_delta = 1;
  bool normalize = true, icp = true;
  double icp_threshold = 0.1;
  int icp_iterations = 30;
  int knn = 30;
  int crop = 224;
  std::string align_mode = "scale";
  std::optional<double> max_depth;
  bool no_max_depth = false;
  std::string json;
};

int ParseInt(const std::string& flag, const std::string& v) {
  try {
    size_t used = 0;
    int x = std::stoi(v, &used);
    if (used == v.size()) return x;
  } catch (const std::exception&) {
  }
  GTH_FAIL() << flag << ": expected an integer, got '" << v << "'";
}

double ParseDouble(const std::string& flag, const std::string& v) {
  try {
    size_t used = 0;
    double x = std::stod(v, &used);
    if (used == v.size()) return x;
  } catch (const std::exception&) {
  }
  GTH_FAIL() << flag << ": expected a number, got '" << v << "'";
}

Args Parse(int argc, char** argv) {
  Args a;
  std::vector<std::string> args(argv + 1, argv + argc);
  for (const std::string& s : args) {
    if (s == "-h" || s == "--help") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    }
  }
  GTH_USER_CHECK(!args.empty()) << "no command given (poses, points or depth; see --help)";
  a.command = args[0];
  GTH_USER_CHECK(a.command == "poses" || a.command == "points" || a.command == "depth")
      << "unknown command '" << a.command << "' (expected poses, points or depth)";
  for (size_t i = 1; i < args.size(); ++i) {
    const std::string& f = args[i];
    auto value = [&]() -> std::string {
      GTH_USER_CHECK(i + 1 < args.size()) << f << ": missing value";
      return args[++i];
    };
    if (f == "--gt")
      a.gt.push_back(value());
    else if (f == "--pred")
      a.pred.push_back(value());
    else if (f == "--dataset")
      a.dataset = value();
    else if (f == "--kf-every")
      a.dataset_options.kf_every = ParseInt(f, value());
    else if (f == "--max-frames")
      a.dataset_options.max_frames = ParseInt(f, value());
    else if (f == "--no-align")
      a.align = false;
    else if (f == "--no-scale")
      a.scale = false;
    else if (f == "--rpe-delta")
      a.rpe_delta = ParseInt(f, value());
    else if (f == "--no-normalize")
      a.normalize = false;
    else if (f == "--no-icp")
      a.icp = false;
    else if (f == "--icp-threshold")
      a.icp_threshold = ParseDouble(f, value());
    else if (f == "--icp-iterations")
      a.icp_iterations = ParseInt(f, value());
    else if (f == "--knn")
      a.knn = ParseInt(f, value());
    else if (f == "--crop")
      a.crop = ParseInt(f, value());
    else if (f == "--align")
      a.align_mode = value();
    else if (f == "--max-depth")
      a.max_depth = ParseDouble(f, value());
    else if (f == "--no-max-depth")
      a.no_max_depth = true;
    else if (f == "--json")
      a.json = value();
    else if (f == "--quiet")
      gth::SetLogLevel(gth::LogLevel::kWarning);
    else
      GTH_FAIL() << "unknown option '" << f << "' (see --help)";
  }
  GTH_USER_CHECK(!a.gt.empty()) << "--gt: not given";
  GTH_USER_CHECK(!a.pred.empty()) << "--pred: not given";
  GTH_USER_CHECK(a.gt.size() == a.pred.size())
      << "--gt and --pred: given " << a.gt.size() << " and " << a.pred.size() << " times";
  GTH_USER_CHECK(a.command == "depth" || a.gt.size() == 1)
      << "--gt/--pred: only the depth command takes several sequences";
  return a;
}

nlohmann::json RunPoses(const Args& a) {
  std::optional<gth::eval::DatasetKind> kind;
  if (a.dataset) kind = gth::eval::ParseDatasetKind(*a.dataset);
  auto ref = gth::eval::LoadReferencePoses(a.gt[0], kind, a.dataset_options);
  auto pred = gth::eval::LoadPredictedPoses(a.pred[0], ref);
  gth::eval::ModelComparisonOptions o;
  o.trajectory.align = a.align;
  o.trajectory.correct_scale = a.scale;
  o.trajectory.rpe_delta = a.rpe_delta;
  gth::eval::ModelComparison c = gth::eval::CompareTrajectories(ref, pred, o, a.gt[0], a.pred[0]);
  std::cout << "poses: " << a.pred[0] << " against " << a.gt[0] << "\n"
            << gth::eval::FormatComparisonText(c);
  nlohmann::json j = gth::eval::ToJson(c);
  j["pairs_detail"] = gth::eval::ToJson(c.pairs, /*with_pairs=*/true)["pairs"];
  return j;
}

nlohmann::json RunPoints(const Args& a) {
  gth::eval::PointCloudEvalOptions o;
  o.median_normalize = a.normalize;
  o.icp = a.icp;
  o.icp_options.max_correspondence_distance = a.icp_threshold;
  o.icp_options.max_iterations = a.icp_iterations;
  o.normal_knn = a.knn;
  o.crop_size = a.crop;
  gth::eval::PointCloudMetrics m;
  if (a.dataset) {
    gth::eval::DatasetKind kind = gth::eval::ParseDatasetKind(*a.dataset);
    gth::eval::DatasetSequence seq =
        gth::eval::ReadDatasetSequence(kind, a.gt[0], a.dataset_options);
    GTH_LOG(kInfo) << "points: " << seq.frames.size() << " frames of " << a.gt[0];
    m = gth::eval::EvaluateDepthViews(gth::eval::LoadPointCloudViews(seq, a.pred[0]), o);
  } else {
    m = gth::eval::EvaluatePointClouds(gth::eval::ReadPointCloud(a.pred[0]),
                                       gth::eval::ReadPointCloud(a.gt[0]), o);
  }
  std::cout << "points: " << a.pred[0] << " against " << a.gt[0] << "\n"
            << gth::eval::FormatPointCloudText(m);
  return gth::eval::ToJson(m);
}

nlohmann::json RunDepth(const Args& a) {
  gth::eval::DepthEvalOptions o;
  o.alignment = gth::eval::ParseDepthAlignment(a.align_mode);
  std::optional<gth::eval::DatasetKind> kind;
  if (a.dataset) kind = gth::eval::ParseDatasetKind(*a.dataset);
  std::vector<gth::eval::DepthMetrics> per;
  std::vector<std::string> names;
  nlohmann::json seqs = nlohmann::json::array();
  for (size_t s = 0; s < a.gt.size(); ++s) {
    std::vector<gth::eval::DepthMap> gt;
    if (kind) {
      gth::eval::DatasetSequence seq =
          gth::eval::ReadDatasetSequence(*kind, a.gt[s], a.dataset_options);
      o.max_depth = seq.eval_max_depth;
      for (const auto& f : seq.frames) gt.push_back(gth::eval::ReadDatasetDepth(seq, f));
    } else {
      o.max_depth = 80.0;
      gt = gth::eval::LoadDepthTensor(a.gt[s]);
    }
    if (a.max_depth) o.max_depth = a.max_depth;
    if (a.no_max_depth) o.max_depth.reset();
    std::vector<gth::eval::DepthMap> pred = gth::eval::LoadDepthTensor(a.pred[s]);
    GTH_USER_CHECK(pred.size() == gt.size())
        << a.pred[s] << ": " << pred.size() << " predicted depth maps for " << gt.size()
        << " GT frames of " << a.gt[s];
    per.push_back(gth::eval::EvaluateDepthSequence(gt, pred, o));
    names.push_back(a.gt[s]);
    nlohmann::json j = gth::eval::ToJson(per.back());
    j["gt"] = a.gt[s];
    j["pred"] = a.pred[s];
    j["max_depth"] = o.max_depth ? nlohmann::json(*o.max_depth) : nlohmann::json(nullptr);
    seqs.push_back(j);
  }
  gth::eval::DepthMetrics total = gth::eval::AggregateDepthMetrics(per);
  std::cout << "depth (alignment: " << gth::eval::DepthAlignmentName(o.alignment) << ")\n"
            << gth::eval::FormatDepthText(names, per, total);
  return {{"alignment", gth::eval::DepthAlignmentName(o.alignment)},
          {"sequences", seqs},
          {"all_pixel_weighted", gth::eval::ToJson(total)}};
}

}  // namespace

int main(int argc, char** argv) {
  try {
    Args a = Parse(argc, argv);
    nlohmann::json j;
    if (a.command == "poses")
      j = RunPoses(a);
    else if (a.command == "points")
      j = RunPoints(a);
    else
      j = RunDepth(a);
    if (!a.json.empty()) {
      j["command"] = a.command;
      gth::WriteTextFileAtomic(a.json, j.dump(1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gth-eval: error: %s\n", e.what());
    return 1;
  }
}
