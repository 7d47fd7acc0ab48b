// gth-run's per-model runners: each reads inputs/* from the inputs file, performs every run of the
// runs JSON (or its default run) and adds "<run>/<key>" tensors to the writer.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "core/safetensors.h"
#include "core/tensor.h"
#include "hunt/plan.h"
#include "models/vggt.h"
#include "nn/transformer.h"
#include <nlohmann/json.hpp>

namespace gth::tools {

struct RunArgs {
  std::string config_path, weights_path, inputs_path, runs_path, diagnostics_dir;
  std::vector<int> layers;  // extra layers to write (VGGT: aggregator outputs)
  bool layer_major = false;  // VGGT: never frame-streamed (models/vggt_stream.h)
};

// Prepends a batch dimension of 1 (the fixtures' layout).
Tensor Batched(const Tensor& t);
// The runs of a runs JSON file, or `fallback` when no file is given.
nlohmann::json LoadRuns(const std::string& path, const nlohmann::json& fallback);
// Writes the [S, K] frame neighbours (-1 pads short rows).
void AddFrameNeighbors(const std::string& key, const std::vector<std::vector<int>>& rows, SafetensorsWriter* w);

// inputs/images [1, S, 3, H, W] of the inputs file, as [S, 3, H, W].
Tensor ReadFrames(const SafetensorsFile& inputs, const std::string& inputs_path);
// inputs/covisibility [S, S] (the frame similarity of selection runs); empty when absent.
Eigen::MatrixXf ReadCovisibility(const SafetensorsFile& inputs, const std::string& inputs_path, int64_t frames);

// Runs the model once per run of the runs JSON (or `fallback`) with that run's token selection
// over `num_global_layers` global layers: `run_model(name, planner, global_attention)` runs and
// writes its outputs and returns its per-stage seconds (the planner: a runner that streams
// frames asks it for the stream plan and records it); the run's frame neighbours and (with
// args.diagnostics_dir) its attention diagnostics are written here.
using RunModelFn = std::function<std::map<std::string, double>(
    const std::string& name, hunt::GlobalAttentionPlanner& planner, const models::GlobalAttentionFn& global_attention)>;
void PerformRuns(const RunArgs& args, const nlohmann::json& fallback, const Eigen::MatrixXf& similarity,
                 int num_global_layers, const nn::BlockConfig& block, const RunModelFn& run_model,
                 SafetensorsWriter* writer);

void RunVggt(const RunArgs& args, SafetensorsWriter* writer);
void RunPi3(const RunArgs& args, SafetensorsWriter* writer);
void RunMegaloc(const RunArgs& args, SafetensorsWriter* writer);

}  // namespace gth::tools
