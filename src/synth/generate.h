// gth-synth's work: a sequence of frames through the courtyard (synth/scene.h) along one of the
// trajectories of synth/trajectory.h, with its ground truth, written into a folder that appears
// only when complete (StagedDirectory):
//
//   images/frame_00000.png ...   the frames, 8-bit RGB PNG
//   depth/frame_00000.npy ...    float32 [height, width]: the camera z (metres) of the surface at
//                                each pixel's centre, 0 on the sky
//   gt/cameras.txt, images.txt, points3D.txt
//                                COLMAP text model: one PINHOLE camera (the exact intrinsics),
//                                every frame's cam_from_world, and surface points sampled
//                                uniformly with the frames that see them (their exact
//                                projections)
//   initial/                     with SynthOptions::initial: the truth as a feed-forward model
//                                gives it (synth/initial_model.h), a COLMAP text model without
//                                points, for the refinement's benchmarks
//   synth.json                   what was made: the options, counts and the path's statistics
//   contact_sheet.png            eight frames evenly spaced, at a quarter of their size
//
// Everything is a function of the options: the same options give the same bytes, whatever the
// thread count. Formats and measurements: docs/synth.md.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "synth/initial_model.h"
#include "synth/trajectory.h"

namespace gth::synth {

struct SynthOptions {
  std::string output_dir;
  bool overwrite = false;  // replace output_dir if it exists (else that is an error)
  Trajectory trajectory = Trajectory::kOrbit;
  int num_frames = 100;  // kMinFrames to kMaxFrames
  int width = 518, height = 392;
  double focal = 0;  // pixels (fx = fy); 0: 0.8 x width, 64 degrees across
  uint64_t seed = 1;
  bool depth = true;      // write depth/
  int num_points = 1000;  // surface points sampled for points3D.txt (0: none)
  std::optional<InitialModelError> initial;  // write initial/ with these errors (seeded by `seed`)
  static constexpr int kMinFrames = 10, kMaxFrames = 5000;
  static constexpr int kMinSize = 32, kMaxSize = 4096;
  // Throws gth::Error naming the option.
  void Check() const;
  double Focal() const { return focal > 0 ? focal : 0.8 * width; }
};

struct SynthSummary {
  int num_frames = 0;
  int num_points = 0;  // seen by two frames or more (the others are left out)
  uint64_t num_observations = 0;
  PathStats path;
  double scene_seconds = 0;   // making the scene (its textures)
  double render_seconds = 0;  // rendering the frames, depth included
  double write_seconds = 0;   // encoding and writing them
};

SynthSummary GenerateSequence(const SynthOptions& options);

}  // namespace gth::synth
