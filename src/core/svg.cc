#include "core/svg.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <sstream>

#include "core/check.h"

namespace gth::svg {

namespace {

const char* kPalette[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"};
constexpr int kLeft = 64, kRight = 16, kTop = 32, kBottom = 48;

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.2f", v);
  return buf;
}

// Tick label text with a precision suited to the axis span.
std::string TickText(double v, double span) {
  char buf[32];
  if (span >= 100 || (std::fabs(v) >= 1000 && span >= 10)) std::snprintf(buf, sizeof(buf), "%.0f", v);
  else if (span >= 1) std::snprintf(buf, sizeof(buf), "%.2g", v);
  else std::snprintf(buf, sizeof(buf), "%.3g", v);
  if (std::fabs(v) < span * 1e-9) return "0";
  return buf;
}

// "Nice" tick step for a range.
double NiceStep(double span, int target) {
  if (!(span > 0)) return 1;
  const double raw = span / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / mag;
  return (f < 1.5 ? 1 : f < 3 ? 2 : f < 7 ? 5 : 10) * mag;
}

struct Frame {
  double x0, x1, y0, y1;
  int w, h;
  double X(double x) const { return kLeft + (x - x0) / (x1 - x0) * (w - kLeft - kRight); }
  double Y(double y) const { return h - kBottom - (y - y0) / (y1 - y0) * (h - kTop - kBottom); }
};

void Header(std::ostringstream& s, const PlotOptions& o) {
  s << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << o.width << "\" height=\"" << o.height
    << "\" viewBox=\"0 0 " << o.width << " " << o.height << "\" font-family=\"sans-serif\" font-size=\"11\">"
    << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>";
  if (!o.title.empty())
    s << "<text x=\"" << o.width / 2 << "\" y=\"18\" text-anchor=\"middle\" font-size=\"13\" font-weight=\"bold\">"
      << Escape(o.title) << "</text>";
}

void Axes(std::ostringstream& s, const Frame& f, const PlotOptions& o, bool x_ticks) {
  s << "<rect x=\"" << kLeft << "\" y=\"" << kTop << "\" width=\"" << f.w - kLeft - kRight << "\" height=\""
    << f.h - kTop - kBottom << "\" fill=\"none\" stroke=\"#444\"/>";
  const double ys = NiceStep(f.y1 - f.y0, 5);
  for (double v = std::ceil(f.y0 / ys) * ys; v <= f.y1 + ys * 1e-9; v += ys) {
    s << "<line x1=\"" << kLeft << "\" x2=\"" << f.w - kRight << "\" y1=\"" << Num(f.Y(v)) << "\" y2=\""
      << Num(f.Y(v)) << "\" stroke=\"#ddd\"/>"
      << "<text x=\"" << kLeft - 4 << "\" y=\"" << Num(f.Y(v) + 4) << "\" text-anchor=\"end\">"
      << TickText(v, f.y1 - f.y0) << "</text>";
  }
  if (x_ticks) {
    const double xs = NiceStep(f.x1 - f.x0, 8);
    for (double v = std::ceil(f.x0 / xs) * xs; v <= f.x1 + xs * 1e-9; v += xs)
      s << "<line x1=\"" << Num(f.X(v)) << "\" x2=\"" << Num(f.X(v)) << "\" y1=\"" << kTop << "\" y2=\""
        << f.h - kBottom << "\" stroke=\"#eee\"/>"
        << "<text x=\"" << Num(f.X(v)) << "\" y=\"" << f.h - kBottom + 14 << "\" text-anchor=\"middle\">"
        << TickText(v, f.x1 - f.x0) << "</text>";
  }
  if (!o.x_label.empty())
    s << "<text x=\"" << (kLeft + f.w - kRight) / 2 << "\" y=\"" << f.h - 10 << "\" text-anchor=\"middle\">"
      << Escape(o.x_label) << "</text>";
  if (!o.y_label.empty())
    s << "<text transform=\"translate(14," << (kTop + f.h - kBottom) / 2
      << ") rotate(-90)\" text-anchor=\"middle\">" << Escape(o.y_label) << "</text>";
}

void Legend(std::ostringstream& s, const std::vector<std::string>& labels, const std::vector<std::string>& colors,
            int width) {
  int x = kLeft + 8, y = kTop + 14;
  for (size_t i = 0; i < labels.size(); ++i) {
    if (labels[i].empty()) continue;
    s << "<rect x=\"" << x << "\" y=\"" << y - 9 << "\" width=\"10\" height=\"10\" fill=\"" << colors[i] << "\"/>"
      << "<text x=\"" << x + 14 << "\" y=\"" << y << "\">" << Escape(labels[i]) << "</text>";
    y += 14;
  }
  (void)width;
}

void Range(const std::vector<double>& v, double* lo, double* hi) {
  for (double x : v)
    if (std::isfinite(x)) {
      *lo = std::min(*lo, x);
      *hi = std::max(*hi, x);
    }
}

void Pad(double* lo, double* hi) {
  if (!(*lo <= *hi)) {
    *lo = 0;
    *hi = 1;
  }
  if (*hi - *lo < 1e-12) {
    *lo -= 0.5;
    *hi += 0.5;
  }
}

}  // namespace

std::string Escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string LinePlot(const std::vector<Series>& series, const PlotOptions& o) {
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const Series& sr : series) {
    Range(sr.x, &x0, &x1);
    Range(sr.y, &y0, &y1);
  }
  Pad(&x0, &x1);
  Pad(&y0, &y1);
  const double px = (x1 - x0) * 0.04, py = (y1 - y0) * 0.06;
  Frame f{o.x_min.value_or(x0 - px), o.x_max.value_or(x1 + px), o.y_min.value_or(y0 - py), o.y_max.value_or(y1 + py),
          o.width, o.height};
  if (o.equal_aspect) {
    // Widen one axis so a unit has the same length on both.
    const double sx = (f.x1 - f.x0) / (o.width - kLeft - kRight), sy = (f.y1 - f.y0) / (o.height - kTop - kBottom);
    if (sx > sy) {
      const double c = (f.y0 + f.y1) / 2, half = sx * (o.height - kTop - kBottom) / 2;
      f.y0 = c - half;
      f.y1 = c + half;
    } else {
      const double c = (f.x0 + f.x1) / 2, half = sy * (o.width - kLeft - kRight) / 2;
      f.x0 = c - half;
      f.x1 = c + half;
    }
  }
  std::ostringstream s;
  Header(s, o);
  Axes(s, f, o, true);
  std::vector<std::string> labels, colors;
  for (size_t i = 0; i < series.size(); ++i) {
    const Series& sr = series[i];
    const std::string color = sr.color.empty() ? kPalette[i % 8] : sr.color;
    labels.push_back(sr.label);
    colors.push_back(color);
    if (sr.line && sr.x.size() > 1) {
      s << "<polyline fill=\"none\" stroke=\"" << color << "\" stroke-width=\"1.5\" points=\"";
      for (size_t k = 0; k < sr.x.size(); ++k)
        if (std::isfinite(sr.x[k]) && std::isfinite(sr.y[k])) s << Num(f.X(sr.x[k])) << "," << Num(f.Y(sr.y[k])) << " ";
      s << "\"/>";
    }
    if (sr.markers || !sr.line)
      for (size_t k = 0; k < sr.x.size(); ++k) {
        if (!std::isfinite(sr.x[k]) || !std::isfinite(sr.y[k])) continue;
        s << "<circle cx=\"" << Num(f.X(sr.x[k])) << "\" cy=\"" << Num(f.Y(sr.y[k])) << "\" r=\"" << sr.marker_radius
          << "\" fill=\"" << color << "\"/>";
        if (k < sr.point_labels.size() && !sr.point_labels[k].empty())
          s << "<text x=\"" << Num(f.X(sr.x[k]) + 5) << "\" y=\"" << Num(f.Y(sr.y[k]) - 4) << "\" font-size=\"9\">"
            << Escape(sr.point_labels[k]) << "</text>";
      }
  }
  Legend(s, labels, colors, o.width);
  s << "</svg>";
  return s.str();
}

