// gth-eval: pose, point-cloud and video-depth metrics against ground truth
// (docs/evaluation.md). Argument parsing and messages only; the work is in gth_eval.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "../common/cli_parse.h"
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

constexpr const char* kProgram = "gth-eval";

constexpr const char* kPosesNotes =
    "Pose metrics (over the registered images, in GT units): ATE = RMSE of camera-centre errors\n"
    "after an Umeyama Sim(3) alignment of the centres; rotation error per image; RPE-trans and\n"
    "RPE-rot between consecutive frames, RMSE (the paper protocol's, as evo) and mean; relative\n"
    "rotation and translation-direction errors over all pairs with RRA/RTA@5/15/30 and\n"
    "AUC@30/15/5/3 (pairs with an unregistered image count as failures under \"all pairs\").";

constexpr const char* kExitStatus =
    "Exit status: 0 on success, 1 on an error about the files or data (message\n"
    "\"gth-eval: error: ...\"), 2 bad command line.";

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
  bool quiet = false;
};

// The command line's own variables, where they differ from Args: one --gt/--pred for poses and
// points, the --no-* flags, --dataset and --max-depth before they become optional.
struct Flags {
  std::string gt, pred, dataset;
  bool no_align = false, no_scale = false, no_normalize = false, no_icp = false;
  double max_depth = 0;
};

const std::vector<std::string> kDatasets = {"7scenes", "nrgbd", "tum", "tum-dynamics", "bonn"};

void AddDatasetSampling(CLI::App* cmd, Args* a) {
  cmd->add_option("--kf-every", a->dataset_options.kf_every,
                  "Keep every N-th dataset frame (default: the protocol's; 7scenes 2, nrgbd 5, "
                  "others 1)")
      ->check(gth::tools::kNonNegativeInteger);
  cmd->add_option("--max-frames", a->dataset_options.max_frames,
                  "Keep at most N dataset frames after sampling (default: all)")
      ->check(gth::tools::kNonNegativeInteger);
}

void AddCommon(CLI::App* cmd, Args* a) {
  cmd->add_option("--json", a->json, "Also write the results as JSON (atomically)");
  cmd->add_flag("--quiet", a->quiet, "No progress messages");
  cmd->footer(kExitStatus);
}

void AddPoses(CLI::App* cmd, Args* a, Flags* f) {
  cmd->add_option("--gt", f->gt,
                  "Ground truth: a COLMAP model folder (.bin or .txt), or a dataset sequence "
                  "folder with --dataset")
      ->required();
  cmd->add_option("--pred", f->pred,
                  "Prediction: a COLMAP model folder (images matched by name), or a TUM trajectory "
                  "file \"t tx ty tz qx qy qz qw\" (matched to the GT frames by order)")
      ->required();
  cmd->add_option("--dataset", f->dataset,
                  "The --gt layout: 7scenes, nrgbd, tum, tum-dynamics, bonn")
      ->check(CLI::IsMember(kDatasets));
  AddDatasetSampling(cmd, a);
  cmd->add_flag("--no-align", f->no_align,
                "No Sim(3) alignment (the prediction is already in the GT frame)");
  cmd->add_flag("--no-scale", f->no_scale, "SE(3) instead of Sim(3) alignment");
  cmd->add_option("--rpe-delta", a->rpe_delta, "RPE frame offset (default 1)")
      ->check(gth::tools::kPositiveInteger);
  AddCommon(cmd, a);
  cmd->footer(std::string(kPosesNotes) + "\n\n" + kExitStatus);
}

void AddPoints(CLI::App* cmd, Args* a, Flags* f) {
  cmd->add_option("--gt", f->gt,
                  "A PLY file or a COLMAP model folder (its points3D); with --dataset, a 7scenes "
                  "or nrgbd sequence folder (depth-view protocol)")
      ->required();
  cmd->add_option("--pred", f->pred,
                  "A PLY file or a COLMAP model folder; with --dataset, a safetensors file with "
                  "world_points [N,H,W,3] and world_from_cam (or cam_from_world) [N,4,4]")
      ->required();
  cmd->add_option("--dataset", f->dataset,
                  "7scenes or nrgbd: the depth-view protocol (GT depth back-projected, 224x224 "
                  "centre crop); --kf-every and --max-frames as for poses")
      ->check(CLI::IsMember(kDatasets));
  AddDatasetSampling(cmd, a);
  cmd->add_flag("--no-normalize", f->no_normalize,
                "Skip the median-z shift and median-norm scale of the prediction");
  cmd->add_flag("--no-icp", f->no_icp, "Skip the point-to-point ICP");
  cmd->add_option("--icp-threshold", a->icp_threshold,
                  "ICP correspondence distance in GT units (default 0.1)")
      ->check(gth::tools::kPositiveNumber);
  cmd->add_option("--icp-iterations", a->icp_iterations, "ICP iterations at most (default 30)")
      ->check(gth::tools::kPositiveInteger);
  cmd->add_option("--knn", a->knn, "Neighbours for the PCA normals (default 30)")
      ->check(gth::tools::IntegerCheck([](long long n) { return n >= 3; }, "at least 3", ">= 3"));
  cmd->add_option("--crop", a->crop,
                  "Centre crop in pixels for the depth-view protocol, 0 = none (default 224)")
      ->check(gth::tools::kNonNegativeInteger);
  AddCommon(cmd, a);
}

