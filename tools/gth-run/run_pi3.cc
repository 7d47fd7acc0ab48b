// gth-run for Pi3: dense and token-selection runs (the plan over Pi3's 18 global layers, global
// layer g = decoder block 2g+1), outputs under the Pi3 fixture keys: <run>/points,
// <run>/local_points [1,S,H,W,3], <run>/conf [1,S,H,W,1] (logits), <run>/camera_poses [1,S,4,4]
// (camera-to-world); --layers adds <run>/dec_LL [1,S,P,C] (decoder block outputs).
#include <cstdio>

#include "core/check.h"
#include "models/pi3.h"
#include "runners.h"

namespace gth::tools {

namespace {

void WritePi3Run(const std::string& run, const models::Pi3Outputs& o, SafetensorsWriter* w) {
  for (const auto& [layer, t] : o.decoder_layers) {
    char key[16];
    std::snprintf(key, sizeof(key), "dec_%02d", layer);
    w->Add(run + "/" + key, Batched(t));
  }
  w->Add(run + "/local_points", Batched(o.local_points));
  w->Add(run + "/points", Batched(o.points));
  const Shape s = o.conf.shape();
  w->Add(run + "/conf", Batched(o.conf.Reshape({s[0], s[1], s[2], 1})));
  w->Add(run + "/camera_poses", Batched(o.camera_poses));
}

}  // namespace

void RunPi3(const RunArgs& args, SafetensorsWriter* writer) {
  auto source = models::OpenSafetensorsSource(args.weights_path);
  auto model = models::Pi3Model::Load(models::Pi3Config::FromJsonFile(args.config_path), *source);
  auto inputs = SafetensorsFile::Open(args.inputs_path);
  const Tensor images = ReadFrames(inputs, args.inputs_path);

  const models::Pi3Config& c = model.config();
  models::Pi3RunOptions options;
  for (int l : args.layers)
    GTH_USER_CHECK(l >= 0 && l < c.decoder.depth)
        << "--layers: no Pi3 decoder layer " << l << " (0.." << c.decoder.depth - 1 << ")";
  options.keep_layers.insert(args.layers.begin(), args.layers.end());
  // The paper's layer indices count global layers: 18 for Pi3.
  PerformRuns(args, {{"dense", nullptr}}, ReadCovisibility(inputs, args.inputs_path, images.dim(0)),
              c.num_global_layers(), nn::BlockConfig{c.decoder.num_heads, c.decoder.eps, c.decoder.qk_norm_eps},
              [&](const std::string& name, hunt::GlobalAttentionPlanner&, const models::GlobalAttentionFn& global_attention) {
                options.global_attention = global_attention;
                const models::Pi3Outputs out = models::RunPi3(model, images, options);
                WritePi3Run(name, out, writer);
                return out.seconds;
              },
              writer);
}

}  // namespace gth::tools