std::string BarChart(const std::vector<std::string>& categories, const std::vector<std::string>& series_labels,
                     const std::vector<std::vector<double>>& values, const PlotOptions& o) {
  double y0 = 0, y1 = 0;
  for (const auto& v : values) Range(v, &y0, &y1);
  Frame f{0, static_cast<double>(std::max<size_t>(1, categories.size())), 0, o.y_max.value_or(y1 > 0 ? y1 * 1.1 : 1),
          o.width, o.height};
  std::ostringstream s;
  Header(s, o);
  Axes(s, f, o, false);
  const size_t ns = std::max<size_t>(1, values.size());
  std::vector<std::string> colors;
  for (size_t si = 0; si < values.size(); ++si) colors.push_back(kPalette[si % 8]);
  for (size_t c = 0; c < categories.size(); ++c) {
    const double gx = f.X(c + 0.1), gw = f.X(c + 0.9) - gx, bw = gw / ns;
    for (size_t si = 0; si < values.size(); ++si) {
      if (c >= values[si].size() || !std::isfinite(values[si][c])) continue;
      const double v = values[si][c];
      s << "<rect x=\"" << Num(gx + si * bw) << "\" y=\"" << Num(f.Y(v)) << "\" width=\"" << Num(bw * 0.92)
        << "\" height=\"" << Num(f.Y(0) - f.Y(v)) << "\" fill=\"" << colors[si] << "\"><title>"
        << Escape(categories[c]) << ": " << v << "</title></rect>";
    }
    s << "<text x=\"" << Num(f.X(c + 0.5)) << "\" y=\"" << o.height - kBottom + 14 << "\" text-anchor=\"middle\">"
      << Escape(categories[c]) << "</text>";
  }
  Legend(s, series_labels, colors, o.width);
  s << "</svg>";
  return s.str();
}

