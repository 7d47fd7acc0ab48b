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

// Both forms of a heat map share the colour scale: a cell's rectangle has the colour an image of
// the same matrix would give its pixel.
TEST(Heatmap, CellsAndTheImageFormShareTheColours) {
  EXPECT_EQ(HeatColour(0, 0, 1), (std::array<uint8_t, 3>{68, 1, 84}));
  EXPECT_EQ(HeatColour(1, 0, 1), (std::array<uint8_t, 3>{253, 231, 37}));
  EXPECT_EQ(HeatColour(5, 2, 2), HeatColour(0, 0, 1));  // an empty range: the low end
  PlotOptions o;
  o.y_min = 0;
  o.y_max = 1;
  const std::string cells = Heatmap({{0, 1}, {1, 0}}, o);
  EXPECT_NE(cells.find("fill=\"#fde725\"><title>0,1: 1</title>"), std::string::npos) << cells;
  const std::string image = HeatmapOfImage("data:image/png;base64,AAAA", 2, o, {"0", "1"});
  EXPECT_NE(image.find("href=\"data:image/png;base64,AAAA\""), std::string::npos) << image;
  EXPECT_EQ(image.find("<title>"), std::string::npos);
  EXPECT_NE(image.find(">1</text>"), std::string::npos);  // the tick labels
}

}  // namespace
}  // namespace gth::svg
