// The stages of one gth-sfm run, in the order RunSfm (pipeline.h) runs them: each a function of
// its part of the run's options (sfm/options.h, checked once) and of what the stages before it
// produced, returning a typed result. Messages meant for report.json collect in a RunLog.
//
//   ReadInputs -> ReadKnownCameras -> LoadNetwork -> InputFrames -> PlanMemory -> ComputeDescriptors -> RunForward
//   -> BuildModel -> RefineModel -> WriteOutputs
#pragma once

#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "colmap_plugin/reconstruction.h"
#include "core/log.h"
#include "core/memory.h"
#include "core/timer.h"
#include "hunt/plan.h"
#include "image/list.h"
#include "image/preprocess.h"
#include "sfm/build_model.h"
#include "sfm/checkpoint.h"
#include "sfm/networks.h"
#include "sfm/options.h"
#include "refine/refine.h"

namespace gth::sfm {

// The run's warnings, every one kept for the reports. On stderr a one-off warning is logged at
// once; one that can come per frame or file (a Notice) waits for the end of its stage (Flush) and
// is logged grouped by kind, so that a thousand frames with one problem are one line.
class RunLog {
 public:
  RunLog() = default;
  RunLog(const RunLog&) = delete;
  RunLog& operator=(const RunLog&) = delete;
  ~RunLog();  // flushes: a run that fails still shows what it was warned about
  void Warn(const std::string& text);
  void Warn(Notice notice);
  // Logs the notices since the last flush, one line per kind (core/log.h GroupLine).
  void Flush();
  const std::vector<Notice>& warnings() const { return warnings_; }
  // report.json's "warnings" (every text, in order) and "warning_groups" (per kind: the count
  // and the subjects).
  nlohmann::json TextsJson() const;
  nlohmann::json GroupsJson() const;

 private:
  std::vector<Notice> warnings_, pending_;
};

// Stage timings in order of execution, for the log and the report.
class Stages {
 public:
  explicit Stages(RunLog* log) : log_(log) {}
  // Flushes the stage's warnings, records and logs its seconds and peak resident memory, and
  // starts the next stage.
  void Done(const std::string& name);
  void Restart();  // the next stage starts now (what came since Done is nobody's)
  // {stage: seconds, ..., "total": since construction}.
  nlohmann::json SecondsJson() const;
  // {stage: peak resident bytes, ..., "total": the run's}.
  nlohmann::json PeaksJson() const;
  int64_t RunPeakBytes() const { return run_peak_.Peak(); }

 private:
  RunLog* log_;
  Timer total_, stage_;
  PeakRssWindow run_peak_, stage_peak_;
  nlohmann::json seconds_ = nlohmann::json::object(), peaks_ = nlohmann::json::object();
};
// Sizes in the log: GB, or MB below 0.1 GB (so a small anchor cache does not read "0.0 GB").
std::string Gb(int64_t bytes);

// The network's input pixels of every image (resized and cropped as VGGT's loader does, 8 bits),
// and MegaLoc's (its own resize) when it runs, made while ReadInputs checks the image and kept in a
// file (in the staging folder), so that the forward pass and the descriptors read them instead of
// decoding the image again: each image is decoded twice, for the network and for its colours.
class PlacedPixels {
 public:
  explicit PlacedPixels(std::filesystem::path file);  // created empty; removed by the destructor
  ~PlacedPixels();
  PlacedPixels(const PlacedPixels&) = delete;
  PlacedPixels& operator=(const PlacedPixels&) = delete;
  // A full disk is one line naming the file. `megaloc`: MegaLoc's input of the same image, or null.
  void Add(const image::PlacedImage& placed, const image::RgbImage* megaloc = nullptr);
  image::PlacedImage Get(int index) const;
  image::RgbImage GetMegaloc(int index) const;
  int size() const { return static_cast<int>(index_.size()); }