std::string Histogram(const std::vector<double>& values, int bins, const PlotOptions& o) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  Range(values, &lo, &hi);
  Pad(&lo, &hi);
  lo = o.x_min.value_or(lo);
  hi = o.x_max.value_or(hi);
  bins = std::max(1, bins);
  std::vector<double> counts(bins, 0);
  for (double v : values) {
    if (!std::isfinite(v) || v < lo || v > hi) continue;
    const int b = std::min(bins - 1, static_cast<int>((v - lo) / (hi - lo) * bins));
    counts[b] += 1;
  }
  const double cmax = *std::max_element(counts.begin(), counts.end());
  Frame f{lo, hi, 0, cmax > 0 ? cmax * 1.1 : 1, o.width, o.height};
  std::ostringstream s;
  Header(s, o);
  Axes(s, f, o, true);
  const double bw = (hi - lo) / bins;
  for (int b = 0; b < bins; ++b) {
    const double x = f.X(lo + b * bw), w = f.X(lo + (b + 1) * bw) - x;
    s << "<rect x=\"" << Num(x) << "\" y=\"" << Num(f.Y(counts[b])) << "\" width=\"" << Num(std::max(0.5, w - 1))
      << "\" height=\"" << Num(f.Y(0) - f.Y(counts[b])) << "\" fill=\"" << kPalette[0] << "\"/>";
  }
  s << "</svg>";
  return s.str();
}

std::array<uint8_t, 3> HeatColour(double v, double lo, double hi) {
  // Dark blue -> yellow (viridis-like endpoints), linear in value.
  const double t = hi > lo ? std::clamp((v - lo) / (hi - lo), 0.0, 1.0) : 0.0;
  return {static_cast<uint8_t>(68 + t * (253 - 68)), static_cast<uint8_t>(1 + t * (231 - 1)),
          static_cast<uint8_t>(84 + t * (37 - 84))};
}

