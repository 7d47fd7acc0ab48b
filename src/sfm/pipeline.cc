#include "sfm/pipeline.h"

#include <algorithm>
#include <array>
#include <filesystem>
#include <optional>

#include "colmap_plugin/reconstruction_io.h"
#include "core/check.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/memory.h"
#include "core/parallel.h"
#include "core/processes.h"
#include "core/timer.h"
#include "core/utf8.h"
#include "image/image.h"
#include "image/list.h"
#include "core/geometry.h"
#include "models/megaloc.h"
#include "nn/linear_bf16.h"
#include "refine/refine.h"
#include "sfm/checkpoint.h"
#include "sfm/descriptors.h"
#include "sfm/report.h"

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

namespace {

// Sizes in the log: GB, or MB below 0.1 GB (so a small anchor cache does not read "0.0 GB").
std::string Gb(int64_t bytes) {
  char buf[32];
  if (bytes < 100000000)
    std::snprintf(buf, sizeof(buf), "%.1f MB", bytes / 1e6);
  else
    std::snprintf(buf, sizeof(buf), "%.1f GB", bytes / 1e9);
  return buf;
}

}  // namespace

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

// Stage timings in order of execution.
class Stages {
 public:
  void Done(const std::string& name, const Timer& t) {
    json_[name] = t.Seconds();
    GTH_LOG(kInfo) << "[" << name << "] " << t.Seconds() << " s";
  }
  nlohmann::json json_ = nlohmann::json::object();
};

}  // namespace

