#include "sfm/stages.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <map>
#include <optional>

#include "colmap_plugin/database.h"
#include "colmap_plugin/reconstruction_io.h"
#include "core/check.h"
#include "core/fs.h"
#include "core/geometry.h"
#include "core/log.h"
#include "core/memory.h"
#include "core/parallel.h"
#include "core/utf8.h"
#include "image/image.h"
#include "models/megaloc.h"
#include "refine/database.h"
#include "refine/refine.h"
#include "sfm/descriptors.h"
#include "sfm/report.h"

namespace fs = std::filesystem;

namespace gth::sfm {

RunLog::~RunLog() {
  try {
    Flush();
  } catch (...) {  // nothing may leave a destructor; the run's own error is what counts
  }
}

void RunLog::Warn(const std::string& text) {
  GTH_LOG(kWarning) << text;
  warnings_.push_back({text, "", text});
}

void RunLog::Warn(Notice notice) {
  warnings_.push_back(notice);
  pending_.push_back(std::move(notice));
}

void RunLog::Flush() {
  LogGrouped(LogLevel::kWarning, pending_, "report.json");
  pending_.clear();
}

nlohmann::json RunLog::TextsJson() const {
  nlohmann::json texts = nlohmann::json::array();
  for (const Notice& n : warnings_) texts.push_back(n.text);
  return texts;
}

nlohmann::json RunLog::GroupsJson() const {
  nlohmann::json groups = nlohmann::json::array();
  for (const std::vector<Notice>& group : GroupByKind(warnings_)) {
    if (group[0].subject.empty()) continue;  // one-off warnings
    nlohmann::json subjects = nlohmann::json::array();
    for (const Notice& n : group) subjects.push_back(n.subject);
    groups.push_back({{"kind", group[0].kind}, {"count", group.size()}, {"subjects", subjects}});
  }
  return groups;
}

void Stages::Done(const std::string& name) {
  log_->Flush();
  const double seconds = stage_.Seconds();
  const int64_t peak = stage_peak_.Peak();
  seconds_[name] = seconds;
  peaks_[name] = peak;
  GTH_LOG(kInfo) << "[" << name << "] " << seconds << " s, peak memory " << Gb(peak);
  Restart();
}

void Stages::Restart() {
  stage_.Restart();
  stage_peak_.Restart();
}

nlohmann::json Stages::SecondsJson() const {
  nlohmann::json j = seconds_;
  j["total"] = total_.Seconds();
  return j;
}

nlohmann::json Stages::PeaksJson() const {
  nlohmann::json j = peaks_;
  j["total"] = run_peak_.Peak();
  return j;
}

std::string Gb(int64_t bytes) {
  char buf[32];
  if (bytes < 100000000)
    std::snprintf(buf, sizeof(buf), "%.1f MB", bytes / 1e6);
  else
    std::snprintf(buf, sizeof(buf), "%.1f GB", bytes / 1e9);
  return buf;
}

PlacedPixels::PlacedPixels(fs::path file) : path_(std::move(file)) {
  fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  GTH_USER_CHECK(fd_ >= 0) << path_.string() << ": cannot create (" << std::strerror(errno) << ")";
}

PlacedPixels::~PlacedPixels() {
  if (fd_ >= 0) ::close(fd_);
  std::error_code ec;
  fs::remove(path_, ec);
}

int64_t PlacedPixels::Write(const std::vector<uint8_t>& bytes) {
  const char* p = reinterpret_cast<const char*>(bytes.data());
  size_t left = bytes.size();
  const int64_t start = end_;
  while (left > 0) {
    const ssize_t n = ::pwrite(fd_, p, left, end_);
    if (n < 0 && errno == EINTR) continue;
    GTH_USER_CHECK(n > 0) << path_.string() << ": cannot keep the network's input pixels ("
                          << DescribeWriteError(n < 0 ? errno : ENOSPC) << ")";
    p += n;
    end_ += n;
    left -= static_cast<size_t>(n);
  }
  return start;
}

void PlacedPixels::Read(int64_t at, std::vector<uint8_t>* bytes) const {
  char* p = reinterpret_cast<char*>(bytes->data());
  size_t left = bytes->size();
  while (left > 0) {
    const ssize_t n = ::pread(fd_, p, left, at);
    if (n < 0 && errno == EINTR) continue;
    GTH_USER_CHECK(n > 0) << path_.string() << ": read failed (" << std::strerror(n < 0 ? errno : EIO) << ")";
    p += n;
    at += n;
    left -= static_cast<size_t>(n);
  }
}

void PlacedPixels::Add(const image::PlacedImage& placed, const image::RgbImage* megaloc) {
  Entry e;
  e.geometry = placed.geometry;
  e.offset = Write(placed.pixels.data);
  if (megaloc) {
    e.megaloc_offset = Write(megaloc->data);
    e.megaloc_width = megaloc->width;
    e.megaloc_height = megaloc->height;
  }
  index_.push_back(e);
}

image::PlacedImage PlacedPixels::Get(int i) const {
  GTH_CHECK(i >= 0 && i < size()) << "placed pixels: no image " << i;
  image::PlacedImage out;
  out.geometry = index_[i].geometry;
  out.pixels = image::RgbImage(out.geometry.resized_width, out.geometry.visible_height);
  Read(index_[i].offset, &out.pixels.data);
  return out;
}

image::RgbImage PlacedPixels::GetMegaloc(int i) const {
  GTH_CHECK(i >= 0 && i < size() && index_[i].megaloc_offset >= 0) << "placed pixels: no MegaLoc input " << i;
  image::RgbImage out(index_[i].megaloc_width, index_[i].megaloc_height);
  Read(index_[i].megaloc_offset, &out.data);
  return out;
}

InputImages ReadInputs(const InputOptions& o, const InputChecks& checks, PlacedPixels* pixels, RunLog* log) {
  InputImages r;
  std::vector<std::string> paths =
      o.image_paths.empty() ? image::ListImages(o.image_dir, &r.skipped_files) : o.image_paths;
  // Grouped by reason (a folder of images and their sidecar files is one line); each in the report.
  std::vector<Notice> unused, suspicious;
  for (const image::SkippedFile& f : r.skipped_files) {
    const std::string name = EscapeInvalidUtf8(f.name);
    (f.suspicious ? suspicious : unused)
        .push_back({o.image_dir + ": entries not used (" + f.reason + ")", name,
                    o.image_dir + "/" + name + ": not used (" + f.reason + ")"});
  }
  LogGrouped(LogLevel::kInfo, unused, "report.json");
  LogGrouped(LogLevel::kWarning, suspicious, "report.json");
  {
    std::vector<std::string> kept;
    for (size_t i = 0; i < paths.size(); i += o.stride) kept.push_back(paths[i]);
    if (o.max_frames > 0 && static_cast<int>(kept.size()) > o.max_frames) kept.resize(o.max_frames);
    paths = kept;
  }
  r.listed = paths.size();
  std::vector<std::string> non_utf8;
  for (const std::string& p : paths) {
    const std::string name = fs::path(p).filename().string();
    GTH_USER_CHECK(!checks.text_names || colmap::TextFormatAcceptsName(name))
        << p << ": COLMAP's text format cannot hold a name with whitespace (drop --text, or rename the file)";
    if (!IsValidUtf8(name)) non_utf8.push_back(EscapeInvalidUtf8(name));
  }
  if (!non_utf8.empty())
    log->Warn(std::to_string(non_utf8.size()) + " file name(s) are not valid UTF-8 (first: " + non_utf8[0] +
              "): kept byte for byte in sparse/0 and database.db, shown with U+FFFD in the reports");

  // Every image decoded once to check it, and placed for the network (and MegaLoc).
  const image::VggtPreprocessOptions& pre = checks.network_input;
  image::LoadOptions load = pre.load;
  load.log_warnings = false;  // heard through the run's log, grouped
  image::MegalocPreprocessOptions megaloc;
  megaloc.load.log_warnings = false;
  std::vector<std::string> rotated;
  Progress progress("decode", static_cast<int64_t>(paths.size()));
  for (size_t i = 0; i < paths.size(); ++i) {
    try {
      const image::LoadedImage im = image::LoadImage(paths[i], load);
      int rw = 0, rh = 0;
      image::VggtResizedSize(im.rgb.width, im.rgb.height, pre, paths[i], &rw, &rh);
      if (pixels && checks.megaloc_input) {
        // MegaLoc reads the image as PIL's plain convert("RGB") does, dropping alpha: an image
        // with alpha is decoded once more that way.
        const bool alpha = im.source_channels == 2 || im.source_channels == 4;
        const image::RgbImage resized = image::ResizeMegaloc(
            alpha ? image::LoadImage(paths[i], megaloc.load).rgb : im.rgb, megaloc, paths[i]);
        pixels->Add(image::PlaceVggt(im.rgb, pre, paths[i]), &resized);
      } else if (pixels) {
        pixels->Add(image::PlaceVggt(im.rgb, pre, paths[i]));
      }
      const std::string name = fs::path(paths[i]).filename().string();
      r.inputs.push_back({{"name", name},
                          {"width", im.rgb.width},
                          {"height", im.rgb.height},
                          {"channels", im.source_channels},
                          {"bit_depth", im.source_bit_depth},
                          {"exif_orientation", im.exif.orientation}});
      if (im.exif.orientation != 1) rotated.push_back(name);
      for (const std::string& n : im.warnings)
        log->Warn({"images the decoder warned about (" + n + ")", name, paths[i] + ": " + n});
      r.decoder_warnings += static_cast<int64_t>(im.warnings.size());
      r.largest_original = std::max<int64_t>(r.largest_original, int64_t{im.rgb.width} * im.rgb.height);
      r.paths.push_back(paths[i]);
      r.names.push_back(name);
      r.exif.push_back(im.exif);
      r.sizes.push_back({im.rgb.width, im.rgb.height});
    } catch (const Error& e) {
      if (!o.skip_bad_images) throw Error(std::string(e.what()) + " (pass --skip-bad-images to skip it)");
      log->Warn({"unreadable images skipped (--skip-bad-images)", EscapeInvalidUtf8(fs::path(paths[i]).filename().string()),
                 std::string("skipped ") + e.what()});
    }
    progress.Update(static_cast<int64_t>(i + 1));
  }
  progress.Finish();
  GTH_USER_CHECK(!r.paths.empty()) << o.image_dir << ": no readable image";
  if (checks.one_size)
    for (size_t i = 0; i < r.sizes.size(); ++i)
      GTH_USER_CHECK(r.sizes[i] == r.sizes[0])
          << "--shared-camera needs images of one size, but " << r.names[0] << " is " << r.sizes[0][0] << "x"
          << r.sizes[0][1] << " and " << r.names[i] << " is " << r.sizes[i][0] << "x" << r.sizes[i][1];
  if (!rotated.empty())
    log->Warn(std::to_string(rotated.size()) + " image(s) carry an EXIF orientation (first: " +
              EscapeInvalidUtf8(rotated[0]) +
              "); as COLMAP does, the stored pixels are used, not rotated: the cameras match the pixels COLMAP reads");
  return r;
}

namespace {

// --camera-params: every image's camera (one, with --shared-camera); they must share a size, as
// the principal point is in its pixels.
std::vector<KnownIntrinsics> CamerasFromParams(const std::vector<double>& params, const BuildModelOptions& model,
                                               const InputImages& in) {
  std::vector<KnownIntrinsics> known(in.names.size());
  for (size_t i = 0; i < known.size(); ++i) {
    GTH_USER_CHECK(in.sizes[i] == in.sizes[0])
        << "--camera-params gives one camera for images of one size, but " << in.names[0] << " is "
        << in.sizes[0][0] << "x" << in.sizes[0][1] << " and " << in.names[i] << " is " << in.sizes[i][0] << "x"
        << in.sizes[i][1] << " (--cameras gives each image its own)";
    colmap::Camera cam;
    cam.camera_id = model.shared_camera ? 1 : static_cast<colmap::camera_t>(i + 1);
    cam.model_id = model.camera_model;
    cam.width = static_cast<uint64_t>(in.sizes[i][0]);
    cam.height = static_cast<uint64_t>(in.sizes[i][1]);
    cam.params = params;
    known[i] = {cam, 0, true, "--camera-params"};
  }
  return known;
}

// --cameras: each image's camera from a COLMAP model, found through the model's image of the same
// name; images of one camera there share it here.
std::vector<KnownIntrinsics> CamerasFromModel(const std::string& dir, const InputImages& in) {
  std::error_code ec;
  GTH_USER_CHECK(fs::is_directory(dir, ec))
      << "--cameras " << dir << ": not a folder (give a COLMAP model folder: cameras and images, .bin or .txt)";
  const colmap::Reconstruction model = colmap::ReadCamerasAndImages(dir);
  std::map<std::string, colmap::camera_t> by_name;
  for (const auto& [id, image] : model.images) by_name[image.name] = image.camera_id;
  std::vector<KnownIntrinsics> known(in.names.size());
  for (size_t i = 0; i < known.size(); ++i) {
    const std::string name = EscapeInvalidUtf8(in.names[i]);
    auto image = by_name.find(in.names[i]);
    GTH_USER_CHECK(image != by_name.end())
        << "--cameras " << dir << ": no image '" << name << "' in the model (its images name each image's camera)";
    auto cam = model.cameras.find(image->second);
    GTH_USER_CHECK(cam != model.cameras.end())
        << "--cameras " << dir << ": image '" << name << "' has camera " << image->second << ", not in the model";
    const std::string what = "--cameras " + dir + ": camera " + std::to_string(cam->first);
    CheckCameraParams(cam->second.params, cam->second.model_id, what);
    GTH_USER_CHECK(static_cast<int64_t>(cam->second.width) == in.sizes[i][0] &&
                   static_cast<int64_t>(cam->second.height) == in.sizes[i][1])
        << what << " is " << cam->second.width << "x" << cam->second.height << " but image '" << name << "' is "
        << in.sizes[i][0] << "x" << in.sizes[i][1];
    known[i] = {cam->second, 0, true, "--cameras " + dir};
  }
  return known;
}

// The EXIF focal length where an image has one (--exif-focal prior or fixed); empty when none has.
std::vector<KnownIntrinsics> FocalsFromExif(ExifFocalUse use, const InputImages& in, int* count) {
  std::vector<KnownIntrinsics> known(in.names.size());
  *count = 0;
  for (size_t i = 0; i < known.size() && use != ExifFocalUse::kOff; ++i)
    if (const auto focal = image::FocalFromExif(in.exif[i], in.sizes[i][0], in.sizes[i][1])) {
      known[i] = {std::nullopt, focal->pixels, use == ExifFocalUse::kFixed, "EXIF " + focal->from};
      ++*count;
    }
  if (*count == 0) known.clear();
  return known;
}

image::VggtPreprocessOptions PaddedToTheSet(image::VggtPreprocessOptions o, const image::ImageGeometry& g) {
  o.load.log_warnings = false;  // heard once, in ReadInputs
  o.pad_to_width = g.tensor_width;
  o.pad_to_height = g.tensor_height;
  return o;
}

}  // namespace

InputFrames::InputFrames(const std::vector<std::string>& p, const std::vector<std::array<int, 2>>& sizes,
                         image::VggtPreprocessOptions o, const PlacedPixels* pixels)
    : paths(p), geometry(image::VggtGeometry(sizes, o, p)), options(PaddedToTheSet(std::move(o), geometry[0])) {
  GTH_CHECK(!pixels || pixels->size() == static_cast<int>(paths.size()));
  source.frames = static_cast<int64_t>(paths.size());
  source.width = geometry[0].tensor_width;
  source.height = geometry[0].tensor_height;
  source.load = [this, pixels](const std::vector<int>& frames) {
    if (pixels) {
      std::vector<image::PlacedImage> placed;
      for (int f : frames) placed.push_back(pixels->Get(f));
      return image::AssembleVggt(std::move(placed), options).images;
    }
    std::vector<std::string> batch;
    for (int f : frames) batch.push_back(paths[f]);
    return image::PreprocessVggt(batch, options).images;
  };
  for (const image::ImageGeometry& g : geometry)
    if (g.resized_width != geometry[0].resized_width || g.visible_height != geometry[0].visible_height) {
      GTH_LOG(kWarning) << "VGGT preprocessing: images have different shapes; padding all of them with white to "
                        << source.width << "x" << source.height;
      break;
    }
}

KnownCameras ReadKnownCameras(const CameraOptions& cameras, const refine::PosePriorOptions& priors,
                              const BuildModelOptions& model, const InputImages& inputs) {
  KnownCameras k;
  if (!cameras.params.empty()) {
    k.intrinsics = CamerasFromParams(cameras.params, model, inputs);
    k.source = "--camera-params";
  } else if (!cameras.model_dir.empty()) {
    k.intrinsics = CamerasFromModel(cameras.model_dir, inputs);
    k.source = "--cameras " + cameras.model_dir;
  } else {
    int count = 0;
    // The point head's points are the network's own: a focal in place of its camera's would not see them.
    const ExifFocalUse use = model.points == PointSource::kPointMap ? ExifFocalUse::kOff : cameras.exif_focal;
    k.intrinsics = FocalsFromExif(use, inputs, &count);
    if (count > 0)
      k.source = "EXIF focal length (" + std::to_string(count) + " of " + std::to_string(inputs.names.size()) +
                 " images, --exif-focal " + ExifFocalUseName(cameras.exif_focal) + ")";
  }
  if (!k.source.empty()) GTH_LOG(kInfo) << "known cameras: " << k.source;
  if (priors.source.empty()) return k;
  std::map<colmap::image_t, std::string> names;
  std::map<colmap::image_t, refine::Geodetic> gps;
  for (size_t i = 0; i < inputs.names.size(); ++i) {
    const auto id = static_cast<colmap::image_t>(i + 1);  // as BuildReconstruction numbers them
    names[id] = inputs.names[i];
    if (const std::optional<image::GpsFix>& fix = inputs.exif[i].gps)
      gps[id] = {fix->latitude_deg, fix->longitude_deg, fix->altitude_m};
  }
  k.poses = refine::ReadPosePriors(priors, names, gps);
  GTH_LOG(kInfo) << "pose priors: " << k.poses.source << ", " << k.poses.images.size() << " images, sigma "
                 << k.poses.position_sigma << " (position), " << k.poses.rotation_sigma_deg << " deg";
  return k;
}

refine::KnownGeometry KnownCameras::ForRefinement(const colmap::Reconstruction& model) const {
  refine::KnownGeometry g;
  for (size_t f = 0; f < intrinsics.size(); ++f) {
    auto image = model.images.find(static_cast<colmap::image_t>(f + 1));
    if (intrinsics[f].known() && intrinsics[f].fixed && image != model.images.end())
      g.fixed_intrinsics.insert(image->second.camera_id);
  }
  g.poses = poses;
  return g;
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
      o.network.stream ? net.EstimateStreamedPeakBytes(frames, height, width, o.hunt, o.network.batch) : std::nullopt;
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

MemoryPlan PlanMemory(const SfmOptions& o, const Network& net, const FrameSource& frames, int64_t largest_original,
                      RunLog* log) {
  const int s = static_cast<int>(frames.frames), h = static_cast<int>(frames.height), w = static_cast<int>(frames.width);
  MemoryPlan m;
  m.available = AvailableMemoryBytes() + CurrentRssBytes();
  if (o.memory.retain == MemoryOptions::Retain::kDisk && !net.can_retain_on_disk())
    log->Warn(std::string("--retain disk has no effect with ") + NetworkName(o.network.kind) +
              ": its heads read two decoder layers, held in memory");
  // A streamed pass keeps each batch's layers in memory: --retain concerns the layer-major pass.
  m.streams = o.network.stream && net.EstimateStreamedPeakBytes(s, h, w, o.hunt, o.network.batch).has_value();
  m.on_disk = o.memory.retain == MemoryOptions::Retain::kDisk && net.can_retain_on_disk() && !m.streams;
  if (o.memory.retain == MemoryOptions::Retain::kDisk && m.streams && net.can_retain_on_disk())
    log->Warn("--retain disk has no effect on a streamed pass (each batch's layers stay in memory); --layer-major uses it");
  m.estimate = EstimateSfmPeakBytes(o, net, s, w, h, largest_original, m.on_disk);
  if (o.memory.retain == MemoryOptions::Retain::kAuto && net.can_retain_on_disk() && !m.streams && m.available > 0 &&
      m.estimate > o.memory.fraction * m.available) {
    m.on_disk = true;  // stream the heads' layers through a temporary file instead
    m.estimate = EstimateSfmPeakBytes(o, net, s, w, h, largest_original, true);
  }
  GTH_LOG(kInfo) << s << " frames at " << w << "x" << h << ", estimated peak memory " << Gb(m.estimate) << " of "
                 << Gb(m.available) << " available"
                 << (m.on_disk ? " (retained layers streamed through a temporary file)" : "");
  GTH_USER_CHECK(m.available <= 0 || m.estimate <= o.memory.fraction * m.available)
      << s << " frames need about " << Gb(m.estimate) << " but only " << Gb(m.available)
      << " is available: pass --max-frames "
      << std::max(1, static_cast<int>(s * o.memory.fraction * m.available / m.estimate)) << " or --stride 2"
      << (o.hunt.enabled ? "" : ", or drop --dense (token selection needs far less memory)");
  if (m.on_disk) {
    const std::string spill = o.memory.spill_dir.empty() ? fs::temp_directory_path().string() : o.memory.spill_dir;
    CheckFreeDisk(spill, net.RetainedBytes(s, h, w), "the retained layers (--retain disk)");
  }
  return m;
}

Descriptors ComputeDescriptors(const DescriptorOptions& o, bool enabled, const PlacedPixels& pixels) {
  Descriptors d;
  d.name = o.kind == DescriptorKind::kDino
               ? "dino_mean_pooled (the network's DINO patch tokens)"
               : "dino_mean_pooled (the network's DINO patch tokens; no MegaLoc weights given)";
  d.megaloc = o.megaloc();
  if (d.megaloc && enabled) {
    const models::MegalocModel ml = models::MegalocModel::Load(o.weights, o.config);
    // A chunk of frames at a time (each frame's descriptor is its own): the network's inputs of
    // every frame at once would be 1.2 MB a frame.
    constexpr int kChunk = 16;
    Eigen::MatrixXf descriptors;
    for (int f0 = 0; f0 < pixels.size(); f0 += kChunk) {
      std::vector<image::RgbImage> chunk;
      for (int f = f0; f < std::min(pixels.size(), f0 + kChunk); ++f) chunk.push_back(pixels.GetMegaloc(f));
      const Eigen::MatrixXf part = models::MegalocDescriptors(ml, image::NormalizeMegaloc(chunk));
      if (descriptors.size() == 0) descriptors.resize(pixels.size(), part.cols());
      descriptors.middleRows(f0, part.rows()) = part;
    }
    d.similarity = CosineSimilarity(descriptors);
    d.name = "megaloc (" + o.weights + ")";
  }
  if (!enabled) d.name = "none (dense attention)";
  GTH_LOG(kInfo) << "frame descriptors: " << d.name;
  return d;
}

NetworkRunOptions ForwardOptions(const NetworkOptions& o, const MemoryOptions& memory, PointSource points,
                                 const std::vector<image::ImageGeometry>& geometry) {
  NetworkRunOptions run;
  run.point_map = points == PointSource::kPointMap;
  run.spill_dir = memory.spill_dir;
  run.geometry = geometry;
  run.stream = o.stream;
  run.batch = o.batch;
  run.processes = &Processes::World();
  return run;
}

ForwardResult RunForward(NetworkRunOptions run, const Network& net, const InputFrames& frames,
                         const MemoryPlan& memory, FrameCheckpoint* checkpoint, hunt::GlobalAttentionPlanner* planner,
                         Descriptors* descriptors, RunLog* log) {
  run.retain = memory.on_disk ? models::LayerStore::Backend::kDisk : models::LayerStore::Backend::kMemory;
  run.checkpoint = checkpoint;
  if (descriptors->similarity.size()) planner->SetSimilarity(descriptors->similarity);
  if (!descriptors->megaloc) {
    run.on_dino_descriptors = [&](const Eigen::MatrixXf& d) {
      descriptors->similarity = CosineSimilarity(d);
      planner->SetSimilarity(descriptors->similarity);
    };
  }
  // Layers done (layer-major), or frames done of the frames to compute (streamed).
  Progress progress(NetworkName(net.kind()), net.global_layers());
  run.progress = [&](int step, int total) { progress.Update(step, total); };
  ResetPeakRss();
  ForwardResult r;
  std::vector<Notice> warnings;
  r.predictions = net.Run(frames.source, planner, run, &r.stats, &warnings);
  progress.Finish();
  r.peak_rss = PeakRssBytes();
  const NetworkRunStats& st = r.stats;
  GTH_LOG(kInfo) << "forward pass: " << st.execution
                 << (st.execution == "streamed"
                         ? " (batches of " + std::to_string(st.batch) + " frames, anchor cache " +
                               Gb(st.anchor_cache_bytes) + ", " + std::to_string(st.ranks) + " process(es), " +
                               std::to_string(st.frames_resumed) + " frame(s) resumed)"
                         : std::string());
  for (Notice& n : warnings) log->Warn(std::move(n));
  return r;
}

ModelResult BuildModel(const BuildModelOptions& o, const image::LoadOptions& colours, FramePredictions fp, const std::vector<image::ImageGeometry>& geometry,
                       const std::vector<std::string>& paths, const std::vector<std::string>& names,
                       const Eigen::MatrixXf& similarity, const KnownCameras& known, RunLog* log) {
  const int s = static_cast<int>(paths.size());
  // Track candidates: each frame's most similar other frames (the nearer frame first among equals).
  for (int f = 0; f < s; ++f) {
    std::vector<int> others;
    for (int j = 0; j < s; ++j)
      if (j != f) others.push_back(j);
    const auto more_related = [&](int a, int b) {
      const float ka = similarity.size() ? similarity(f, a) : -std::abs(a - f);
      const float kb = similarity.size() ? similarity(f, b) : -std::abs(b - f);
      return ka != kb ? ka > kb : a < b;
    };
    const size_t kept = std::min<size_t>(others.size(), std::max(o.max_track_views, o.max_track_candidates));
    std::partial_sort(others.begin(), others.begin() + kept, others.end(), more_related);
    others.resize(kept);
    fp.track_candidates.push_back(std::move(others));
  }
  ModelResult r;
  r.all_points = BuildReconstruction(o, fp, geometry, names, &r.stats, known.intrinsics);
  if (const std::string line = FocalDisagreementWarning(r.stats.focals, names); !line.empty()) log->Warn(line);
  ColourPoints(&r.all_points, [&](int frame) { return image::LoadImage(paths[frame], colours).rgb; });
  if (o.max_track_views > 0) {
    for (const auto& [id, img] : r.all_points.images) {
      bool shared = false;
      for (const auto& p2 : img.points2D) shared = shared || r.all_points.points3D.at(p2.point3D_id).track.size() > 1;
      if (!shared)
        log->Warn({"images that share no point with another image (COLMAP's point_triangulator needs shared "
                   "points in every image)",
                   EscapeInvalidUtf8(img.name),
                   img.name +
                       ": shares no point with another image (its predicted depth agrees with no other view); "
                       "COLMAP's point_triangulator needs shared points in every image"});
    }
  }
  r.min_track = o.max_track_views > 0 ? o.min_track_length : 1;
  r.model = r.min_track > 1 ? DropShortTracks(r.all_points, r.min_track) : r.all_points;
  return r;
}

nlohmann::json RefineModel(const refine::RefineOptions& o, const std::string& image_dir, bool text, const fs::path& out,
                           const KnownCameras& known, ModelResult* m, RunLog* log) {
  colmap::Reconstruction refined = m->model;
  refine::RefineMatches matches;
  const refine::KnownGeometry geometry = known.ForRefinement(m->model);
  const refine::RefineReport rr = refine::RefineReconstruction(o, image_dir, &refined, &matches, &geometry);
  colmap::WriteDatabase((out / "database.db").string(), refine::RefinementDatabase(refined, matches));
  m->database_written = true;
  GTH_LOG(kInfo) << rr.Summary();
  // The dense points follow the cameras (a similarity of the camera centres).
  std::vector<Eigen::Vector3d> before, after;
  for (const auto& [id, img] : m->model.images) {
    before.push_back(img.ProjectionCenter());
    after.push_back(refined.images.at(id).ProjectionCenter());
  }
  if (const std::optional<Sim3d> sim = EstimateSim3Umeyama(before, after))
    for (auto& [id, pt] : m->all_points.points3D) pt.xyz = *sim * pt.xyz;
  else
    log->Warn("points.ply stays in the feed-forward frame (the camera centres do not fix a similarity)");
  colmap::WriteReconstruction((out / "feedforward").string(), m->model,
                              text ? colmap::Format::kText : colmap::Format::kBinary);
  m->model = std::move(refined);
  return nlohmann::json::parse(rr.ToJson());
}

void MoveToPosePriors(const refine::PosePriors& poses, ModelResult* m) {
  if (poses.empty()) return;
  const Sim3d sim = refine::PriorFrameFromModel(poses, m->model);
  refine::TransformReconstruction(sim, &m->model);
  refine::TransformReconstruction(sim, &m->all_points);
  GTH_LOG(kInfo) << "the model moved into the frame of " << poses.source << " (scale " << sim.scale
                 << "; centres " << refine::PriorResidual(poses, m->model) << " from their priors RMS)";
}

namespace {

// What was known before the network ran (report.json "known"): the cameras' source, how the
// network's focal lengths compare with the known ones, and the pose priors.
nlohmann::json KnownJson(const RunSummary& run) {
  const KnownCameras& k = run.known;
  nlohmann::json j = nlohmann::json::object();
  if (!k.source.empty()) {
    const std::vector<std::pair<double, double>>& focals = run.model.stats.focals;
    const FocalComparison c = CompareFocals(focals);
    int images = 0, held = 0;
    for (const KnownIntrinsics& ki : k.intrinsics) {
      images += ki.known();
      held += ki.known() && ki.fixed;
    }
    j["cameras"] = {{"source", k.source},
                    {"images", images},
                    {"held_by_refinement", held},
                    {"focal_vs_network", {{"bound", kFocalDisagreementBound},
                                          {"compared", c.known},
                                          {"beyond_bound", c.over},
                                          {"largest_difference", c.largest},
                                          {"largest_at", c.at >= 0 ? run.inputs.names[c.at] : ""}}}};
  }
  if (!k.poses.empty())
    j["pose_priors"] = {{"source", k.poses.source},
                        {"images", k.poses.images.size()},
                        {"position_sigma", k.poses.position_sigma},
                        {"rotation_sigma_deg", k.poses.rotation_sigma_deg}};
  return j;
}

// What the run was asked to do (report.json "settings").
nlohmann::json Settings(const SfmOptions& o, const RunSummary& run) {
  const BuildModelOptions& m = o.model;
  nlohmann::json settings = {{"network", NetworkName(o.network.kind)},
                             {"weights", o.network.weights},
                             {"config", o.network.config.empty() ? "(the published model's defaults)" : o.network.config},
                             {"mode", o.network.mode == image::VggtMode::kCrop ? "crop" : "pad"},
                             {"token_selection", o.hunt.ToJson()},
                             {"descriptors", run.descriptors.name},
                             {"camera_model", colmap::CameraModelName(m.camera_model)},
                             {"shared_camera", m.shared_camera},
                             {"exif_focal", ExifFocalUseName(o.cameras.exif_focal)},
                             {"points", m.points == PointSource::kDepth ? "depth" : "pointmap"},
                             {"conf_threshold", m.conf_threshold},
                             {"conf_percentile", m.conf_percentile},
                             {"max_points", m.max_points},
                             {"subsample", m.subsample == Subsample::kVoxel ? "voxel" : "uniform"},
                             {"track_views", m.max_track_views},
                             {"min_track_length", run.model.min_track},
                             {"bf16", o.network.bf16},
                             {"threads", NumThreads()}};
  // No network ran for an import: what the predictions file said replaces the network's settings.
  if (!run.imported.is_null())
    for (const char* key : {"weights", "config", "mode", "token_selection", "bf16"}) settings.erase(key);
  return settings;
}

// The anchors, their names and coverage, and the layer plan (report.json "anchors").
nlohmann::json AnchorsJson(const RunSummary& run) {
  const std::vector<int>& anchors = run.anchors;
  const Eigen::MatrixXf& similarity = run.descriptors.similarity;
  nlohmann::json anchor_json = {{"frames", anchors}};
  std::vector<std::string> anchor_names;
  for (int a : anchors) anchor_names.push_back(run.inputs.names[a]);
  anchor_json["names"] = anchor_names;
  if (!anchors.empty() && similarity.size()) {
    AnchorCoverage cov = ComputeCoverage(similarity, anchors);
    anchor_json["coverage_mean"] = cov.mean;
    anchor_json["coverage_min"] = cov.min;
    anchor_json["coverage_per_frame"] = cov.per_frame;
  }
  anchor_json["layer_plan"] = run.layer_plan;
  return anchor_json;
}

nlohmann::json CountsJson(const RunSummary& run) {
  const colmap::Reconstruction& rec = run.model.all_points;
  const colmap::Reconstruction& model = run.model.model;
  const BuildModelStats& build = run.model.stats;
  return {{"images", rec.images.size()},
          {"skipped_files", run.inputs.skipped_files.size()},
          {"skipped_images", run.inputs.listed - run.inputs.paths.size()},
          {"decoder_warnings", run.inputs.decoder_warnings},
          {"cameras", rec.cameras.size()},
          {"points3D", model.points3D.size()},
          {"points_ply", rec.points3D.size()},
          {"observations", model.NumObservations()},
          {"observations_ply", build.observations},
          {"candidate_pixels", build.candidate_pixels},
          {"after_confidence_filter", build.after_confidence},
          {"confidence_cutoff", build.confidence_cutoff}};
}

// How the forward pass ran and the memory it took (report.json "execution", "memory").
void ExecutionJson(const RunSummary& run, nlohmann::json* report) {
  if (!run.forward || !run.memory) {
    return;
  }
  const NetworkRunStats& st = run.forward->stats;
  for (const auto& [stage, sec] : st.seconds) (*report)["model_seconds"][stage] = sec;
  (*report)["execution"] = {{"mode", st.execution},
                            {"batch", st.batch},
                            {"ranks", st.ranks},
                            {"frames_resumed", st.frames_resumed},
                            {"anchor_cache_bytes", st.anchor_cache_bytes},
                            {"phase_seconds", st.phase_seconds}};
  (*report)["memory"] = {{"estimated_peak_bytes", run.memory->estimate},
                         {"retained_layers", st.execution == "streamed" ? "memory, one batch at a time"
                                             : run.memory->on_disk      ? "temporary file"
                                                                        : "memory"},
                         {"available_bytes", run.memory->available},
                         {"forward_peak_rss_bytes", run.forward->peak_rss}};
}

}  // namespace

nlohmann::json WriteOutputs(const SfmOptions& o, const fs::path& out, const RunSummary& run, RunLog* log) {
  const colmap::Reconstruction& rec = run.model.all_points;
  const colmap::Reconstruction& model = run.model.model;
  const BuildModelStats& build = run.model.stats;
  const Eigen::MatrixXf& similarity = run.descriptors.similarity;
  const int min_track = run.model.min_track;
  colmap::WritePly((out / "points.ply").string(), rec);
  WriteSparseModel(out.string(), model, o.output.text);
  run.stages->Done("write_model");
  if (!run.model.database_written) {
    WriteTrackDatabase(out.string(), model);
    run.stages->Done("database");
  }
  const size_t model_points = model.points3D.size();
  if (model_points == 0 && !rec.points3D.empty())
    log->Warn("no point was seen in " + std::to_string(min_track) +
              " views: sparse/0 has cameras and poses only (points.ply has all " +
              std::to_string(rec.points3D.size()) + " points; --min-track-length 1 keeps single-view points)");
  if (min_track < 2)
    log->Warn("single-view points are in sparse/0: COLMAP's bundle adjusters (point_triangulator, "
              "bundle_adjuster) reject points seen by one image");

  nlohmann::json report;
  report["summary"] = std::to_string(rec.images.size()) + " images, " + std::to_string(model_points) +
                      " multi-view points in sparse/0 and " + std::to_string(rec.points3D.size()) +
                      " in points.ply, from " + o.inputs.image_dir;
  nlohmann::json skipped_json = nlohmann::json::array();
  for (const image::SkippedFile& f : run.inputs.skipped_files)
    skipped_json.push_back({{"name", f.name}, {"reason", f.reason}});
  report["inputs"] = {{"image_dir", o.inputs.image_dir},
                      {"images", run.inputs.inputs},
                      {"network_size", run.network_size},
                      {"skipped_files", skipped_json}};
  report["settings"] = Settings(o, run);
  if (!run.imported.is_null()) report["import"] = run.imported;
  ExecutionJson(run, &report);
  report["anchors"] = AnchorsJson(run);
  std::vector<std::vector<float>> sim_rows;
  for (int i = 0; i < similarity.rows(); ++i) {
    std::vector<float> row(similarity.cols());
    for (int j = 0; j < similarity.cols(); ++j) row[j] = similarity(i, j);
    sim_rows.push_back(row);
  }
  report["similarity"] = sim_rows;
  if (const nlohmann::json known = KnownJson(run); !known.empty()) report["known"] = known;
  if (!run.refine.is_null()) report["refine"] = run.refine;
  report["counts"] = CountsJson(run);
  report["warnings"] = log->TextsJson();
  report["warning_groups"] = log->GroupsJson();
  report["timings"] = run.stages->SecondsJson();
  report["memory"]["stage_peak_rss_bytes"] = run.stages->PeaksJson();
  report["memory"]["peak_rss_bytes"] = run.stages->RunPeakBytes();
  WriteTextFileAtomic((out / "report.json").string(),
                      report.dump(1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
  ReportData rd{report, similarity, run.anchors, run.inputs.names, build.confidence_sample, build.confidence_cutoff,
                &model, &rec, log->warnings()};
  WriteTextFileAtomic((out / "report.html").string(), RenderReportHtml(rd));
  run.stages->Done("report");  // logged only: the report cannot hold its own time
  return report;
}

}  // namespace gth::sfm
