// Shared pieces of the benchmarks and the registry of subcommands: each model's bench file adds
// its subcommands with a Register*Benches function called from main.cc.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "../common/cli_parse.h"
#include "hunt/plan.h"

namespace gth::bench {

struct Bench {
  CLI::App* command;
  std::function<int()> run;
};

// Option checks (tools/common/cli_parse.h), shared with the other programs.
using tools::kNonNegativeInteger;
using tools::kPatchMultiple;
using tools::kPositiveInteger;

// Best-of-N float32 GEMM rate (GFLOP/s) of an n x n x n product: the machine's practical peak.
double MeasureGemmPeak(int n, int reps);
// The same for bf16 products (oneDNN's matmul, float32 accumulation). Needs
// nn::Bf16MatmulSupported().
double MeasureBf16GemmPeak(int n, int reps);
void PrintEnvironment(int threads);
// The paper's plan (K, sigma, l_local=2, l_sample=9) over `frames` synthetic frames whose
// similarity decays with their distance in the sequence, as in a video.
std::unique_ptr<hunt::GlobalAttentionPlanner> MakePaperPlanner(int frames, int k, int sigma, int global_layers,
                                                               const nn::BlockConfig& block);

void RegisterVggtBenches(CLI::App& app, std::vector<Bench>* benches);
void RegisterPi3Benches(CLI::App& app, std::vector<Bench>* benches);
void RegisterMegalocBenches(CLI::App& app, std::vector<Bench>* benches);

}  // namespace gth::bench
