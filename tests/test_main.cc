// Test main: every test starts from the same random seed and one fixed thread count, so tests
// are deterministic whatever order they run in. A program whose tests all passed but some were
// skipped (GTEST_SKIP) exits with kSkipExitCode, which CTest reports as "Skipped" (the
// SKIP_RETURN_CODE of gth_add_test) instead of a silent pass; a failure still exits 1.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>

#include "core/log.h"
#include "core/parallel.h"

namespace {
class SeedListener : public ::testing::EmptyTestEventListener {
  void OnTestStart(const ::testing::TestInfo&) override { std::srand(0); }
};
}  // namespace

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ::testing::UnitTest::GetInstance()->listeners().Append(new SeedListener);
  gth::SetNumThreads(2);
  gth::SetLogLevel(gth::LogLevel::kWarning);
  const int rc = RUN_ALL_TESTS();
  constexpr int kSkipExitCode = 77;
  const int skipped = ::testing::UnitTest::GetInstance()->skipped_test_count();
  if (rc == 0 && skipped > 0) {
    std::printf("gth-test: %d test(s) skipped (see [  SKIPPED ] above)\n", skipped);
    return kSkipExitCode;
  }
  return rc;
}
