// gth-run for VGGT: dense and token-selection runs, outputs under the VGGT fixture keys.
#include <cstdio>
#include <optional>

#include "core/check.h"
#include "core/fs.h"
#include "core/log.h"
#include "models/vggt.h"
#include "models/vggt_stream.h"
#include "runners.h"

namespace gth::tools {

namespace {

void WriteVggtRun(const std::string& run, const gth::models::VggtOutputs& o, gth::SafetensorsWriter* w) {
  for (const auto& [layer, t] : o.aggregated) {
    char key[16];
    std::snprintf(key, sizeof(key), "agg_%02d", layer);
    w->Add(run + "/" + key, Batched(t));
  }
  for (size_t i = 0; i < o.pose_enc_iterations.size(); ++i)
    w->Add(run + "/pose_enc_iter" + std::to_string(i), Batched(o.pose_enc_iterations[i]));
  if (o.pose_enc.numel()) w->Add(run + "/pose_enc", Batched(o.pose_enc));
  if (o.depth.numel()) {
    Shape s = o.depth.shape();
    w->Add(run + "/depth", Batched(o.depth.Reshape({s[0], s[1], s[2], 1})));
    w->Add(run + "/depth_conf", Batched(o.depth_conf));
  }
  if (o.world_points.numel()) {
    w->Add(run + "/world_points", Batched(o.world_points));
    w->Add(run + "/world_points_conf", Batched(o.world_points_conf));
  }
}

}  // namespace

void RunVggt(const RunArgs& args, SafetensorsWriter* writer) {
  auto source = gth::models::OpenSafetensorsSource(args.weights_path);
  auto model = gth::models::VggtModel::Load(gth::models::VggtConfig::FromJsonFile(args.config_path), *source);
  auto inputs = gth::SafetensorsFile::Open(args.inputs_path);
  const Tensor images = ReadFrames(inputs, args.inputs_path);

  gth::models::VggtRunOptions options;
  options.keep_layers.insert(args.layers.begin(), args.layers.end());
  for (int l : model.config().dpt.layers) options.keep_layers.insert(l);
  options.keep_layers.insert(model.config().aggregator.depth - 1);
  for (int l : options.keep_layers)
    GTH_USER_CHECK(l >= 0 && l < model.config().aggregator.depth) << "--layers: no aggregator layer " << l;
  const auto& agg = model.config().aggregator;
  PerformRuns(args, {{"dense", {{"selector", nullptr}}}}, ReadCovisibility(inputs, args.inputs_path, images.dim(0)),
              agg.depth, gth::nn::BlockConfig{agg.num_heads, agg.eps, agg.eps},
              [&](const std::string& name, gth::hunt::GlobalAttentionPlanner& planner,
                  const gth::models::GlobalAttentionFn& global_attention) {
                // One shared anchor set: frame-streamed, as gth-sfm runs it (the attention
                // diagnostics need the layer-major pass).
                gth::hunt::TokenGrid grid;
                grid.frames = images.dim(0);
                grid.patch_h = images.dim(2) / model.config().patch_size;
                grid.patch_w = images.dim(3) / model.config().patch_size;
                grid.patch_start = model.config().patch_start();
                const std::optional<gth::hunt::StreamPlan> plan =
                    args.layer_major || !args.diagnostics_dir.empty()
                        ? std::nullopt
                        : gth::hunt::MakeStreamPlan(planner.options(), planner.similarity(), agg.depth, grid);
                gth::models::VggtOutputs out;
                if (plan) {
                  gth::models::VggtStreamOptions so;
                  so.keep_layers = options.keep_layers;
                  out = gth::models::RunVggtStreamed(model, images, *plan, so);
                  planner.RecordStream(*plan, out.grid);
                  GTH_LOG(kInfo) << "  frame-streamed, " << plan->anchors.size() << " anchors";
                } else {
                  options.global_attention = global_attention;
                  out = gth::models::RunVggt(model, images, options);
                }
                WriteVggtRun(name, out, writer);
                return out.seconds;
              },
              writer);
}

}  // namespace gth::tools
