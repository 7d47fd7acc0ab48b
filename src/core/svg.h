// Small self-contained SVG charts for the HTML reports (no external assets): line/scatter plots,
// bar charts, histograms and heat maps. Output is a standalone <svg> element string.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace gth::svg {

struct Series {
  std::string label;
  std::vector<double> x, y;
  std::string color;     // empty: from the default palette
  bool line = true;      // connect points
  bool markers = false;  // draw a dot per point
  double marker_radius = 3;
  // Optional text per point (drawn next to the marker), e.g. frame numbers.
  std::vector<std::string> point_labels;

  // A series with its style and no points yet.
  static Series Styled(std::string label, std::string color, bool line, bool markers, double marker_radius = 3) {
    Series s;
    s.label = std::move(label);
    s.color = std::move(color);
    s.line = line;
    s.markers = markers;
    s.marker_radius = marker_radius;
    return s;
  }
};

struct PlotOptions {
  int width = 640;
  int height = 400;
  std::string title, x_label, y_label;
  std::optional<double> x_min, x_max, y_min, y_max;
  bool equal_aspect = false;  // same scale on both axes (maps, trajectories)
};

std::string LinePlot(const std::vector<Series>& series, const PlotOptions& options);

// One group of bars per category; one bar per series within a group (values[series][category]).
std::string BarChart(const std::vector<std::string>& categories, const std::vector<std::string>& series_labels,
                     const std::vector<std::vector<double>>& values, const PlotOptions& options);

std::string Histogram(const std::vector<double>& values, int bins, const PlotOptions& options);

// values[row][col], one rectangle a cell (with its value as a tooltip), coloured by HeatColour
// over their range (or [y_min, y_max] when set); optional row/column tick labels.
std::string Heatmap(const std::vector<std::vector<double>>& values, const PlotOptions& options,
                    const std::vector<std::string>& labels = {});

// The same chart of a rows x rows matrix too large for a rectangle a cell: `href` (a data: URL)
// is an image of it coloured by HeatColour over [options.y_min, options.y_max] (both set).
std::string HeatmapOfImage(const std::string& href, size_t rows, const PlotOptions& options,
                           const std::vector<std::string>& labels = {});

// A heat map's colour (R, G, B) of v in [lo, hi]: dark blue (low) to yellow (high).
std::array<uint8_t, 3> HeatColour(double v, double lo, double hi);

// Escapes &, <, >, " for text and attributes.
std::string Escape(const std::string& text);

}  // namespace gth::svg
