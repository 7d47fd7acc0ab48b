#include "sfm/options.h"

#include "core/check.h"
#include "core/processes.h"
#include "nn/linear_bf16.h"
#include "sfm/cameras.h"

namespace gth::sfm {

void InputOptions::Check() const {
  GTH_USER_CHECK(!image_dir.empty()) << "no image folder given";
  GTH_USER_CHECK(max_frames >= 0) << "--max-frames must be >= 0, got " << max_frames;
  GTH_USER_CHECK(stride >= 1) << "--stride must be >= 1, got " << stride;
}

image::VggtPreprocessOptions NetworkOptions::Preprocessing() const {
  image::VggtPreprocessOptions pre;
  pre.mode = mode;
  return pre;
}

void NetworkOptions::Check() const {
  GTH_USER_CHECK(!weights.empty()) << "no weights given (--weights)";
  GTH_USER_CHECK(batch >= 0) << "--batch must be >= 0 (0: all frames at once), got " << batch;
  GTH_USER_CHECK(!bf16 || kind == NetworkKind::kVggt) << "--bf16 is implemented for VGGT only";
  if (bf16) nn::RequireBf16Matmul("--bf16");
}

void DescriptorOptions::Check() const {
  GTH_USER_CHECK(kind != DescriptorKind::kMegaloc || !weights.empty())
      << "--descriptors megaloc needs --descriptor-weights <megaloc model.safetensors> (or the "
         "weights cache)";
  GTH_USER_CHECK(kind != DescriptorKind::kDino || weights.empty())
      << "--descriptor-weights is for --descriptors megaloc, not dino";
}

void MemoryOptions::Check() const {
  GTH_USER_CHECK(fraction > 0 && fraction <= 1) << "memory fraction must be in (0, 1]";
}

const char* ExifFocalUseName(ExifFocalUse use) {
  return use == ExifFocalUse::kPrior ? "prior" : use == ExifFocalUse::kFixed ? "fixed" : "off";
}

void CameraOptions::Check(const BuildModelOptions& model) const {
  GTH_USER_CHECK(params.empty() || model_dir.empty())
      << "--camera-params and --cameras both give the cameras: pass one";
  if (!params.empty()) CheckCameraParams(params, model.camera_model);
  GTH_USER_CHECK(model_dir.empty() || !model.shared_camera)
      << "--cameras gives each image its camera: --shared-camera does not apply";
  GTH_USER_CHECK(!given() || model.points == PointSource::kDepth)
      << "--points pointmap takes the point head's points as they are: given cameras (--camera-params, "
         "--cameras) need --points depth, whose points lie on their rays";
}

void OutputOptions::Check() const { GTH_USER_CHECK(!dir.empty()) << "no output folder given (-o)"; }

void SfmOptions::Check() const {
  inputs.Check();
  output.Check();
  network.Check();
  descriptors.Check();
  memory.Check();
  model.Check();
  cameras.Check(model);
  pose_priors.Check();
  if (refine) refine_options.Check();
  hunt.Check(GlobalLayerCount(network.kind));
  if (Processes::World().size() > 1) {
    hunt::TokenGrid grid;
    grid.frames = 2;
    grid.patch_h = grid.patch_w = 2;
    GTH_USER_CHECK(network.stream && hunt::MakeStreamPlan(hunt, Eigen::MatrixXf::Ones(2, 2),
                                                          GlobalLayerCount(network.kind), grid)
                                         .has_value())
        << "an MPI job shares a streamed pass, whose plan has one anchor set for every frame: "
           "not --layer-major, --dense, include_self, per-layer or adaptive plans";
  }
}

InputChecks InputChecksFor(const SfmOptions& o) {
  InputChecks c;
  c.network_input = o.network.Preprocessing();
  c.text_names = o.output.text;
  c.one_size = o.model.shared_camera;
  c.megaloc_input = o.descriptors.megaloc() && o.hunt.enabled;
  return c;
}

}  // namespace gth::sfm
