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

void SfmOptions::Check() const {
  GTH_USER_CHECK(!image_dir.empty()) << "no image folder given";
  GTH_USER_CHECK(!output_dir.empty()) << "no output folder given (-o)";
  GTH_USER_CHECK(!weights.empty()) << "no weights given (--weights)";
  GTH_USER_CHECK(max_frames >= 0) << "--max-frames must be >= 0, got " << max_frames;
  GTH_USER_CHECK(stride >= 1) << "--stride must be >= 1, got " << stride;
  GTH_USER_CHECK(batch >= 0) << "--batch must be >= 0 (0: all frames at once), got " << batch;
  GTH_USER_CHECK(memory_fraction > 0 && memory_fraction <= 1) << "memory fraction must be in (0, 1]";
  GTH_USER_CHECK(descriptors != DescriptorKind::kMegaloc || !descriptor_weights.empty())
      << "--descriptors megaloc needs --descriptor-weights <megaloc model.safetensors> (or the weights cache)";
  GTH_USER_CHECK(descriptors != DescriptorKind::kDino || descriptor_weights.empty())
      << "--descriptor-weights is for --descriptors megaloc, not dino";
  model.Check();
  if (refine) refine_options.Check();
  hunt.Check(network == NetworkKind::kPi3 ? 18 : 24);
  GTH_USER_CHECK(!bf16 || network == NetworkKind::kVggt) << "--bf16 is implemented for VGGT only";
  if (bf16) nn::RequireBf16Matmul("--bf16");
  if (Processes::World().size() > 1) {
    hunt::TokenGrid grid;
    grid.frames = 2;
    grid.patch_h = grid.patch_w = 2;
    GTH_USER_CHECK(stream && hunt::MakeStreamPlan(hunt, Eigen::MatrixXf::Ones(2, 2),
                                                  network == NetworkKind::kPi3 ? 18 : 24, grid)
                                 .has_value())
        << "an MPI job shares a streamed pass, whose plan has one anchor set for every frame: "
           "not --layer-major, --dense, include_self, per-layer or adaptive plans";
  }
}


int64_t EstimateSfmPeakBytes(const SfmOptions& o, const Network& net, int frames, int width, int height,
                             int64_t largest_original_pixels, bool retained_on_disk) {
  const int64_t p = 5 + static_cast<int64_t>(height / 14) * (width / 14);
  const int64_t anchors = o.hunt.enabled ? std::min<int64_t>(o.hunt.frames.top_k, frames) : frames;
  // Model building: the model (about 200 bytes a point of the budget), the candidate pixels (at
  // most kMaxCandidatesPerPoint per point of the budget, 48 bytes each with their order), 32
  // frames' maps cached for the tracks, the similarity and the track candidates (8 bytes a frame
  // pair). Colours: one original decoded at a time (RGB, OpenCV's decode and its orientation
  // copy, 3 bytes a pixel each).
  const int64_t budget = o.model.max_points > 0 ? o.model.max_points : int64_t{frames} * height * width;
  const int64_t candidates = std::min(kMaxCandidatesPerPoint * budget, int64_t{frames} * height * width);
  const int64_t model_bytes = std::max<int64_t>(budget, 100000) * 200 + candidates * 48 +
                              std::min(32, frames) * int64_t{6} * height * width * 4 + int64_t{8} * frames * frames;
  const int64_t original_bytes = 9 * largest_original_pixels;
  const std::optional<int64_t> streamed =
      o.stream ? net.EstimateStreamedPeakBytes(frames, height, width, o.hunt, o.batch) : std::nullopt;
  return (streamed ? *streamed : net.EstimatePeakBytes(frames, height, width, anchors * p, retained_on_disk)) +
         model_bytes + original_bytes;
}

void CheckFreeDisk(const std::string& dir, int64_t bytes, const std::string& what) {
  std::error_code ec;
  const fs::space_info space = fs::space(dir, ec);
  if (ec) return;  // unknown: the write itself will report a full disk
  // 5% and 100 MB spare for everything else written meanwhile.
  const int64_t need = bytes + bytes / 20 + (int64_t{100} << 20);
  GTH_USER_CHECK(static_cast<int64_t>(space.available) >= need)
      << dir << ": " << what << " need about " << Gb(need) << " of disk but only "
      << Gb(static_cast<int64_t>(space.available)) << " is free (set TMPDIR to a larger disk, or pass --max-frames)";
}

