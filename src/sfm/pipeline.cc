#include "sfm/pipeline.h"

#include <algorithm>
#include <array>
#include <filesystem>

#include "core/check.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/processes.h"
#include "core/timer.h"
#include "nn/linear_bf16.h"
#include "sfm/checkpoint.h"
#include "sfm/stages.h"

namespace fs = std::filesystem;

namespace gth::sfm {

namespace {

// What the checkpointed frames depend on (sfm/checkpoint.h), from every part of the options: not
// the threads or the batch size, which change the last bits at most.
nlohmann::json CheckpointManifest(const SfmOptions& o, const std::vector<std::string>& paths) {
  uint64_t images = Fnv1a(nullptr, 0);
  for (const std::string& p : paths) {
    std::error_code ec;
    const std::string name = fs::path(p).filename().string();
    const int64_t size = static_cast<int64_t>(fs::file_size(p, ec));
    const int64_t mtime = fs::last_write_time(p, ec).time_since_epoch().count();
    images = Fnv1a(name.data(), name.size() + 1, images);
    images = Fnv1a(&size, sizeof(size), images);
    images = Fnv1a(&mtime, sizeof(mtime), images);
  }
  auto digest = [](const std::string& path) { return path.empty() ? std::string() : FileDigest(path); };
  return {{"format", 1},
          {"weights", {{"network", digest(o.network.weights)}, {"config", digest(o.network.config)},
                       {"descriptors", digest(o.descriptors.weights)}, {"descriptor_config", digest(o.descriptors.config)}}},
          {"options", {{"network", NetworkName(o.network.kind)},
                       {"mode", o.network.mode == image::VggtMode::kCrop ? "crop" : "pad"},
                       {"token_selection", o.hunt.ToJson()},
                       {"descriptors", static_cast<int>(o.descriptors.kind)},
                       {"bf16", o.network.bf16},
                       {"point_map", o.model.points == PointSource::kPointMap}}},
          {"images", {{"count", paths.size()}, {"digest", std::to_string(images)}}}};
}

// What rank 0 sends the other ranks once the images passed its checks: the checkpoint folder and
// each image's path and size, NUL-separated (paths are bytes, not necessarily UTF-8).
std::string PackRunDescription(const std::string& checkpoint_dir, const std::vector<std::string>& paths,
                               const std::vector<std::array<int, 2>>& sizes) {
  std::string out = checkpoint_dir + '\0';
  for (size_t i = 0; i < paths.size(); ++i)
    out += paths[i] + '\0' + std::to_string(sizes[i][0]) + '\0' + std::to_string(sizes[i][1]) + '\0';
  return out;
}

std::string UnpackRunDescription(const std::string& text, std::vector<std::string>* paths,
                                 std::vector<std::array<int, 2>>* sizes) {
  std::vector<std::string> fields;
  for (size_t b = 0, e; b < text.size(); b = e + 1) {
    e = text.find('\0', b);
    fields.push_back(text.substr(b, e - b));
  }
  GTH_CHECK(!fields.empty() && fields.size() % 3 == 1) << "malformed run description from rank 0";
  for (size_t i = 1; i < fields.size(); i += 3) {
    paths->push_back(fields[i]);
    sizes->push_back({std::stoi(fields[i + 1]), std::stoi(fields[i + 2])});
  }
  return fields[0];
}

// The other ranks of an MPI job: their share of the frame pass (rank 0 does everything else and
// sends what they need: the images that passed its checks and the checkpoint folder).
void RunSfmRank(const SfmOptions& o, const Processes& ps) {
  std::string text;
  ps.Broadcast(&text);
  std::vector<std::string> paths;
  std::vector<std::array<int, 2>> sizes;
  const std::string checkpoint_dir = UnpackRunDescription(text, &paths, &sizes);
  const std::unique_ptr<Network> net = LoadNetwork(o.network.kind, o.network.weights, o.network.config, o.network.bf16);
  const InputFrames frames(paths, sizes, o.network.Preprocessing());
  FrameCheckpoint checkpoint(checkpoint_dir, {}, true, /*owner=*/false);
  hunt::GlobalAttentionPlanner planner(o.hunt, Eigen::MatrixXf(), net->global_layers(), net->block_config());
  NetworkRunOptions run = ForwardOptions(o.network, o.memory, o.model.points, frames.geometry);
  run.checkpoint = &checkpoint;
  NetworkRunStats stats;
  std::vector<Notice> warnings;
  net->Run(frames.source, &planner, run, &stats, &warnings);
}

// Rank 0's (or the only process's) run: the stages of stages.h in order. `checkpoint` is set once
// the streamed pass's folder is held, so that the caller can say what a failure kept.
nlohmann::json RunSfmRoot(const SfmOptions& o, const Processes& ps, std::unique_ptr<FrameCheckpoint>& checkpoint) {
  RunLog log;
  Stages stages(&log);
  const InputChecks checks = InputChecksFor(o);
  // The output folder first (never over an input), then the images, checked before the weights.
  StagedDirectory out(o.output.dir, o.output.overwrite,
                      {o.inputs.image_dir, o.network.weights, o.network.config, o.descriptors.weights,
                       o.descriptors.config});
  auto pixels = std::make_unique<PlacedPixels>(out.path() / ".network_input_pixels");
  const InputImages inputs = ReadInputs(o.inputs, checks, pixels.get(), &log);
  stages.Done("decode");
  const KnownCameras known = ReadKnownCameras(o.cameras, o.pose_priors, o.model, inputs);
  GTH_USER_CHECK(ps.size() == 1 || inputs.paths.size() >= 2)
      << o.inputs.image_dir << ": an MPI job needs at least two images (one is the anchor)";
  const fs::path checkpoint_dir = CheckpointDirFor(o.output.dir);
  {
    std::string description = PackRunDescription(checkpoint_dir.string(), inputs.paths, inputs.sizes);
    ps.Broadcast(&description);
  }
  // A wrong or truncated weights file stops here, before any compute.
  const std::unique_ptr<Network> net = LoadNetwork(o.network.kind, o.network.weights, o.network.config, o.network.bf16);
  stages.Done("load_weights");
  const InputFrames frames(inputs.paths, inputs.sizes, checks.network_input, pixels.get());
  const MemoryPlan memory = PlanMemory(o, *net, frames.source, inputs.largest_original, &log);
  // Streamed: finished frames are checkpointed beside the output (and read back after a kill).
  if (memory.streams)
    checkpoint = std::make_unique<FrameCheckpoint>(checkpoint_dir, CheckpointManifest(o, inputs.paths),
                                                   o.network.resume, true);
  stages.Restart();
  Descriptors descriptors = ComputeDescriptors(o.descriptors, o.hunt.enabled, *pixels);
  if (descriptors.similarity.size()) stages.Done("descriptors");
  hunt::GlobalAttentionPlanner planner(o.hunt, Eigen::MatrixXf(), net->global_layers(), net->block_config());
  ForwardResult forward = RunForward(ForwardOptions(o.network, o.memory, o.model.points, frames.geometry), *net,
                                     frames, memory, checkpoint.get(), &planner, &descriptors, &log);
  stages.Done("forward");
  ModelResult model = BuildModel(o.model, checks.Reread(), std::move(forward.predictions),
                                 frames.geometry, frames.paths, inputs.names, descriptors.similarity, known, &log);
  stages.Done("build_model");
  pixels.reset();  // the network's input is done with
  nlohmann::json refine;
  if (o.refine) {
    refine = RefineModel(o.refine_options, o.inputs.image_dir, o.output.text, out.path(), known, &model, &log);
    stages.Done("refine");
  } else {
    MoveToPosePriors(known.poses, &model);
  }
  std::vector<int> anchors;
  if (!planner.neighbors().empty() && hunt::IsShared(planner.neighbors())) anchors = planner.neighbors()[0];
  std::vector<std::string> layer_plan;
  for (const auto& d : planner.decisions()) layer_plan.push_back(hunt::LayerKindName(d.kind));
  const RunSummary run{inputs,        {static_cast<int>(frames.source.width), static_cast<int>(frames.source.height)},
                       descriptors,   anchors,
                       layer_plan,    &memory,
                       &forward,      model,
                       known,         refine,
                       &stages,
                       nullptr};
  const nlohmann::json report = WriteOutputs(o, out.path(), run, &log);
  out.Commit();
  if (checkpoint) checkpoint->Remove();
  return report;
}

}  // namespace

nlohmann::json RunSfm(const SfmOptions& o) {
  o.Check();
  const Processes& ps = Processes::World();
  if (!ps.is_root()) {
    RunSfmRank(o, ps);
    return nlohmann::json();
  }
  std::unique_ptr<FrameCheckpoint> checkpoint;
  try {
    return RunSfmRoot(o, ps, checkpoint);
  } catch (const Error& e) {
    if (!checkpoint) throw;
    const int kept = checkpoint->CountFrames();
    if (kept == 0) {
      checkpoint->Remove();
      throw;
    }
    throw Error(std::string(e.what()) + "; " + std::to_string(kept) +
                " finished frame(s) kept in " + checkpoint->dir().string() +
                ": the same command resumes them");
  }
}

}  // namespace gth::sfm
