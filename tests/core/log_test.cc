#include "core/log.h"

#include <gtest/gtest.h>

namespace gth {
namespace {

Notice Frame(const std::string& kind, int f) {
  return {kind, "frame " + std::to_string(f), "frame " + std::to_string(f) + ": " + kind};
}

TEST(GroupByKind, KeepsTheOrderOfFirstAppearance) {
  const std::vector<std::vector<Notice>> groups = GroupByKind(
      {Frame("b", 0), Frame("a", 1), Frame("b", 2), {"one-off", "", "one-off"}, Frame("a", 3)});
  ASSERT_EQ(groups.size(), 3u);
  EXPECT_EQ(groups[0][0].kind, "b");
  ASSERT_EQ(groups[0].size(), 2u);
  EXPECT_EQ(groups[0][1].subject, "frame 2");
  EXPECT_EQ(groups[1].size(), 2u);
  EXPECT_EQ(groups[2][0].text, "one-off");
}

TEST(GroupLine, ALoneNoticeIsItsTextManyAreOneLine) {
  EXPECT_EQ(GroupLine({Frame("frames that are odd", 7)}, "report.json"),
            "frame 7: frames that are odd");
  std::vector<Notice> two{Frame("frames that are odd", 1), Frame("frames that are odd", 3)};
  EXPECT_EQ(GroupLine(two, "report.json"),
            "frames that are odd: 2 (frame 1, frame 3), each in report.json");
  std::vector<Notice> many;
  for (int f = 0; f < 1000; ++f) many.push_back(Frame("frames that are odd", f));
  EXPECT_EQ(GroupLine(many, "report.json"),
            "frames that are odd: 1000 (frame 0, frame 1, frame 2, frame 3, frame 4, ...), each in "
            "report.json");
  // The same one-off warning twice.
  EXPECT_EQ(GroupLine({{"disk is slow", "", "disk is slow"}, {"disk is slow", "", "disk is slow"}},
                      "the log"),
            "disk is slow: 2 times, each in the log");
}

}  // namespace
}  // namespace gth
