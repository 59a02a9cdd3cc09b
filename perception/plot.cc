#include "perception/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "core/atomic_file.h"
#include "core/errors.h"

namespace difftop {
namespace {

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr double kFontScale = 0.45;
constexpr double kTitleScale = 0.55;
constexpr int kSwatch = 14;  // legend colour box, pixels

const cv::Scalar kBlack(0, 0, 0), kGrey(120, 120, 120), kGrid(228, 228, 228), kWhite(255, 255, 255);

cv::Scalar ToScalar(const std::array<uint8_t, 3>& c) { return cv::Scalar(c[0], c[1], c[2]); }

cv::Size TextSize(const std::string& text, double scale = kFontScale) {
  int baseline = 0;
  return cv::getTextSize(text, kFont, scale, 1, &baseline);
}

// Text with its top-left corner at (x, y).
void PutText(cv::Mat* img, const std::string& text, int x, int y, double scale = kFontScale,
             const cv::Scalar& color = kBlack) {
  const cv::Size s = TextSize(text, scale);
  cv::putText(*img, text, cv::Point(x, y + s.height), kFont, scale, color, 1, cv::LINE_AA);
}

// Text rotated by 90 degrees (reading bottom to top) with its top-left corner at (x, y).
void PutVerticalText(cv::Mat* img, const std::string& text, int x, int y) {
  const cv::Size s = TextSize(text);
  cv::Mat strip(s.height + 6, s.width + 2, CV_8UC3, kWhite);
  PutText(&strip, text, 1, 1);
  cv::Mat rotated;
  cv::rotate(strip, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
  const cv::Rect dst = cv::Rect(x, y, rotated.cols, rotated.rows) & cv::Rect(0, 0, img->cols, img->rows);
  if (dst.empty()) return;
  cv::Mat roi = (*img)(dst);
  cv::min(roi, rotated(cv::Rect(0, 0, dst.width, dst.height)), roi);  // dark text over the background
}

std::string FormatTick(double v, double step) {
  const int digits = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, std::abs(v) < 1e-12 * step ? 0.0 : v);
  return buf;
}

std::string FormatPowerOfTen(int k) {
  if (k >= 0 && k <= 4) return FormatTick(std::pow(10.0, k), 1.0);
  if (k < 0 && k >= -3) return FormatTick(std::pow(10.0, k), std::pow(10.0, k));
  return "1e" + std::to_string(k);
}

int LegendWidth(const std::vector<std::string>& labels) {
  int w = 0;
  for (const std::string& l : labels) w = std::max(w, TextSize(l).width);
  return labels.empty() ? 0 : w + kSwatch + 24;
}

void DrawLegend(cv::Mat* img, const std::vector<std::string>& labels, int x, int y, bool lines) {
  const int row = kSwatch + 8;
  for (std::size_t i = 0; i < labels.size(); ++i) {
    const int yy = y + static_cast<int>(i) * row;
    const cv::Scalar c = ToScalar(PlotColor(static_cast<int>(i)));
    if (lines) {
      cv::line(*img, {x, yy + kSwatch / 2}, {x + kSwatch, yy + kSwatch / 2}, c, 2, cv::LINE_AA);
    } else {
      cv::rectangle(*img, cv::Rect(x, yy, kSwatch, kSwatch), c, cv::FILLED);
    }
    PutText(img, labels[i], x + kSwatch + 6, yy + (kSwatch - TextSize(labels[i]).height) / 2);
  }
}

void CheckImageSize(int width, int height) {
  if (width < 200 || height < 150) {
    throw std::invalid_argument("plot: image " + std::to_string(width) + "x" + std::to_string(height) +
                                " is too small (need at least 200x150)");
  }
}

// --- bar charts ---------------------------------------------------------------------------------------

struct BarLayout {
  PlotArea area;
  bool vertical_labels = false;
  std::vector<double> ticks;
  double tick_step = 1.0;
};

void CheckBarChart(const BarChart& chart) {
  if (!(chart.y_min < chart.y_max) || !std::isfinite(chart.y_min) || !std::isfinite(chart.y_max)) {
    throw std::invalid_argument("BarChart: need finite y_min < y_max");
  }
  const std::size_t n = chart.groups.size();
  for (const BarSeries& s : chart.series) {
    const bool errors_ok = (s.lo.empty() && s.hi.empty()) || (s.lo.size() == n && s.hi.size() == n);
    if (s.values.size() != n || !errors_ok) {
      throw std::invalid_argument("BarChart: series '" + s.label + "' needs " + std::to_string(n) +
                                  " values (and lo / hi of that length or empty), one per group");
    }
  }
}

BarLayout LayoutBarChart(const BarChart& chart, int width, int height) {
  CheckImageSize(width, height);
  CheckBarChart(chart);
  BarLayout L;
  L.ticks = NiceTicks(chart.y_min, chart.y_max, 5);
  L.tick_step = L.ticks.size() > 1 ? L.ticks[1] - L.ticks[0] : 1.0;
  int tick_w = 0;
  for (double t : L.ticks) tick_w = std::max(tick_w, TextSize(FormatTick(t, L.tick_step)).width);
  const int text_h = TextSize("Ag").height;
  std::vector<std::string> labels;
  for (const BarSeries& s : chart.series) labels.push_back(s.label);
  L.area.left = 10 + (chart.y_label.empty() ? 0 : text_h + 12) + tick_w + 8;
  L.area.top = chart.title.empty() ? 14 : TextSize(chart.title, kTitleScale).height + 24;
  L.area.right = width - 14 - LegendWidth(labels);
  const int groups = std::max<int>(1, static_cast<int>(chart.groups.size()));
  const int group_w = std::max(1, (L.area.right - L.area.left) / groups);
  int label_w = 0;
  for (const std::string& g : chart.groups) label_w = std::max(label_w, TextSize(g).width);
  L.vertical_labels = label_w > group_w - 6;
  const int label_h = L.vertical_labels ? std::min(label_w, height / 3) : text_h;
  L.area.bottom = height - 16 - label_h;
  if (L.area.right - L.area.left < 40 || L.area.bottom - L.area.top < 40) {
    throw std::invalid_argument("BarChart: the labels leave no room for the data area on a " +
                                std::to_string(width) + "x" + std::to_string(height) + " image");
  }
  return L;
}

int ValueToY(double v, double lo, double hi, const PlotArea& a) {
  const double t = std::clamp((v - lo) / (hi - lo), 0.0, 1.0);
  return static_cast<int>(std::lround(a.bottom - t * (a.bottom - a.top)));
}

std::vector<BarGeometry> BarsOf(const BarChart& chart, const PlotArea& a) {
  std::vector<BarGeometry> bars;
  const int groups = static_cast<int>(chart.groups.size());
  const int series = static_cast<int>(chart.series.size());
  if (groups == 0 || series == 0) return bars;
  const double group_w = static_cast<double>(a.right - a.left) / groups;
  const double bar_w = 0.8 * group_w / series;
  for (int g = 0; g < groups; ++g) {
    for (int s = 0; s < series; ++s) {
      const BarSeries& bs = chart.series[s];
      const double v = bs.values[g];
      if (!std::isfinite(v)) continue;
      BarGeometry b;
      b.series = s;
      b.group = g;
      const double x0 = a.left + g * group_w + 0.1 * group_w + s * bar_w;
      b.x0 = static_cast<int>(std::lround(x0));
      b.x1 = std::max(b.x0, static_cast<int>(std::lround(x0 + bar_w)) - 1);
      b.y_value = ValueToY(v, chart.y_min, chart.y_max, a);
      b.y_base = ValueToY(chart.y_min, chart.y_min, chart.y_max, a);
      if (!bs.lo.empty() && std::isfinite(bs.lo[g]) && std::isfinite(bs.hi[g])) {
        b.has_error_bar = true;
        b.y_lo = ValueToY(bs.lo[g], chart.y_min, chart.y_max, a);
        b.y_hi = ValueToY(bs.hi[g], chart.y_min, chart.y_max, a);
      }
      bars.push_back(b);
    }
  }
  return bars;
}

void DrawYAxis(cv::Mat* img, const PlotArea& a, const std::vector<double>& ticks,
               const std::vector<std::string>& labels, const std::vector<int>& ys,
               const std::string& y_label) {
  for (std::size_t i = 0; i < ticks.size(); ++i) {
    cv::line(*img, {a.left, ys[i]}, {a.right, ys[i]}, kGrid, 1);
    cv::line(*img, {a.left - 4, ys[i]}, {a.left, ys[i]}, kBlack, 1);
    const cv::Size s = TextSize(labels[i]);
    PutText(img, labels[i], a.left - 7 - s.width, ys[i] - s.height / 2);
  }
  if (!y_label.empty()) {
    const cv::Size s = TextSize(y_label);
    PutVerticalText(img, y_label, 8, std::max(0, (a.top + a.bottom) / 2 - s.width / 2));
  }
}

void DrawFrame(cv::Mat* img, const PlotArea& a) {
  cv::line(*img, {a.left, a.top}, {a.left, a.bottom}, kBlack, 1);
  cv::line(*img, {a.left, a.bottom}, {a.right, a.bottom}, kBlack, 1);
}

void DrawTitle(cv::Mat* img, const std::string& title) {
  if (title.empty()) return;
  const cv::Size s = TextSize(title, kTitleScale);
  PutText(img, title, std::max(4, (img->cols - s.width) / 2), 8, kTitleScale);
}

RgbImage ToRgbImage(const cv::Mat& img) {
  RgbImage out;
  out.width = img.cols;
  out.height = img.rows;
  out.rgb.assign(img.data, img.data + img.total() * 3);
  return out;
}

}  // namespace

std::array<uint8_t, 3> PlotColor(int index) {
  static const std::array<std::array<uint8_t, 3>, 10> kPalette = {{{78, 121, 167},
                                                                   {242, 142, 43},
                                                                   {225, 87, 89},
                                                                   {118, 183, 178},
                                                                   {89, 161, 79},
                                                                   {237, 201, 72},
                                                                   {176, 122, 161},
                                                                   {255, 157, 167},
                                                                   {156, 117, 95},
                                                                   {186, 176, 172}}};
  const int n = static_cast<int>(kPalette.size());
  return kPalette[((index % n) + n) % n];
}

std::vector<double> NiceTicks(double lo, double hi, int max_ticks) {
  if (!std::isfinite(lo) || !std::isfinite(hi) || lo > hi || max_ticks < 1) {
    throw std::invalid_argument("NiceTicks: need finite lo <= hi and max_ticks >= 1");
  }
  if (lo == hi) return {lo};
  const double raw = (hi - lo) / max_ticks;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  const double r = raw / magnitude;
  const double nice = r <= 1.0 + 1e-9 ? 1.0 : r <= 2.0 + 1e-9 ? 2.0 : r <= 5.0 + 1e-9 ? 5.0 : 10.0;
  const double step = nice * magnitude;
  const double eps = 1e-9 * step;
  std::vector<double> ticks;
  for (double k = std::ceil((lo - eps) / step);; k += 1.0) {
    double v = k * step;
    if (v > hi + eps) break;
    if (std::abs(v) < eps) v = 0.0;
    ticks.push_back(v);
  }
  return ticks;
}

PlotArea BarChartArea(const BarChart& chart, int width, int height) {
  return LayoutBarChart(chart, width, height).area;
}

std::vector<BarGeometry> LayoutBars(const BarChart& chart, int width, int height) {
  return BarsOf(chart, LayoutBarChart(chart, width, height).area);
}

RgbImage RenderBarChart(const BarChart& chart, int width, int height) {
  const BarLayout L = LayoutBarChart(chart, width, height);
  const PlotArea& a = L.area;
  cv::Mat img(height, width, CV_8UC3, kWhite);
  std::vector<std::string> tick_labels;
  std::vector<int> ys;
  for (double t : L.ticks) {
    tick_labels.push_back(FormatTick(t, L.tick_step));
    ys.push_back(ValueToY(t, chart.y_min, chart.y_max, a));
  }
  DrawYAxis(&img, a, L.ticks, tick_labels, ys, chart.y_label);
  const std::vector<BarGeometry> bars = BarsOf(chart, a);
  for (const BarGeometry& b : bars) {
    const int top = std::min(b.y_value, b.y_base), bottom = std::max(b.y_value, b.y_base);
    cv::rectangle(img, cv::Point(b.x0, top), cv::Point(b.x1, bottom), ToScalar(PlotColor(b.series)),
                  cv::FILLED);
  }
  for (const BarGeometry& b : bars) {
    if (!b.has_error_bar) continue;
    const int xc = (b.x0 + b.x1) / 2, cap = std::max(2, (b.x1 - b.x0) / 4);
    cv::line(img, {xc, b.y_lo}, {xc, b.y_hi}, kBlack, 1);
    cv::line(img, {xc - cap, b.y_lo}, {xc + cap, b.y_lo}, kBlack, 1);
    cv::line(img, {xc - cap, b.y_hi}, {xc + cap, b.y_hi}, kBlack, 1);
  }
  DrawFrame(&img, a);
  const int groups = static_cast<int>(chart.groups.size());
  for (int g = 0; g < groups; ++g) {
    const double group_w = static_cast<double>(a.right - a.left) / groups;
    const int xc = static_cast<int>(std::lround(a.left + (g + 0.5) * group_w));
    const cv::Size s = TextSize(chart.groups[g]);
    if (L.vertical_labels) {
      PutVerticalText(&img, chart.groups[g], xc - s.height / 2 - 3, a.bottom + 8);
    } else {
      PutText(&img, chart.groups[g], xc - s.width / 2, a.bottom + 8);
    }
  }
  DrawTitle(&img, chart.title);
  std::vector<std::string> labels;
  for (const BarSeries& s : chart.series) labels.push_back(s.label);
  DrawLegend(&img, labels, a.right + 14, a.top, /*lines=*/false);
  return ToRgbImage(img);
}

RgbImage RenderLinePlot(const LinePlot& plot, int width, int height) {
  CheckImageSize(width, height);
  constexpr double kInf = std::numeric_limits<double>::infinity();
  double x_lo = kInf, x_hi = -kInf, y_lo = kInf, y_hi = -kInf;
  auto drawable = [&](double x, double y) {
    return std::isfinite(x) && std::isfinite(y) && (!plot.log_y || y > 0.0);
  };
  for (const LineSeries& s : plot.series) {
    if (s.x.size() != s.y.size()) {
      throw std::invalid_argument("LinePlot: series '" + s.label + "' has " + std::to_string(s.x.size()) +
                                  " x values but " + std::to_string(s.y.size()) + " y values");
    }
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!drawable(s.x[i], s.y[i])) continue;
      const double y = plot.log_y ? std::log10(s.y[i]) : s.y[i];
      x_lo = std::min(x_lo, s.x[i]);
      x_hi = std::max(x_hi, s.x[i]);
      y_lo = std::min(y_lo, y);
      y_hi = std::max(y_hi, y);
    }
  }
  if (x_lo > x_hi) {  // nothing to draw: unit axes
    x_lo = 0.0, x_hi = 1.0;
    y_lo = plot.log_y ? -1.0 : 0.0, y_hi = plot.log_y ? 0.0 : 1.0;
  }
  if (!plot.log_y) {
    for (double v : plot.y_include) {
      if (!std::isfinite(v)) continue;
      y_lo = std::min(y_lo, v);
      y_hi = std::max(y_hi, v);
    }
  }
  if (x_lo == x_hi) x_lo -= 0.5, x_hi += 0.5;
  // Axis ranges: nice bounds (linear) or whole decades (log).
  std::vector<double> y_ticks;
  std::vector<std::string> y_tick_labels;
  if (plot.log_y) {
    y_lo = std::floor(y_lo);
    y_hi = std::ceil(y_hi);
    if (y_lo == y_hi) y_hi += 1.0;
    const int decades = static_cast<int>(y_hi - y_lo);
    const int every = std::max(1, (decades + 5) / 6);
    for (int k = static_cast<int>(y_lo); k <= static_cast<int>(y_hi); k += every) {
      y_ticks.push_back(k);
      y_tick_labels.push_back(FormatPowerOfTen(k));
      if (decades > 2 || k == static_cast<int>(y_hi)) continue;
      for (double m : {2.0, 5.0}) {  // few decades: also 2 and 5 x 10^k
        const double v = m * std::pow(10.0, k);
        y_ticks.push_back(std::log10(v));
        y_tick_labels.push_back(FormatTick(v, std::pow(10.0, k)));
      }
    }
  } else {
    if (y_lo == y_hi) y_lo -= 0.5, y_hi += 0.5;
    const std::vector<double> t = NiceTicks(y_lo, y_hi, 5);
    const double step = t.size() > 1 ? t[1] - t[0] : 1.0;
    y_lo = std::floor(y_lo / step + 1e-9) * step;
    y_hi = std::ceil(y_hi / step - 1e-9) * step;
    y_ticks = NiceTicks(y_lo, y_hi, 5);
    for (double v : y_ticks) y_tick_labels.push_back(FormatTick(v, step));
  }
  const std::vector<double> x_ticks = NiceTicks(x_lo, x_hi, 6);
  const double x_step = x_ticks.size() > 1 ? x_ticks[1] - x_ticks[0] : 1.0;

  std::vector<std::string> labels;
  for (const LineSeries& s : plot.series) labels.push_back(s.label);
  int tick_w = 0;
  for (const std::string& l : y_tick_labels) tick_w = std::max(tick_w, TextSize(l).width);
  const int text_h = TextSize("Ag").height;
  PlotArea a;
  a.left = 10 + (plot.y_label.empty() ? 0 : text_h + 12) + tick_w + 8;
  a.top = plot.title.empty() ? 14 : TextSize(plot.title, kTitleScale).height + 24;
  a.right = width - 14 - LegendWidth(labels);
  a.bottom = height - 16 - text_h - (plot.x_label.empty() ? 0 : text_h + 10);
  if (a.right - a.left < 40 || a.bottom - a.top < 40) {
    throw std::invalid_argument("LinePlot: the labels leave no room for the data area on a " +
                                std::to_string(width) + "x" + std::to_string(height) + " image");
  }
  auto px = [&](double x) {
    return static_cast<int>(std::lround(a.left + (x - x_lo) / (x_hi - x_lo) * (a.right - a.left)));
  };
  auto py = [&](double y) { return ValueToY(plot.log_y ? std::log10(y) : y, y_lo, y_hi, a); };

  cv::Mat img(height, width, CV_8UC3, kWhite);
  std::vector<int> ys;
  for (double t : y_ticks) ys.push_back(ValueToY(t, y_lo, y_hi, a));
  DrawYAxis(&img, a, y_ticks, y_tick_labels, ys, plot.y_label);
  for (double t : x_ticks) {
    const int x = px(t);
    cv::line(img, {x, a.top}, {x, a.bottom}, kGrid, 1);
    cv::line(img, {x, a.bottom}, {x, a.bottom + 4}, kBlack, 1);
    const std::string l = FormatTick(t, x_step);
    PutText(&img, l, x - TextSize(l).width / 2, a.bottom + 8);
  }
  if (!plot.x_label.empty()) {
    const cv::Size s = TextSize(plot.x_label);
    PutText(&img, plot.x_label, (a.left + a.right - s.width) / 2, a.bottom + 18 + text_h);
  }
  for (std::size_t si = 0; si < plot.series.size(); ++si) {
    const LineSeries& s = plot.series[si];
    const cv::Scalar c = ToScalar(PlotColor(static_cast<int>(si)));
    bool have_prev = false;
    cv::Point prev;
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!drawable(s.x[i], s.y[i])) {
        have_prev = false;
        continue;
      }
      const cv::Point p(px(s.x[i]), py(s.y[i]));
      const bool isolated = !have_prev && (i + 1 == s.x.size() || !drawable(s.x[i + 1], s.y[i + 1]));
      if (have_prev) cv::line(img, prev, p, c, 2, cv::LINE_AA);
      if (isolated) cv::circle(img, p, 3, c, cv::FILLED, cv::LINE_AA);
      prev = p;
      have_prev = true;
    }
  }
  DrawFrame(&img, a);
  DrawTitle(&img, plot.title);
  DrawLegend(&img, labels, a.right + 14, a.top, /*lines=*/true);
  return ToRgbImage(img);
}

