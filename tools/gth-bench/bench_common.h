// Shared pieces of the benchmarks and the registry of subcommands: each model's bench file adds
// its subcommands with a Register*Benches function called from main.cc.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <memory>
#include <vector>

#include "hunt/plan.h"

namespace gth::bench {

struct Bench {
  CLI::App* command;
  std::function<int()> run;
};

// Option checks: a positive count, and an image side that is a positive multiple of 14 (the
// patch size).
inline CLI::Validator IntegerCheck(bool (*ok)(long), const std::string& what, const std::string& name) {
  return CLI::Validator(
      [ok, what](std::string& v) {
        try {
          size_t used = 0;
          const long n = std::stol(v, &used);
          if (used == v.size() && ok(n)) return std::string();
        } catch (const std::exception&) {
        }
        return "must be " + what + ", not '" + v + "'";
      },
      name);
}
inline const CLI::Validator kPositive = IntegerCheck([](long n) { return n > 0; }, "a positive integer", "POSITIVE");
inline const CLI::Validator kNonNegative =
    IntegerCheck([](long n) { return n >= 0; }, "a non-negative integer", "NON_NEGATIVE");
inline const CLI::Validator kPatchMultiple =
    IntegerCheck([](long n) { return n > 0 && n % 14 == 0; }, "a positive multiple of 14", "MULTIPLE_OF_14");

// Best-of-N float32 GEMM rate (GFLOP/s) of an n x n x n product: the machine's practical peak.
double MeasureGemmPeak(int n, int reps);
void PrintEnvironment(int threads);
// The paper's plan (K, sigma, l_local=2, l_sample=9) over `frames` synthetic frames whose
// similarity decays with their distance in the sequence, as in a video.
std::unique_ptr<hunt::GlobalAttentionPlanner> MakePaperPlanner(int frames, int k, int sigma, int global_layers,
                                                               const nn::BlockConfig& block);

void RegisterVggtBenches(CLI::App& app, std::vector<Bench>* benches);
void RegisterPi3Benches(CLI::App& app, std::vector<Bench>* benches);
void RegisterMegalocBenches(CLI::App& app, std::vector<Bench>* benches);

}  // namespace gth::bench
