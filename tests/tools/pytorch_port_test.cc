// The PyTorch port that tools/run-benchmarks.sh --avx2 times where no checkout of the official
// repository is at hand (tools/pytorch_vggt.py) must compute what the official code computed: on
// both tiny parity fixtures every output within the fixtures' float32 bound (1e-4 of max|ref|).
// Skipped, visibly, where no python3 has torch (python3-torch, a dependency of that benchmark
// only, which the set-up does not install).
#include <gtest/gtest.h>

#include <cstdlib>
#include <sstream>
#include <string>

#include "test_util.h"

namespace gth {
namespace {

using testing::RunCommand;
using testing::SourcePath;

TEST(PytorchPort, MatchesTheOfficialOutputsOnTheParityFixtures) {
  std::string python;
  for (const char* p : {"/usr/bin/python3", "python3"})
    if (RunCommand(std::string(p) + " -c 'import torch' > /dev/null 2>&1") == 0) {
      python = p;
      break;
    }
  if (python.empty()) GTEST_SKIP() << "no python3 with torch (apt install python3-torch)";
  std::string out;
  ASSERT_EQ(RunCommand(python + " " + SourcePath("tools/bench-pytorch-vggt.py") + " --check " +
                           SourcePath("tests/data/fixtures") + " --check-only --threads 2",
                       &out),
            0)
      << out;
  // One line per fixture: "... (vggt_tiny): worst <key> <error> of max|ref| (bound 1e-4)".
  int lines = 0;
  std::istringstream in(out);
  for (std::string line; std::getline(in, line);) {
    const size_t at = line.find(": worst ");
    if (at == std::string::npos) continue;
    std::istringstream fields(line.substr(at + 8));
    std::string key;
    double error = 1;
    fields >> key >> error;
    EXPECT_LE(error, 1e-4) << line;
    ++lines;
  }
  EXPECT_EQ(lines, 2) << out;
  std::printf("%s", out.c_str());
}

}  // namespace
}  // namespace gth