RgbImage ComposePanels(const std::vector<std::vector<RgbImage>>& rows, int width) {
  RgbImage out;
  out.width = width;
  for (const auto& row : rows) {
    if (row.empty()) throw std::invalid_argument("ComposePanels: an empty row");
    int row_width = 0;
    for (const RgbImage& img : row) {
      if (img.height > row.front().height) {
        throw std::invalid_argument("ComposePanels: an image taller than its row's first");
      }
      row_width += img.width;
    }
    if (row_width > width) {
      throw std::invalid_argument("ComposePanels: a row " + std::to_string(row_width) + " wide in an image " +
                                  std::to_string(width) + " wide");
    }
    out.height += row.front().height;
  }
  out.rgb.assign(static_cast<std::size_t>(out.width) * out.height * 3, 255);
  int y0 = 0;
  for (const auto& row : rows) {
    int x0 = 0;
    for (const RgbImage& img : row) {
      for (int y = 0; y < img.height; ++y) {
        std::copy_n(img.rgb.begin() + static_cast<std::ptrdiff_t>(y) * img.width * 3, img.width * 3,
                    out.rgb.begin() + (static_cast<std::ptrdiff_t>(y0 + y) * out.width + x0) * 3);
      }
      x0 += img.width;
    }
    y0 += row.front().height;
  }
  return out;
}

void WritePng(const RgbImage& image, const std::string& path) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgb.size() != static_cast<std::size_t>(image.width) * image.height * 3) {
    throw std::invalid_argument("WritePng: the image is empty or its buffer does not match its size");
  }
  cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.rgb.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  std::vector<uchar> png;
  bool ok = false;
  try {
    ok = cv::imencode(".png", bgr, png);
  } catch (const cv::Exception& e) {
    throw DataError({path, 0, 0}, std::string("cannot encode the PNG: ") + e.what());
  }
  if (!ok) throw DataError({path, 0, 0}, "cannot encode the PNG");
  WriteFileAtomic(path, std::string(png.begin(), png.end()));  // core/atomic_file.h
}

}  // namespace difftop
