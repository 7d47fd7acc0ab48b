// gth-bench: timings of the real architectures with synthetic weights (the cost of a forward
// pass does not depend on the weight values), per stage, with FLOPs, GFLOP/s, the fraction of
// this machine's measured GEMM peak, and peak memory.
#include <CLI/CLI.hpp>
#include <cstdio>

#include "bench_common.h"
#include "../common/cli_parse.h"
#include "core/parallel.h"

int main(int argc, char** argv) {
  try {
    CLI::App app{"gth-bench: benchmarks of the engine on this machine", "gth-bench"};
    gth::tools::RequireOneSubcommand(app);
    int threads = 0;
    app.add_option("--threads", threads, "Worker threads (0 = all CPUs)")
        ->check(gth::tools::kNonNegativeInteger);
    std::vector<gth::bench::Bench> benches;
    gth::bench::RegisterVggtBenches(app, &benches);
    gth::bench::RegisterPi3Benches(app, &benches);
    gth::bench::RegisterMegalocBenches(app, &benches);
    if (const int rc = gth::tools::ParseCommandLine(app, argc, argv, "gth-bench"); rc >= 0) return rc;
    gth::SetNumThreads(threads);
    gth::bench::PrintEnvironment(gth::NumThreads());
    for (const auto& b : benches)
      if (*b.command) return b.run();
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gth-bench: error: %s\n", e.what());
    return 1;
  }
}