namespace {

// What the checkpointed frames depend on (sfm/checkpoint.h): not the threads or the batch size,
// which change the last bits at most.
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
          {"weights", {{"network", digest(o.weights)}, {"config", digest(o.config)},
                       {"descriptors", digest(o.descriptor_weights)}, {"descriptor_config", digest(o.descriptor_config)}}},
          {"options", {{"network", NetworkName(o.network)},
                       {"mode", o.mode == image::VggtMode::kCrop ? "crop" : "pad"},
                       {"token_selection", o.hunt.ToJson()},
                       {"descriptors", static_cast<int>(o.descriptors)},
                       {"bf16", o.bf16},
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
  const std::unique_ptr<Network> net = LoadNetwork(o.network, o.weights, o.config, o.bf16);
  const InputFrames frames(paths, sizes, NetworkPreprocessing(o));
  FrameCheckpoint checkpoint(checkpoint_dir, {}, true, /*owner=*/false);
  hunt::GlobalAttentionPlanner planner(o.hunt, Eigen::MatrixXf(), net->global_layers(), net->block_config());
  NetworkRunOptions run = ForwardOptions(o, frames.geometry);
  run.checkpoint = &checkpoint;
  NetworkRunStats stats;
  std::vector<std::string> warnings;
  net->Run(frames.source, &planner, run, &stats, &warnings);
}

// Rank 0's (or the only process's) run: the stages of stages.h in order. `checkpoint` is set once
// the streamed pass's folder is held, so that the caller can say what a failure kept.
nlohmann::json RunSfmRoot(const SfmOptions& o, const Processes& ps, std::unique_ptr<FrameCheckpoint>& checkpoint) {
  Timer total, t;
  Stages stages;
  RunLog log;
  // The output folder first (never over an input), then the images, checked before the weights.
  StagedDirectory out(o.output_dir, o.overwrite,
                      {o.image_dir, o.weights, o.config, o.descriptor_weights, o.descriptor_config});
  auto pixels = std::make_unique<PlacedPixels>(out.path() / ".network_input_pixels");
  const InputImages inputs = ReadInputs(o, pixels.get(), &log);
  stages.Done("decode", &t);
  GTH_USER_CHECK(ps.size() == 1 || inputs.paths.size() >= 2)
      << o.image_dir << ": an MPI job needs at least two images (one is the anchor)";
  const fs::path checkpoint_dir = CheckpointDirFor(o.output_dir);
  {
    std::string description = PackRunDescription(checkpoint_dir.string(), inputs.paths, inputs.sizes);
    ps.Broadcast(&description);
  }
  // A wrong or truncated weights file stops here, before any compute.
  const std::unique_ptr<Network> net = LoadNetwork(o.network, o.weights, o.config, o.bf16);
  stages.Done("load_weights", &t);
  const InputFrames frames(inputs.paths, inputs.sizes, NetworkPreprocessing(o), pixels.get());
  const MemoryPlan memory = PlanMemory(o, *net, frames.source, inputs.largest_original, &log);
  // Streamed: finished frames are checkpointed beside the output (and read back after a kill).
  if (memory.streams)
    checkpoint = std::make_unique<FrameCheckpoint>(checkpoint_dir, CheckpointManifest(o, inputs.paths), o.resume, true);
  t.Restart();
  Descriptors descriptors = ComputeDescriptors(o, inputs.paths);
  if (descriptors.similarity.size()) stages.Done("descriptors", &t);
  hunt::GlobalAttentionPlanner planner(o.hunt, Eigen::MatrixXf(), net->global_layers(), net->block_config());
  ForwardResult forward = RunForward(o, *net, frames, memory, checkpoint.get(), &planner, &descriptors, &log);
  stages.Done("forward", &t);
  ModelResult model = BuildModel(o, std::move(forward.predictions), frames.geometry, frames.paths, inputs.names,
                                 descriptors.similarity, &log);
  stages.Done("build_model", &t);
  pixels.reset();  // the network's input is done with
  nlohmann::json refine;
  if (o.refine) {
    refine = RefineModel(o, out.path(), &model, &log);
    stages.Done("refine", &t);
  }
  nlohmann::json timings = stages.json_;
  timings["total"] = total.Seconds();
  std::vector<int> anchors;
  if (!planner.neighbors().empty() && hunt::IsShared(planner.neighbors())) anchors = planner.neighbors()[0];
  std::vector<std::string> layer_plan;
  for (const auto& d : planner.decisions()) layer_plan.push_back(hunt::LayerKindName(d.kind));
  const RunSummary run{inputs,        {static_cast<int>(frames.source.width), static_cast<int>(frames.source.height)},
                       descriptors,   anchors,
                       layer_plan,    &memory,
                       &forward,      model,
                       refine,        timings,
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
    throw Error(std::string(e.what()) + " (" + std::to_string(kept) + " finished frame(s) kept in " +
                checkpoint->dir().string() + ": the same command resumes)");
  }
}

}  // namespace gth::sfm