 private:
  struct Entry {
    int64_t offset = 0, megaloc_offset = -1;
    int megaloc_width = 0, megaloc_height = 0;
    image::ImageGeometry geometry;
  };
  int64_t Write(const std::vector<uint8_t>& bytes);
  void Read(int64_t offset, std::vector<uint8_t>* bytes) const;
  std::filesystem::path path_;
  int fd_ = -1;
  int64_t end_ = 0;
  std::vector<Entry> index_;
};

// 1. The images: listed (other entries logged and counted), --stride and --max-frames applied,
// every image decoded once to check it (format, corruption, a size the preprocessing takes) and
// what depends on the sizes, before any weights are read; with `pixels`, each image's network
// input is kept there.
struct InputImages {
  std::vector<std::string> paths;         // the images used, in order
  std::vector<std::array<int, 2>> sizes;  // their {width, height}
  std::vector<std::string> names;         // their file names (the model's image names)
  std::vector<image::ExifData> exif;      // their EXIF (focal length, GPS)
  nlohmann::json inputs = nlohmann::json::array();  // per image, for the report
  std::vector<image::SkippedFile> skipped_files;
  size_t listed = 0;  // after --stride and --max-frames, before bad images were skipped
  int64_t largest_original = 0;  // pixels
  int64_t decoder_warnings = 0;
};
InputImages ReadInputs(const InputOptions& o, const InputChecks& checks, PlacedPixels* pixels, RunLog* log);

// 2. What is known before the network runs (docs/cameras.md): the cameras (--camera-params,
// --cameras, the EXIF focal length) and the poses (--pose-priors), read and checked here, so that
// a bad model folder, an image it does not hold or a trajectory of the wrong length stops the
// run before any weights are read (gth::Error naming the file or the option).
struct KnownCameras {
  std::vector<KnownIntrinsics> intrinsics;  // per image; empty: none known
  refine::PosePriors poses;                 // empty: none
  std::string source;                       // of the intrinsics, for the log and the report
  // What the refinement is given: the cameras held (given ones, EXIF with --exif-focal fixed),
  // by their ids in `model`, and the poses.
  refine::KnownGeometry ForRefinement(const colmap::Reconstruction& model) const;
};
KnownCameras ReadKnownCameras(const CameraOptions& cameras, const refine::PosePriorOptions& priors,
                              const BuildModelOptions& model, const InputImages& inputs);

// The network's input: geometry from the sizes alone, frames assembled batch by batch on demand
// from `pixels`, or decoded and preprocessed (without: the other ranks of an MPI job).
struct InputFrames {
  InputFrames(const std::vector<std::string>& paths, const std::vector<std::array<int, 2>>& sizes,
              image::VggtPreprocessOptions options, const PlacedPixels* pixels = nullptr);
  InputFrames(const InputFrames&) = delete;
  const std::vector<std::string> paths;
  const std::vector<image::ImageGeometry> geometry;
  const image::VggtPreprocessOptions options;  // padded to the set's size
  FrameSource source;
};

// 4. Memory (this process's share: a container's or job's cgroup limit counts) and disk: how
// the pass runs, or a refusal saying what to change. It estimates the whole run (the network
// with its token selection, the model building), so it takes the whole of the options.
struct MemoryPlan {
  int64_t available = 0, estimate = 0;
  bool streams = false;  // frame-streamed (one shared anchor set)
  bool on_disk = false;  // layer-major with the retained layers in a temporary file
};
// Estimated peak memory (bytes) of the run: the network's estimate (with its token selection and
// batches), the model being built (its point budget), and the largest original image (decoded
// one at a time for the colours).
int64_t EstimateSfmPeakBytes(const SfmOptions& options, const Network& network, int frames, int width, int height,
                             int64_t largest_original_pixels, bool retained_on_disk);
// Throws gth::Error naming `dir` when its file system has less than `bytes` (plus a margin) free
// for `what`; an unknown free space passes.
void CheckFreeDisk(const std::string& dir, int64_t bytes, const std::string& what);
MemoryPlan PlanMemory(const SfmOptions& o, const Network& net, const FrameSource& frames, int64_t largest_original,
                      RunLog* log);

// 5. Frame descriptors -> similarity: MegaLoc when its weights are given; otherwise empty here
// (the network's DINO tokens, inside the forward pass).
struct Descriptors {
  Eigen::MatrixXf similarity;
  std::string name;  // for the report
  bool megaloc = false;
};
// `enabled`: token selection is on (dense attention needs no descriptors); `pixels` holds MegaLoc's
// input of every image when it runs (InputChecks::megaloc_input).
Descriptors ComputeDescriptors(const DescriptorOptions& o, bool enabled, const PlacedPixels& pixels);

// 6. The forward pass (streamed with checkpoints, or layer-major); sets the DINO similarity.
struct ForwardResult {
  FramePredictions predictions;
  NetworkRunStats stats;
  int64_t peak_rss = 0;
};
// The pass's options as every rank of a run uses them (the root adds its memory plan's).
NetworkRunOptions ForwardOptions(const NetworkOptions& o, const MemoryOptions& memory, PointSource points,
                                 const std::vector<image::ImageGeometry>& geometry);
ForwardResult RunForward(NetworkRunOptions run, const Network& net, const InputFrames& frames,
                         const MemoryPlan& memory, FrameCheckpoint* checkpoint, hunt::GlobalAttentionPlanner* planner,
                         Descriptors* descriptors, RunLog* log);

// 7. Predictions -> the model in original pixels (`geometry`: where each image sat in the
// network input), tracks (candidates: the most similar frames, or the nearest in order without a
// similarity), colours from the originals; the known cameras in place of the network's (one
// warning line where their focal lengths disagree beyond kFocalDisagreementBound).
struct ModelResult {
  colmap::Reconstruction all_points;  // every kept point (points.ply)
  colmap::Reconstruction model;       // sparse/0: points seen in min_track views
  BuildModelStats stats;
  int min_track = 1;
  bool database_written = false;  // the refinement wrote database.db (its SIFT matches)
};
// `colours`: how the originals are decoded again for the points' colours (InputChecks::Reread).
ModelResult BuildModel(const BuildModelOptions& o, const image::LoadOptions& colours, FramePredictions predictions,
                       const std::vector<image::ImageGeometry>& geometry, const std::vector<std::string>& paths,
                       const std::vector<std::string>& names, const Eigen::MatrixXf& similarity,
                       const KnownCameras& known, RunLog* log);

// 8. Refinement: bundle adjustment on SIFT tracks; the feed-forward model is written to
// <out>/feedforward, the refinement's database (refine/database.h) to <out>/database.db, and the
// dense points follow the cameras. With known poses the result is in their frame. Returns
// refine_report's JSON.
nlohmann::json RefineModel(const refine::RefineOptions& o, const std::string& image_dir, bool text,
                           const std::filesystem::path& out, const KnownCameras& known, ModelResult* model,
                           RunLog* log);
// Without the refinement: the model (and points.ply) moved into the known poses' frame by the
// similarity of the camera centres (refine::PriorFrameFromModel); nothing without them.
void MoveToPosePriors(const refine::PosePriors& poses, ModelResult* model);

// 9. sparse/0, points.ply, database.db, report.json and report.html into `out`; returns the report
// (which records the run's settings: the whole of the options).
struct RunSummary {
  const InputImages& inputs;
  std::array<int, 2> network_size;  // W, H of the network input
  const Descriptors& descriptors;
  std::vector<int> anchors;              // the shared anchor frames (empty: none)
  std::vector<std::string> layer_plan;   // per global layer (hunt::LayerKindName)
  const MemoryPlan* memory = nullptr;    // both null: no forward pass in this run (an import)
  const ForwardResult* forward = nullptr;
  const ModelResult& model;
  const KnownCameras& known;
  nlohmann::json refine;  // null without refinement
  Stages* stages;  // the run's clock: WriteOutputs times its own stages and reports them all
  nlohmann::json imported;  // gth-sfm import: what was read (null otherwise)
};
nlohmann::json WriteOutputs(const SfmOptions& o, const std::filesystem::path& out, const RunSummary& run, RunLog* log);

}  // namespace gth::sfm