namespace {

// The network's input: the geometry from the sizes alone, the frames preprocessed batch by batch
// on demand (each image decoded here once for the network, once later for the colours).
struct InputFrames {
  InputFrames(const std::vector<std::string>& paths, const std::vector<std::array<int, 2>>& sizes,
              image::VggtPreprocessOptions options)
      : paths_(paths), geometry(image::VggtGeometry(sizes, options, paths)), options_(std::move(options)) {
    options_.pad_to_width = geometry[0].tensor_width;
    options_.pad_to_height = geometry[0].tensor_height;
    source.frames = static_cast<int64_t>(paths.size());
    source.width = geometry[0].tensor_width;
    source.height = geometry[0].tensor_height;
    source.load = [this](const std::vector<int>& frames) {
      std::vector<std::string> batch;
      for (int f : frames) batch.push_back(paths_[f]);
      return image::PreprocessVggt(batch, options_).images;
    };
  }
  const std::vector<std::string> paths_;
  const std::vector<image::ImageGeometry> geometry;
  image::VggtPreprocessOptions options_;
  FrameSource source;
};

NetworkRunOptions ForwardOptions(const SfmOptions& o, const std::vector<image::ImageGeometry>& geometry) {
  NetworkRunOptions run;
  run.point_map = o.model.points == PointSource::kPointMap;
  run.spill_dir = o.spill_dir;
  run.geometry = geometry;
  run.stream = o.stream;
  run.stream_batch = o.batch;
  run.processes = &Processes::World();
  return run;
}

image::VggtPreprocessOptions NetworkPreprocessing(const SfmOptions& o) {
  image::VggtPreprocessOptions pre;
  pre.mode = o.mode;
  return pre;
}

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

// Rank 0's (or the only process's) run; `checkpoint` is set once the streamed pass's folder is
// held, so that the caller can say what a failure kept.
nlohmann::json RunSfmRoot(const SfmOptions& o, const Processes& ps, std::unique_ptr<FrameCheckpoint>& checkpoint) {
  Timer total;
  Stages stages;
  nlohmann::json report;
  std::vector<std::string> warnings;  // all go to report.json
  auto warn = [&](const std::string& message) {
    GTH_LOG(kWarning) << message;
    warnings.push_back(message);
  };

  // 0. Output folder (never over an input) and the image list.
  Timer t;
  StagedDirectory out(o.output_dir, o.overwrite,
                      {o.image_dir, o.weights, o.config, o.descriptor_weights, o.descriptor_config});
  std::vector<image::SkippedFile> skipped_files;
  std::vector<std::string> paths = image::ListImages(o.image_dir, &skipped_files);
  for (const image::SkippedFile& f : skipped_files) {
    const std::string line = EscapeInvalidUtf8(f.name) + ": not used (" + f.reason + ")";
    if (f.suspicious)
      GTH_LOG(kWarning) << o.image_dir << "/" << line;
    else
      GTH_LOG(kInfo) << o.image_dir << "/" << line;
  }
  {
    std::vector<std::string> kept;
    for (size_t i = 0; i < paths.size(); i += o.stride) kept.push_back(paths[i]);
    if (o.max_frames > 0 && static_cast<int>(kept.size()) > o.max_frames) kept.resize(o.max_frames);
    paths = kept;
  }
  std::vector<std::string> non_utf8;
  for (const std::string& p : paths) {
    const std::string name = fs::path(p).filename().string();
    GTH_USER_CHECK(!o.text || colmap::TextFormatAcceptsName(name))
        << p << ": COLMAP's text format cannot hold a name with whitespace (drop --text, or rename the file)";
    if (!IsValidUtf8(name)) non_utf8.push_back(EscapeInvalidUtf8(name));
  }
  if (!non_utf8.empty())
    warn(std::to_string(non_utf8.size()) + " file name(s) are not valid UTF-8 (first: " + non_utf8[0] +
                       "): kept byte for byte in sparse/0 and database.db, shown with U+FFFD in the reports");

  // 1. Decode every image once to validate it (format, corruption, a size VGGT can take) and
  // check what depends on the sizes, before the weights are loaded.
  image::VggtPreprocessOptions pre = NetworkPreprocessing(o);
  std::vector<std::string> good;
  std::vector<std::array<int, 2>> sizes;
  nlohmann::json inputs = nlohmann::json::array();
  int64_t largest_original = 0, decoder_warnings = 0;
  std::vector<std::string> rotated;
  {
    Progress progress("decode", static_cast<int64_t>(paths.size()));
    for (size_t i = 0; i < paths.size(); ++i) {
      try {
        const image::LoadedImage im = image::LoadImage(paths[i], pre.load);
        int rw = 0, rh = 0;
        image::VggtResizedSize(im.rgb.width, im.rgb.height, pre, paths[i], &rw, &rh);
        inputs.push_back({{"name", fs::path(paths[i]).filename().string()},
                          {"width", im.rgb.width},
                          {"height", im.rgb.height},
                          {"channels", im.source_channels},
                          {"bit_depth", im.source_bit_depth},
                          {"exif_orientation", im.exif_orientation}});
        if (im.exif_orientation != 1) rotated.push_back(fs::path(paths[i]).filename().string());
        // Already logged by the decoder, one line each; counted for the report.
        for (const std::string& n : im.warnings) warnings.push_back(paths[i] + ": " + n);
        decoder_warnings += static_cast<int64_t>(im.warnings.size());
        largest_original = std::max<int64_t>(largest_original, int64_t{im.rgb.width} * im.rgb.height);
        good.push_back(paths[i]);
        sizes.push_back({im.rgb.width, im.rgb.height});
      } catch (const Error& e) {
        if (!o.skip_bad_images) throw Error(std::string(e.what()) + " (pass --skip-bad-images to skip it)");
        GTH_LOG(kWarning) << "skipping " << e.what();
        warnings.push_back(std::string("skipped ") + e.what());
      }
      progress.Update(static_cast<int64_t>(i + 1));
    }
    progress.Finish();
  }
  GTH_USER_CHECK(!good.empty()) << o.image_dir << ": no readable image";
  if (o.model.shared_camera)
    for (const auto& in : inputs)
      GTH_USER_CHECK(in["width"] == inputs[0]["width"] && in["height"] == inputs[0]["height"])
          << "--shared-camera needs images of one size, but " << inputs[0]["name"].get<std::string>() << " is "
          << inputs[0]["width"] << "x" << inputs[0]["height"] << " and " << in["name"].get<std::string>() << " is "
          << in["width"] << "x" << in["height"];
  if (!rotated.empty())
    warn(std::to_string(rotated.size()) + " image(s) carry an EXIF orientation (first: " +
                       EscapeInvalidUtf8(rotated[0]) +
                       "); as COLMAP does, the stored pixels are used, not rotated: the cameras match "
                       "the pixels COLMAP reads");
  stages.Done("decode", t);

  pre.load.log_warnings = false;  // heard once, above
  GTH_USER_CHECK(ps.size() == 1 || good.size() >= 2)
      << o.image_dir << ": an MPI job needs at least two images (one is the anchor)";
  const fs::path checkpoint_dir = CheckpointDirFor(o.output_dir);
  {
    std::string description = PackRunDescription(checkpoint_dir.string(), good, sizes);
    ps.Broadcast(&description);
  }

  // 2. Weights (a wrong or truncated file stops here, before any compute).
  t.Restart();
  const std::unique_ptr<Network> net = LoadNetwork(o.network, o.weights, o.config, o.bf16);
  stages.Done("load_weights", t);

  // 3. The network's input geometry (frames are preprocessed as VGGT's loader does, batch by batch).
  const InputFrames frames(good, sizes, pre);
  const std::vector<image::ImageGeometry>& geometry = frames.geometry;
  const int s = static_cast<int>(frames.source.frames);
  const int h = static_cast<int>(frames.source.height), w = static_cast<int>(frames.source.width);
  for (const image::ImageGeometry& g : geometry)
    if (g.resized_width != geometry[0].resized_width || g.visible_height != geometry[0].visible_height) {
      GTH_LOG(kWarning) << "VGGT preprocessing: images have different shapes; padding all of them with white to "
                        << w << "x" << h;
      break;
    }
  std::vector<std::string> names;
  for (const auto& p : good) names.push_back(fs::path(p).filename().string());

  // 4. Memory (this process's share: a container's or job's cgroup limit counts) and disk.
  const int64_t available = AvailableMemoryBytes() + CurrentRssBytes();
  if (o.retain == SfmOptions::Retain::kDisk && !net->can_retain_on_disk())
    warn(std::string("--retain disk has no effect with ") + NetworkName(o.network) +
                       ": its heads read two decoder layers, held in memory");
  // A streamed pass keeps each batch's layers in memory: --retain concerns the layer-major pass.
  const bool streams = o.stream && net->EstimateStreamedPeakBytes(s, h, w, o.hunt, o.batch).has_value();
  bool on_disk = o.retain == SfmOptions::Retain::kDisk && net->can_retain_on_disk() && !streams;
  if (o.retain == SfmOptions::Retain::kDisk && streams && net->can_retain_on_disk())
    warn("--retain disk has no effect on a streamed pass (each batch's layers stay in memory); --layer-major uses it");
  int64_t estimate = EstimateSfmPeakBytes(o, *net, s, w, h, largest_original, on_disk);
  if (o.retain == SfmOptions::Retain::kAuto && net->can_retain_on_disk() && !streams && available > 0 &&
      estimate > o.memory_fraction * available) {
    on_disk = true;  // stream the heads' layers through a temporary file instead
    estimate = EstimateSfmPeakBytes(o, *net, s, w, h, largest_original, true);
  }
  GTH_LOG(kInfo) << s << " frames at " << w << "x" << h << ", estimated peak memory " << Gb(estimate) << " of "
                 << Gb(available) << " available" << (on_disk ? " (retained layers streamed through a temporary file)" : "");
  GTH_USER_CHECK(available <= 0 || estimate <= o.memory_fraction * available)
      << s << " frames need about " << Gb(estimate) << " but only " << Gb(available)
      << " is available: pass --max-frames " << std::max(1, static_cast<int>(s * o.memory_fraction * available / estimate))
      << " or --stride 2" << (o.hunt.enabled ? "" : ", or drop --dense (token selection needs far less memory)");
  if (on_disk) {
    const std::string spill = o.spill_dir.empty() ? fs::temp_directory_path().string() : o.spill_dir;
    CheckFreeDisk(spill, net->RetainedBytes(s, h, w), "the retained layers (--retain disk)");
  }

  // Streamed: finished frames are checkpointed beside the output (and read back after a kill).
  if (streams) checkpoint = std::make_unique<FrameCheckpoint>(checkpoint_dir, CheckpointManifest(o, good), o.resume, true);

  // 4. Frame descriptors: MegaLoc when its weights are given, else the network's own DINO tokens
  // (mean-pooled, computed inside the forward pass).
  hunt::GlobalAttentionPlanner planner(o.hunt, Eigen::MatrixXf(), net->global_layers(), net->block_config());
  Eigen::MatrixXf similarity;
  std::string descriptor_name = "dino_mean_pooled (the network's DINO patch tokens; no MegaLoc weights given)";
  const bool megaloc = o.descriptors == DescriptorKind::kMegaloc ||
                       (o.descriptors == DescriptorKind::kAuto && !o.descriptor_weights.empty());
  if (o.descriptors == DescriptorKind::kDino) descriptor_name = "dino_mean_pooled (the network's DINO patch tokens)";
  if (megaloc && o.hunt.enabled) {
    t.Restart();
    const models::MegalocModel ml = models::MegalocModel::Load(o.descriptor_weights, o.descriptor_config);
    image::MegalocPreprocessOptions megaloc_pre;
    megaloc_pre.load.log_warnings = false;
    similarity = CosineSimilarity(models::MegalocDescriptors(ml, image::PreprocessMegaloc(good, megaloc_pre)));
    planner.SetSimilarity(similarity);
    descriptor_name = "megaloc (" + o.descriptor_weights + ")";
    stages.Done("descriptors", t);
  }
  GTH_LOG(kInfo) << "frame descriptors: " << (o.hunt.enabled ? descriptor_name : "none (dense attention)");

  // 5. Forward pass; anchors are chosen before the first sparse layer.
  t.Restart();
  NetworkRunOptions run = ForwardOptions(o, geometry);
  run.retain = on_disk ? models::LayerStore::Backend::kDisk : models::LayerStore::Backend::kMemory;
  run.checkpoint = checkpoint.get();
  if (!megaloc) {
    run.on_dino_descriptors = [&](const Eigen::MatrixXf& descriptors) {
      similarity = CosineSimilarity(descriptors);
      planner.SetSimilarity(similarity);
    };
  }
  // Layers done (layer-major), or frames done of the frames to compute (streamed).
  Progress progress(NetworkName(o.network), net->global_layers());
  run.progress = [&](int step, int total) { progress.Update(step, total); };
  ResetPeakRss();
  NetworkRunStats run_stats;
  const size_t warnings_before = warnings.size();
  FramePredictions fp = net->Run(frames.source, &planner, run, &run_stats, &warnings);
  progress.Finish();
  const int64_t forward_peak = PeakRssBytes();
  for (const auto& [stage, sec] : run_stats.seconds) report["model_seconds"][stage] = sec;
  report["execution"] = {{"mode", run_stats.execution},
                         {"batch", run_stats.batch},
                         {"ranks", run_stats.ranks},
                         {"frames_resumed", run_stats.frames_resumed},
                         {"anchor_cache_bytes", run_stats.anchor_cache_bytes},
                         {"phase_seconds", run_stats.phase_seconds}};
  GTH_LOG(kInfo) << "forward pass: " << run_stats.execution
                 << (run_stats.execution == "streamed"
                         ? " (batches of " + std::to_string(run_stats.batch) + " frames, anchor cache " +
                               Gb(run_stats.anchor_cache_bytes) + ", " + std::to_string(run_stats.ranks) +
                               " process(es), " + std::to_string(run_stats.frames_resumed) + " frame(s) resumed)"
                         : std::string());
  for (size_t i = warnings_before; i < warnings.size(); ++i) GTH_LOG(kWarning) << warnings[i];
  stages.Done("forward", t);

  // 6. Predictions -> model in original pixels, colours from the originals.
  t.Restart();
  // Track candidates: each frame's most similar other frames.
  for (int f = 0; f < s; ++f) {
    std::vector<int> others;
    for (int j = 0; j < s; ++j)
      if (j != f) others.push_back(j);
    std::stable_sort(others.begin(), others.end(), [&](int a, int b) {
      return similarity.size() ? similarity(f, a) > similarity(f, b) : std::abs(a - f) < std::abs(b - f);
    });
    fp.track_candidates.push_back(others);
  }
  BuildModelStats build_stats;
  colmap::Reconstruction rec = BuildReconstruction(o.model, fp, geometry, names, &build_stats);
  ColourPoints(&rec, [&](int frame) { return image::LoadImage(good[frame], pre.load).rgb; });
  if (o.model.max_track_views > 0) {
    for (const auto& [id, img] : rec.images) {
      bool shared = false;
      for (const auto& p2 : img.points2D) shared = shared || rec.points3D.at(p2.point3D_id).track.size() > 1;
      if (!shared)
        warnings.push_back(img.name + ": shares no point with another image (its predicted depth agrees with no other "
                           "view); COLMAP's point_triangulator needs shared points in every image");
    }
  }
  stages.Done("build_model", t);
  const int min_track = o.model.max_track_views > 0 ? o.model.min_track_length : 1;
  colmap::Reconstruction model = min_track > 1 ? DropShortTracks(rec, min_track) : rec;

  // 6b. Refinement: bundle adjustment on SIFT tracks; the feed-forward model is kept in
  // feedforward/ and the dense points follow the cameras (similarity of the camera centres).
  if (o.refine) {
    t.Restart();
    colmap::Reconstruction refined = model;
    const refine::RefineReport rr = refine::RefineReconstruction(o.refine_options, o.image_dir, &refined);
    GTH_LOG(kInfo) << rr.Summary();
    report["refine"] = nlohmann::json::parse(rr.ToJson());
    std::vector<Eigen::Vector3d> before, after;
    for (const auto& [id, img] : model.images) {
      before.push_back(img.ProjectionCenter());
      after.push_back(refined.images.at(id).ProjectionCenter());
    }
    if (const std::optional<Sim3d> sim = EstimateSim3Umeyama(before, after))
      for (auto& [id, pt] : rec.points3D) pt.xyz = *sim * pt.xyz;
    else
      warnings.push_back("points.ply stays in the feed-forward frame (the camera centres do not fix a similarity)");
    colmap::WriteReconstruction((out.path() / "feedforward").string(), model,
                                o.text ? colmap::Format::kText : colmap::Format::kBinary);
    model = std::move(refined);
    stages.Done("refine", t);
  }

  // 7. Outputs.
  t.Restart();
  colmap::WritePly((out.path() / "points.ply").string(), rec);
  WriteSparseModel(out.path().string(), model, o.text);
  const size_t model_points = model.points3D.size();
  if (model_points == 0 && !rec.points3D.empty())
    warnings.push_back("no point was seen in " + std::to_string(min_track) +
                       " views: sparse/0 has cameras and poses only (points.ply has all " +
                       std::to_string(rec.points3D.size()) + " points; --min-track-length 1 keeps single-view points)");
  if (min_track < 2)
    warnings.push_back("single-view points are in sparse/0: COLMAP's bundle adjusters (point_triangulator, "
                       "bundle_adjuster) reject points seen by one image");

  std::vector<int> anchors;
  if (!planner.neighbors().empty() && hunt::IsShared(planner.neighbors())) anchors = planner.neighbors()[0];
  report["summary"] = std::to_string(rec.images.size()) + " images, " + std::to_string(model_points) +
                      " multi-view points in sparse/0 and " + std::to_string(rec.points3D.size()) +
                      " in points.ply, from " + o.image_dir;
  nlohmann::json skipped_json = nlohmann::json::array();
  for (const image::SkippedFile& f : skipped_files) skipped_json.push_back({{"name", f.name}, {"reason", f.reason}});
  report["inputs"] = {{"image_dir", o.image_dir}, {"images", inputs}, {"network_size", {w, h}},
                      {"skipped_files", skipped_json}};
  report["settings"] = {{"network", NetworkName(o.network)},
                        {"weights", o.weights},
                        {"config", o.config.empty() ? "(the published model's defaults)" : o.config},
                        {"mode", o.mode == image::VggtMode::kCrop ? "crop" : "pad"},
                        {"token_selection", o.hunt.ToJson()},
                        {"descriptors", o.hunt.enabled ? descriptor_name : "none (dense attention)"},
                        {"camera_model", o.model.camera_model == CameraModel::kPinhole ? "PINHOLE" : "SIMPLE_PINHOLE"},
                        {"shared_camera", o.model.shared_camera},
                        {"points", o.model.points == PointSource::kDepth ? "depth" : "pointmap"},
                        {"conf_threshold", o.model.conf_threshold},
                        {"conf_percentile", o.model.conf_percentile},
                        {"max_points", o.model.max_points},
                        {"subsample", o.model.subsample == Subsample::kVoxel ? "voxel" : "uniform"},
                        {"track_views", o.model.max_track_views},
                        {"min_track_length", min_track},
                        {"bf16", o.bf16},
                        {"threads", NumThreads()}};
  nlohmann::json anchor_json = {{"frames", anchors}};
  std::vector<std::string> anchor_names;
  for (int a : anchors) anchor_names.push_back(names[a]);
  anchor_json["names"] = anchor_names;
  if (!anchors.empty() && similarity.size()) {
    AnchorCoverage cov = ComputeCoverage(similarity, anchors);
    anchor_json["coverage_mean"] = cov.mean;
    anchor_json["coverage_min"] = cov.min;
    anchor_json["coverage_per_frame"] = cov.per_frame;
  }
  std::vector<std::string> kinds;
  for (const auto& d : planner.decisions()) kinds.push_back(hunt::LayerKindName(d.kind));
  anchor_json["layer_plan"] = kinds;
  report["anchors"] = anchor_json;
  std::vector<std::vector<float>> sim_rows;
  for (int i = 0; i < similarity.rows(); ++i) {
    std::vector<float> row(similarity.cols());
    for (int j = 0; j < similarity.cols(); ++j) row[j] = similarity(i, j);
    sim_rows.push_back(row);
  }
  report["similarity"] = sim_rows;
  report["counts"] = {{"images", rec.images.size()},
                      {"skipped_files", skipped_files.size()},
                      {"skipped_images", paths.size() - good.size()},
                      {"decoder_warnings", decoder_warnings},
                      {"cameras", rec.cameras.size()},
                      {"points3D", model_points},
                      {"points_ply", rec.points3D.size()},
                      {"observations", model.NumObservations()},
                      {"observations_ply", build_stats.observations},
                      {"candidate_pixels", build_stats.candidate_pixels},
                      {"after_confidence_filter", build_stats.after_confidence},
                      {"confidence_cutoff", build_stats.confidence_cutoff}};
  report["memory"] = {{"estimated_peak_bytes", estimate},
                      {"retained_layers", run_stats.execution == "streamed" ? "memory, one batch at a time"
                                          : on_disk                                ? "temporary file"
                                                                                   : "memory"},
                      {"available_bytes", available},
                      {"forward_peak_rss_bytes", forward_peak},
                      {"peak_rss_bytes", PeakRssBytes()}};
  report["warnings"] = warnings;
  stages.Done("write", t);
  report["timings"] = stages.json_;
  report["timings"]["total"] = total.Seconds();
  WriteTextFileAtomic((out.path() / "report.json").string(), report.dump(1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
  ReportData rd{report, similarity, anchors, names, build_stats.confidence_sample, build_stats.confidence_cutoff, &model};
  WriteTextFileAtomic((out.path() / "report.html").string(), RenderReportHtml(rd));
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