void AddDepth(CLI::App* cmd, Args* a, Flags* f) {
  cmd->add_option("--gt", a->gt,
                  "A dataset sequence folder (with --dataset) or a safetensors file with a 'depth' "
                  "tensor [N,H,W] in metres; repeat --gt/--pred for several sequences")
      ->required();
  cmd->add_option("--pred", a->pred,
                  "A safetensors file with a 'depth' tensor [N,H,W] (camera z, any scale), one map "
                  "per GT frame in order; resized to the GT with bicubic interpolation")
      ->required();
  cmd->add_option("--dataset", f->dataset, "7scenes, nrgbd, tum, tum-dynamics (no depth), bonn")
      ->check(CLI::IsMember(kDatasets));
  cmd->add_option("--align", a->align_mode,
                  "scale (one median ratio per sequence, the default), scale&shift (L1 by Adam, "
                  "1000 steps at lr 1e-4) or metric (none)")
      ->check(CLI::IsMember({"scale", "scale&shift", "metric"}));
  cmd->add_option("--max-depth", f->max_depth,
                  "GT depths >= D are invalid (default: 70 bonn, 10 7scenes/nrgbd, 80 other)")
      ->check(gth::tools::kPositiveNumber);
  cmd->add_flag("--no-max-depth", a->no_max_depth, "No depth cap");
  AddDatasetSampling(cmd, a);
  AddCommon(cmd, a);
  // Each --gt has its --pred: a count that differs is a command-line error.
  cmd->callback([a] {
    if (a->gt.size() != a->pred.size())
      throw CLI::ValidationError("--gt and --pred", "given " + std::to_string(a->gt.size()) +
                                                        " and " + std::to_string(a->pred.size()) +
                                                        " times");
  });
}

// Returns -1 when the command should run, otherwise the exit status.
int Parse(int argc, char** argv, Args* a) {
  CLI::App app{"gth-eval: pose, point-cloud and video-depth metrics against ground truth",
               kProgram};
  // --help documents every command's options, as one page.
  app.set_help_flag();
  app.set_help_all_flag("-h,--help", "Print this help message and exit");
  Flags f;
  CLI::App* poses =
      app.add_subcommand("poses", "Camera pose metrics of a prediction against ground truth");
  AddPoses(poses, a, &f);
  CLI::App* points = app.add_subcommand(
      "points", "Point-cloud metrics (Accuracy, Completeness, Normal Consistency)");
  AddPoints(points, a, &f);
  CLI::App* depth =
      app.add_subcommand("depth", "Video-depth metrics (AbsRel, SqRel, RMSE, LogRMSE, delta)");
  AddDepth(depth, a, &f);
  gth::tools::RequireOneSubcommand(app);
  // The poses notes too: the one-page help shows no sub-command's footer.
  app.footer(std::string(kPosesNotes) + "\n\n" + kExitStatus);
  if (const int rc = gth::tools::ParseCommandLine(app, argc, argv, kProgram); rc >= 0) return rc;
  a->command = app.get_subcommands().front()->get_name();
  if (a->command != "depth") {
    a->gt = {f.gt};
    a->pred = {f.pred};
  }
  if (!f.dataset.empty()) a->dataset = f.dataset;
  a->align = !f.no_align;
  a->scale = !f.no_scale;
  a->normalize = !f.no_normalize;
  a->icp = !f.no_icp;
  if (f.max_depth > 0) a->max_depth = f.max_depth;
  if (a->quiet) gth::SetLogLevel(gth::LogLevel::kWarning);
  return -1;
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
    Args a;
    if (const int rc = Parse(argc, argv, &a); rc >= 0) return rc;
    nlohmann::json j;
    if (a.command == "poses")
      j = RunPoses(a);
    else if (a.command == "points")
      j = RunPoints(a);
    else
      j = RunDepth(a);
    if (!a.json.empty()) {
      j["command"] = a.command;
      gth::WriteTextFileAtomic(
          a.json, j.dump(1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gth-eval: error: %s\n", e.what());
    return 1;
  }
}
