#include "test_util.h"

#include <fcntl.h>
#include <sched.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>

#include "core/check.h"

namespace gth::testing {

namespace {
std::string EnvOr(const char* name, const std::string& fallback) {
  const char* v = std::getenv(name);
  return v && *v ? std::string(v) : fallback;
}
}  // namespace

std::string DataPath(const std::string& relative) {
  return EnvOr("GTH_TEST_DATA", "tests/data") + "/" + relative;
}

std::string SourcePath(const std::string& relative) {
  return EnvOr("GTH_SOURCE_DIR", ".") + "/" + relative;
}

std::string BinPath(const std::string& program) {
  return EnvOr("GTH_BIN_DIR", "build/bin") + "/" + program;
}

Tensor RandomNormal(const Shape& shape, uint32_t seed, float scale) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> n(0.0f, scale);
  Tensor t = Tensor::Empty(shape);
  for (int64_t i = 0; i < t.numel(); ++i) t[i] = n(rng);
  return t;
}

::testing::AssertionResult ThrowsWith(const std::function<void()>& fn, const std::vector<std::string>& needles) {
  try {
    fn();
  } catch (const gth::Error& e) {
    const std::string what = e.what();
    if (what.find('\n') != std::string::npos) {
      return ::testing::AssertionFailure() << "message has several lines: " << what;
    }
    for (const std::string& n : needles) {
      if (what.find(n) == std::string::npos) {
        return ::testing::AssertionFailure() << "message '" << what << "' lacks '" << n << "'";
      }
    }
    return ::testing::AssertionSuccess() << what;
  } catch (const std::exception& e) {
    return ::testing::AssertionFailure() << "threw a non-gth exception: " << e.what();
  }
  return ::testing::AssertionFailure() << "did not throw";
}

::testing::AssertionResult TensorNear(const Tensor& ours, const Tensor& ref, double rel) {
  if (ours.shape() != ref.shape()) {
    return ::testing::AssertionFailure() << "shape " << ShapeToString(ours.shape()) << " vs ref "
                                         << ShapeToString(ref.shape());
  }
  Difference d = Compare(ours, ref);
  if (d.max_abs_diff <= rel * d.max_abs_ref) {
    return ::testing::AssertionSuccess() << "max|diff| " << d.max_abs_diff << ", max|ref| "
                                         << d.max_abs_ref;
  }
  return ::testing::AssertionFailure() << "max|diff| " << d.max_abs_diff << " > " << rel
                                       << " * max|ref| " << d.max_abs_ref << " (relative "
                                       << d.relative() << ")";
}

double TimeScale() {
  const char* v = std::getenv("GTH_TEST_TIME_SCALE");
  const double scale = v ? std::atof(v) : 1.0;
  return scale > 0 ? scale : 1.0;
}

int RunCommand(const std::string& command, std::string* output) {
  std::FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return -1;
  std::string text;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof(buf), pipe)) > 0) text.append(buf, n);
  int status = ::pclose(pipe);
  if (output) *output = text;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

namespace {

// Enters a mount namespace of the calling thread's own, once: "" or what failed.
const std::string& PrivateMounts() {
  static const std::string why = []() -> std::string {
    if (::unshare(CLONE_NEWNS) != 0)
      return std::string("unshare(CLONE_NEWNS): ") + std::strerror(errno);
    // Private, so that nothing mounted here propagates back to the namespace the test started in.
    if (::mount("none", "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0)
      return std::string("making / private: ") + std::strerror(errno);
    return "";
  }();
  return why;
}

}  // namespace

SmallDisk::SmallDisk(const std::filesystem::path& dir, int64_t bytes) : dir_(dir) {
  std::filesystem::create_directories(dir_);
  why_ = PrivateMounts();
  const std::string options = "size=" + std::to_string(bytes);
  if (why_.empty() &&
      ::mount("tmpfs", dir_.c_str(), "tmpfs", MS_NOSUID | MS_NODEV, options.c_str()) != 0)
    why_ = "mount -t tmpfs: " + std::string(std::strerror(errno));
  if (!why_.empty())
    why_ = "no small file system of the test's own (" + why_ +
           "; needs root where mounts are allowed)";
}

SmallDisk::~SmallDisk() {
  if (ok()) ::umount2(dir_.c_str(), MNT_DETACH);
}

void SmallDisk::Fill() {
  const std::string filler = (dir_ / "filler").string();
  const int fd = ::open(filler.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  ASSERT_GE(fd, 0) << filler << ": " << std::strerror(errno);
  const std::string block(1 << 16, 'x');
  while (::write(fd, block.data(), block.size()) > 0) {
  }
  EXPECT_EQ(errno, ENOSPC) << filler;
  ::close(fd);
}

void SmallDisk::Free() {
  std::error_code ec;
  std::filesystem::remove(dir_ / "filler", ec);
}

FileSizeLimit::FileSizeLimit(int64_t bytes) {
  ::getrlimit(RLIMIT_FSIZE, &saved_);
  rlimit limit = saved_;
  limit.rlim_cur = static_cast<rlim_t>(bytes);
  EXPECT_EQ(::setrlimit(RLIMIT_FSIZE, &limit), 0) << std::strerror(errno);
}

FileSizeLimit::~FileSizeLimit() { ::setrlimit(RLIMIT_FSIZE, &saved_); }

bool RenderInChromium(const std::string& url, const std::string& png, std::string* dom, int width, int height,
                      double* screenshot_seconds) {
  std::string chromium;
  for (const char* p : {"/usr/bin/chromium", "chromium", "chromium-browser"})
    if (RunCommand(std::string(p) + " --version > /dev/null 2>&1") == 0) {
      chromium = p;
      break;
    }
  if (chromium.empty()) return false;
  // A profile of its own (removed with the screenshot's folder), no sandbox (tests may run as
  // root), software rendering.
  const std::string profile = png + ".profile";
  const std::string flags = " --headless --no-sandbox --disable-gpu --hide-scrollbars --window-size=" +
                            std::to_string(width) + "," + std::to_string(height) + " --user-data-dir=" + profile;
  std::string out;
  const auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(RunCommand(chromium + flags + " --screenshot=" + png + " '" + url + "'", &out), 0) << out;
  if (screenshot_seconds)
    *screenshot_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(RunCommand(chromium + flags + " --dump-dom '" + url + "' 2> /dev/null", dom), 0);
  RunCommand("rm -rf '" + profile + "'");
  return true;
}

}  // namespace gth::testing
