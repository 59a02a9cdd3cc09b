#pragma once
/// Small charts for benchmark reports, drawn with OpenCV (inside plot.cc only; not in this header):
/// grouped bar charts with error bars (success per task and policy with its 95% interval) and line plots
/// with a legend (training loss curves), written as PNG.
///
///   BarChart chart;
///   chart.title = "success (success_once), 95% Wilson interval";
///   chart.groups = {"lift_cube", "push_t"};
///   chart.series = {{"bc (state)", {0.92, 0.40}, {0.85, 0.30}, {0.96, 0.51}}};
///   WritePng(RenderBarChart(chart), "results/quick/success.png");
///
/// Rendering is a pure function of its inputs (no fonts from the system: OpenCV's built-in Hershey font),
/// so the same chart gives the same pixels. Images are RGB, row-major, row 0 at the top. Thread-safe:
/// no shared state.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace difftop {

/// An 8-bit RGB image: width x height pixels, 3 bytes each, row-major, row 0 at the top.
struct RgbImage {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;
  std::array<uint8_t, 3> at(int x, int y) const {
    const std::size_t i = (static_cast<std::size_t>(y) * width + x) * 3;
    return {rgb[i], rgb[i + 1], rgb[i + 2]};
  }
};

/// Colour `index` of a fixed palette of 10 distinguishable colours (Tableau 10); wraps around.
std::array<uint8_t, 3> PlotColor(int index);

/// One bar per group, e.g. one policy's success on every task.
struct BarSeries {
  std::string label;  // legend entry
  /// Bar heights, one per group; NaN: no bar in that group (e.g. the cell failed).
  std::vector<double> values;
  /// Error bar ends per group (both empty: no error bars; a NaN end: none in that group).
  std::vector<double> lo, hi;
};

struct BarChart {
  std::string title;
  std::string y_label;
  std::vector<std::string> groups;  // categories along x (e.g. tasks)
  std::vector<BarSeries> series;    // bars within each group, in legend order
  double y_min = 0.0;               // axis range; values outside are clipped to it
  double y_max = 1.0;
};

struct LineSeries {
  std::string label;
  std::vector<double> x, y;  // same length; points with a non-finite y (or y <= 0 on a log axis) are gaps
};

struct LinePlot {
  std::string title;
  std::string x_label;
  std::string y_label;
  std::vector<LineSeries> series;
  bool log_y = false;  // log10 y axis with ticks at powers of ten
  /// Values the linear y axis spans whatever the data (e.g. {0, 1} for a rate); ignored on a log axis.
  std::vector<double> y_include;
};

/// The pixel rectangle of the data area (inside the axes): x in [left, right], y in [top, bottom].
struct PlotArea {
  int left = 0, top = 0, right = 0, bottom = 0;
};

/// Where one bar of a bar chart is drawn (pixels; y grows downwards).
struct BarGeometry {
  int series = 0, group = 0;
  int x0 = 0, x1 = 0;           // horizontal extent, x0 <= x1
  int y_value = 0, y_base = 0;  // top of the bar (the value) and its base (y_min)
  bool has_error_bar = false;
  int y_lo = 0, y_hi = 0;  // error bar ends (valid when has_error_bar)
};

/// About `max_ticks` "nice" tick values (multiples of 1, 2 or 5 x 10^k) within [lo, hi], ascending.
/// lo == hi gives {lo}. Throws std::invalid_argument unless lo <= hi are finite and max_ticks >= 1.
std::vector<double> NiceTicks(double lo, double hi, int max_ticks);

/// The data area and the bars of `chart` on a width x height image (what RenderBarChart draws).
/// Throws std::invalid_argument when a series' values (or non-empty lo / hi) do not have one entry per
/// group, when y_min >= y_max, or when the image is smaller than 200 x 150.
PlotArea BarChartArea(const BarChart& chart, int width, int height);
std::vector<BarGeometry> LayoutBars(const BarChart& chart, int width, int height);

/// Draws the chart: white background, axes with ticks and grid lines, one colour per series (PlotColor),
/// black error bars with caps, group labels under the axis (vertical when they do not fit), title and
/// a legend on the right. Same checks as LayoutBars.
RgbImage RenderBarChart(const BarChart& chart, int width = 960, int height = 480);
/// Draws the lines (one colour per series), axes with nice ticks (powers of ten when log_y), labels and
/// a legend. Series with no drawable point still get a legend entry. Throws std::invalid_argument when a
/// series' x and y differ in length.
RgbImage RenderLinePlot(const LinePlot& plot, int width = 960, int height = 480);

/// The panels laid out as rows (each row's images side by side from the left, rows top to bottom) on a
/// white image `width` wide and as tall as the rows' first images together. Throws std::invalid_argument
/// when a row is empty or wider than `width`, or when an image in a row is taller than the row's first.
RgbImage ComposePanels(const std::vector<std::vector<RgbImage>>& rows, int width);

/// Writes the image as PNG (directories must exist). Throws DataError if it cannot be written.
void WritePng(const RgbImage& image, const std::string& path);

}  // namespace difftop
