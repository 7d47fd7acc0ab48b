// Helpers shared by the tests: where the committed test data lives, and tensor comparisons with
// the fixture tolerance max|ours - ref| <= rel * max|ref|.
#pragma once

#include <gtest/gtest.h>
#include <sys/resource.h>

#include <Eigen/Core>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/tensor.h"

namespace gth::testing {

// tests/data/<relative> (GTH_TEST_DATA is set by CTest).
std::string DataPath(const std::string& relative);
// The repository root (GTH_SOURCE_DIR) and the folder of the built programs (GTH_BIN_DIR).
std::string SourcePath(const std::string& relative);
std::string BinPath(const std::string& program);

// A tensor of independent N(0, scale^2) entries from a seeded generator (reproducible).
Tensor RandomNormal(const Shape& shape, uint32_t seed, float scale = 1.0f);

// gtest assertion: shapes equal and max|ours-ref| <= rel * max|ref|.
::testing::AssertionResult TensorNear(const Tensor& ours, const Tensor& ref, double rel);

// gtest assertion: fn() throws gth::Error whose message is one line containing every needle.
::testing::AssertionResult ThrowsWith(const std::function<void()>& fn, const std::vector<std::string>& needles);

// Random vectors drawn in a fixed order, the last coordinate first. Several d(rng) calls in one
// function call's arguments are evaluated in an unspecified order (GCC right to left, the order
// these tests' scenes were made with; clang left to right), so the same seed gave each compiler
// another scene. Each argument is a callable returning one coordinate.
template <typename X, typename Y, typename Z>
Eigen::Vector3d Draw3(X x, Y y, Z z) {
  const double vz = z(), vy = y(), vx = x();
  return Eigen::Vector3d(vx, vy, vz);
}
template <typename X, typename Y>
Eigen::Vector2d Draw2(X x, Y y) {
  const double vy = y(), vx = x();
  return Eigen::Vector2d(vx, vy);
}

// Factor for the tests' time limits: GTH_TEST_TIME_SCALE, else 1 (the sanitizer builds, several
// times slower at start-up, set it: tools/sanitize.sh).
double TimeScale();

// Runs a shell command, returns its exit status; stdout+stderr captured into *output if given.
int RunCommand(const std::string& command, std::string* output = nullptr);

// A file system of its own for the full-disk tests: a tmpfs of `bytes` mounted at `dir` (created),
// in a mount namespace that the calling thread enters on first use, so that no other process sees
// it and it goes with the test process; the programs this thread starts see it. Needs
// CAP_SYS_ADMIN: where the environment refuses a mount, ok() is false and why() says what failed
// (for a GTEST_SKIP). Use it from the test's main thread.
class SmallDisk {
 public:
  SmallDisk(const std::filesystem::path& dir, int64_t bytes);
  ~SmallDisk();
  SmallDisk(const SmallDisk&) = delete;
  SmallDisk& operator=(const SmallDisk&) = delete;
  bool ok() const { return why_.empty(); }
  const std::string& why() const { return why_; }
  const std::filesystem::path& path() const { return dir_; }
  // Takes every free byte with a file of its own (the disk filling up under a running program);
  // Free() removes it.
  void Fill();
  void Free();

 private:
  std::filesystem::path dir_;
  std::string why_;
};

// This process's soft file-size limit (RLIMIT_FSIZE), which the programs it starts inherit, for
// the object's lifetime. A write over it raises SIGXFSZ, which the programs ignore themselves
// (core/interrupt.h) so that it fails with EFBIG; a test that writes over it in its own process
// ignores SIGXFSZ first.
class FileSizeLimit {
 public:
  explicit FileSizeLimit(int64_t bytes);
  ~FileSizeLimit();
  FileSizeLimit(const FileSizeLimit&) = delete;
  FileSizeLimit& operator=(const FileSizeLimit&) = delete;

 private:
  rlimit saved_;
};

// Renders `url` in Debian's headless Chromium at width x height: a screenshot into `png` and, in
// *dom, the document after its scripts ran; the screenshot's wall time (Chromium's start
// included) in *screenshot_seconds when given. Returns false (and renders nothing) when no
// chromium is installed; a failing render is a test failure.
bool RenderInChromium(const std::string& url, const std::string& png, std::string* dom, int width = 900,
                      int height = 700, double* screenshot_seconds = nullptr);

}  // namespace gth::testing
