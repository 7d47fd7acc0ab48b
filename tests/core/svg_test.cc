#include "core/svg.h"

#include <gtest/gtest.h>

#include <regex>

namespace gth::svg {
namespace {

// Heights of the <rect> elements that carry a <title> (the bars).
std::vector<double> BarHeights(const std::string& svg) {
  std::vector<double> h;
  std::regex bar("<rect x=\"[^\"]+\" y=\"([^\"]+)\" width=\"[^\"]+\" height=\"([^\"]+)\" fill=\"[^\"]+\"><title>");
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), bar); it != std::sregex_iterator(); ++it)
    h.push_back(std::stod((*it)[2]));
  return h;
}

TEST(BarChart, BarsAreProportionalAndInsideThePlot) {
  PlotOptions o;
  o.height = 300;
  const std::string s = BarChart({"a", "b"}, {"seconds"}, {{1.0, 3.0}}, o);
  std::vector<double> h = BarHeights(s);
  ASSERT_EQ(h.size(), 2u);
  EXPECT_NEAR(h[1] / h[0], 3.0, 0.02);
  EXPECT_LT(h[1], 300 - 32 - 48);  // plot area: height minus top and bottom margins
  EXPECT_NE(s.find("<svg"), std::string::npos);
  EXPECT_NE(s.find("</svg>"), std::string::npos);
}

TEST(LinePlot, EscapesTextAndDrawsEverySeries) {
  Series a = Series::Styled("a<b", "", true, false);
  a.x = {0, 1, 2};
  a.y = {0, 1, 4};
  Series b = Series::Styled("c", "", false, true);
  b.x = {0, 1};
  b.y = {1, 1};
  const std::string s = LinePlot({a, b}, {});
  EXPECT_NE(s.find("a&lt;b"), std::string::npos);
  EXPECT_EQ(s.find("a<b"), std::string::npos);
  EXPECT_NE(s.find("<polyline"), std::string::npos);
  EXPECT_EQ(std::count(s.begin(), s.end(), '\n'), 0);  // one element string
  size_t circles = 0;
  for (size_t p = s.find("<circle"); p != std::string::npos; p = s.find("<circle", p + 1)) ++circles;
  EXPECT_EQ(circles, 2u);
}

TEST(Histogram, CountsFallInTheirBins) {
  const std::string s = Histogram({0.1, 0.2, 0.9, 0.95, 0.97}, 2, {});
  std::regex rect("<rect x=\"[^\"]+\" y=\"[^\"]+\" width=\"[^\"]+\" height=\"([^\"]+)\" fill=\"#1f77b4\"/>");
  std::vector<double> h;
  for (auto it = std::sregex_iterator(s.begin(), s.end(), rect); it != std::sregex_iterator(); ++it)
    h.push_back(std::stod((*it)[1]));
  ASSERT_EQ(h.size(), 2u);
  EXPECT_NEAR(h[1] / h[0], 1.5, 0.02);
}

}  // namespace
}  // namespace gth::svg
