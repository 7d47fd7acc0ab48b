// gth-run: one forward pass of a model on preprocessed inputs, outputs under the parity
// fixtures' key names (tests/data/fixtures/README.md). The config's "model" field picks the
// runner. Used by the parity tests and for layer-by-layer comparisons with the official code.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "../common/cli_parse.h"
#include "core/check.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/parallel.h"
#include "core/safetensors.h"
#include "runners.h"

namespace {

int Main(int argc, char** argv) {
  CLI::App app{"gth-run: run a model on preprocessed inputs and write its outputs (parity tool)",
               "gth-run"};
  gth::tools::RunArgs args;
  std::string output_path;
  int threads = 0;
  bool verbose = false;
  // A missing input file is an error about files (exit status 1, below), not about the command
  // line: no CLI::ExistingFile.
  app.add_option("--config", args.config_path,
                 "Model configuration JSON; its \"model\" field picks the model (default vggt)")
      ->required();
  app.add_option("--weights", args.weights_path, "Weights (.safetensors)")->required();
  app.add_option(
         "--inputs", args.inputs_path,
         "Inputs (.safetensors with inputs/images, and inputs/covisibility for selection runs)")
      ->required();
  app.add_option("--output", output_path, "Output .safetensors (written atomically)")->required();
  app.add_option("--runs", args.runs_path,
                 "Runs JSON: {run name: {official selection fields}}; default: one dense run");
  app.add_option("--diagnostics", args.diagnostics_dir, "Write per-layer plans and attention diagnostics (CSV, JSON, SVG) here");
  app.add_option("--layers", args.layers, "Extra layers to write (VGGT: <run>/agg_LL, Pi3: <run>/dec_LL)")->delimiter(',');
  app.add_flag("--layer-major", args.layer_major, "VGGT: run layer by layer even when the plan has one shared anchor set (default: frame-streamed)");
  app.add_option("--threads", threads, "Worker threads (0 = all CPUs)")
      ->check(gth::tools::kNonNegativeInteger);
  app.add_flag("-v,--verbose", verbose, "Debug logging");
  if (const int rc = gth::tools::ParseCommandLine(app, argc, argv, "gth-run"); rc >= 0) return rc;
  // Every input before any work (the runs file is read only after the model is loaded).
  for (const std::string* f :
       {&args.config_path, &args.weights_path, &args.inputs_path, &args.runs_path}) {
    std::error_code ec;
    GTH_USER_CHECK(f->empty() || std::filesystem::is_regular_file(*f, ec))
        << *f << ": file not found";
  }
  gth::SetNumThreads(threads);
  if (verbose) gth::SetLogLevel(gth::LogLevel::kDebug);
  const nlohmann::json config = nlohmann::json::parse(gth::ReadTextFile(args.config_path), nullptr, false);
  GTH_USER_CHECK(config.is_object()) << args.config_path << ": not a JSON object";
  const std::string model = config.value("model", std::string("vggt"));
  gth::SafetensorsWriter writer;
  if (model == "vggt") gth::tools::RunVggt(args, &writer);
  else if (model == "pi3") gth::tools::RunPi3(args, &writer);
  else if (model == "megaloc") gth::tools::RunMegaloc(args, &writer);
  else GTH_FAIL() << args.config_path << ": unknown model '" << model << "' (known: vggt, pi3, megaloc)";
  writer.Write(output_path);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return Main(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gth-run: error: %s\n", e.what());
    return 1;
  }
}
