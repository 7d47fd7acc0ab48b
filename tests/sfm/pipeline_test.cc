// Pipeline checks that run before the compute.
#include "sfm/stages.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "core/check.h"
#include "core/fs.h"
#include "test_util.h"

namespace gth::sfm {
namespace {

TEST(CheckFreeDisk, RefusesWhatTheDiskCannotHoldAndNamesTheFolder) {
  TempDirectory tmp;
  const auto space = std::filesystem::space(tmp.path());
  EXPECT_NO_THROW(CheckFreeDisk(tmp.path().string(), 1 << 20, "the retained layers"));
  EXPECT_TRUE(testing::ThrowsWith(
      [&] { CheckFreeDisk(tmp.path().string(), static_cast<int64_t>(space.available), "the retained layers"); },
      {tmp.path().string() + ": the retained layers need about", "is free", "TMPDIR"}));
}

}  // namespace
}  // namespace gth::sfm
