#include "core/utf8.h"

#include <gtest/gtest.h>

namespace gth {
namespace {

TEST(Utf8, ValidSequencesAndTheClassicInvalidOnes) {
  EXPECT_TRUE(IsValidUtf8(""));
  EXPECT_TRUE(IsValidUtf8("img_001.png"));
  EXPECT_TRUE(IsValidUtf8("caf\xC3\xA9 \xE6\x97\xA5\xE6\x9C\xAC \xF0\x9F\x93\xB7.jpg"));  // é, 日本, 📷
  EXPECT_FALSE(IsValidUtf8("caf\xE9.png"));     // Latin-1 é
  EXPECT_FALSE(IsValidUtf8("\xC0\xAF"));        // overlong '/'
  EXPECT_FALSE(IsValidUtf8("\xED\xA0\x80"));    // UTF-16 surrogate
  EXPECT_FALSE(IsValidUtf8("\xF4\x90\x80\x80"));  // above U+10FFFF
  EXPECT_FALSE(IsValidUtf8("\xE6\x97"));        // truncated
  EXPECT_EQ(EscapeInvalidUtf8("caf\xE9.png"), "caf\\xE9.png");
  EXPECT_EQ(EscapeInvalidUtf8("caf\xC3\xA9"), "caf\xC3\xA9");
  EXPECT_EQ(EscapeInvalidUtf8("\xE6\x97x"), "\\xE6\\x97x");
}

}  // namespace
}  // namespace gth