namespace {

std::string HexColour(const std::array<uint8_t, 3>& c) {
  char buf[8];
  std::snprintf(buf, sizeof(buf), "#%02x%02x%02x", c[0], c[1], c[2]);
  return buf;
}

// A heat map of a rows x rows matrix over [lo, hi]: the title, the cells (`cells` draws them in
// a square of `size` pixels at (kLeft, kTop)), the tick labels and the colour bar.
std::string HeatmapChart(size_t rows, double lo, double hi, const PlotOptions& o,
                         const std::vector<std::string>& labels,
                         const std::function<void(std::ostringstream&, int size)>& cells) {
  std::ostringstream s;
  Header(s, o);
  const int size = std::min(o.width - kLeft - kRight - 60, o.height - kTop - kBottom);
  const double cell = rows ? static_cast<double>(size) / rows : 0;
  cells(s, size);
  const size_t step = std::max<size_t>(1, rows / 12);
  for (size_t i = 0; i < rows && i < labels.size(); i += step) {
    s << "<text x=\"" << kLeft - 4 << "\" y=\"" << Num(kTop + (i + 0.5) * cell + 4) << "\" text-anchor=\"end\" font-size=\"9\">"
      << Escape(labels[i]) << "</text>";
    s << "<text x=\"" << Num(kLeft + (i + 0.5) * cell) << "\" y=\"" << Num(kTop + size + 12)
      << "\" text-anchor=\"middle\" font-size=\"9\">" << Escape(labels[i]) << "</text>";
  }
  // Colour bar.
  const int bx = kLeft + size + 16;
  for (int k = 0; k < 50; ++k)
    s << "<rect x=\"" << bx << "\" y=\"" << Num(kTop + size * (1 - (k + 1) / 50.0)) << "\" width=\"12\" height=\""
      << Num(size / 50.0 + 0.5) << "\" fill=\"" << HexColour(HeatColour(lo + (hi - lo) * (k + 0.5) / 50, lo, hi))
      << "\"/>";
  s << "<text x=\"" << bx + 16 << "\" y=\"" << kTop + 8 << "\">" << TickText(hi, hi - lo) << "</text>"
    << "<text x=\"" << bx + 16 << "\" y=\"" << kTop + size << "\">" << TickText(lo, hi - lo) << "</text>";
  if (!o.x_label.empty())
    s << "<text x=\"" << kLeft + size / 2 << "\" y=\"" << o.height - 10 << "\" text-anchor=\"middle\">"
      << Escape(o.x_label) << "</text>";
  s << "</svg>";
  return s.str();
}

}  // namespace

std::string Heatmap(const std::vector<std::vector<double>>& values, const PlotOptions& o,
                    const std::vector<std::string>& labels) {
  const size_t rows = values.size(), cols = rows ? values[0].size() : 0;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& r : values) Range(r, &lo, &hi);
  Pad(&lo, &hi);
  lo = o.y_min.value_or(lo);
  hi = o.y_max.value_or(hi);
  return HeatmapChart(std::max(rows, cols), lo, hi, o, labels, [&](std::ostringstream& s, int size) {
    const double cell = rows && cols ? static_cast<double>(size) / std::max(rows, cols) : 0;
    for (size_t i = 0; i < rows; ++i)
      for (size_t j = 0; j < cols; ++j)
        s << "<rect x=\"" << Num(kLeft + j * cell) << "\" y=\"" << Num(kTop + i * cell) << "\" width=\"" << Num(cell + 0.3)
          << "\" height=\"" << Num(cell + 0.3) << "\" fill=\"" << HexColour(HeatColour(values[i][j], lo, hi))
          << "\"><title>" << i << "," << j << ": " << values[i][j] << "</title></rect>";
  });
}

std::string HeatmapOfImage(const std::string& href, size_t rows, const PlotOptions& o,
                           const std::vector<std::string>& labels) {
  GTH_CHECK(o.y_min && o.y_max) << "a heat map drawn from an image needs its value range";
  return HeatmapChart(rows, *o.y_min, *o.y_max, o, labels, [&](std::ostringstream& s, int size) {
    s << "<image x=\"" << kLeft << "\" y=\"" << kTop << "\" width=\"" << size << "\" height=\"" << size
      << "\" preserveAspectRatio=\"none\" style=\"image-rendering:pixelated\" href=\"" << Escape(href) << "\"/>";
  });
}

}  // namespace gth::svg
