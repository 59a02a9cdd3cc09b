// Plots: tick selection, the bar layout (heights proportional to the values, error bars at the interval
// ends, gaps for missing values), the pixels drawn where the layout says, line plots, panels composed into
// one image and PNG output.
#include "perception/plot.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <limits>

#include "core/errors.h"

namespace difftop {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const std::array<uint8_t, 3> kWhite = {255, 255, 255};
const std::array<uint8_t, 3> kBlack = {0, 0, 0};

template <class F>
std::string InvalidArgumentOf(F f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

void ExpectTicks(const std::vector<double>& got, const std::vector<double>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) EXPECT_NEAR(got[i], want[i], 1e-12) << i;
}

TEST(NiceTicksTest, PicksOneTwoFiveStepsInsideTheRange) {
  ExpectTicks(NiceTicks(0.0, 1.0, 5), {0.0, 0.2, 0.4, 0.6, 0.8, 1.0});
  ExpectTicks(NiceTicks(0.0, 2300.0, 5), {0.0, 500.0, 1000.0, 1500.0, 2000.0});
  ExpectTicks(NiceTicks(-0.3, 0.7, 4), {0.0, 0.5});
  ExpectTicks(NiceTicks(0.013, 0.048, 4), {0.02, 0.03, 0.04});
  ExpectTicks(NiceTicks(3.0, 3.0, 5), {3.0});
  EXPECT_THAT(InvalidArgumentOf([] { NiceTicks(1.0, 0.0, 5); }), HasSubstr("lo <= hi"));
  EXPECT_THAT(InvalidArgumentOf([] { NiceTicks(0.0, kNaN, 5); }), HasSubstr("finite"));
}

TEST(PlotColorTest, TenColoursThatWrap) {
  EXPECT_EQ(PlotColor(0), (std::array<uint8_t, 3>{78, 121, 167}));
  EXPECT_EQ(PlotColor(10), PlotColor(0));
  EXPECT_EQ(PlotColor(-1), PlotColor(9));
  EXPECT_NE(PlotColor(1), PlotColor(0));
}

BarChart TwoByTwo() {
  BarChart c;
  c.title = "success";
  c.y_label = "success rate";
  c.groups = {"lift_cube", "push_t"};
  c.series = {{"bc (state)", {1.0, 0.5}, {0.8, 0.3}, {1.0, 0.7}},
              {"diffusion (state)", {0.25, kNaN}, {}, {}}};
  return c;
}

TEST(BarChartTest, BarHeightsAreProportionalToTheValues) {
  const BarChart c = TwoByTwo();
  const PlotArea a = BarChartArea(c, 800, 400);
  EXPECT_LT(a.left, a.right);
  EXPECT_LT(a.top, a.bottom);
  const std::vector<BarGeometry> bars = LayoutBars(c, 800, 400);
  ASSERT_EQ(bars.size(), 3u);  // the NaN value has no bar
  const double h = a.bottom - a.top;
  // Group 0: bc = 1.0 reaches the top, diffusion = 0.25 a quarter of the way up.
  EXPECT_EQ(bars[0].series, 0);
  EXPECT_EQ(bars[0].group, 0);
  EXPECT_EQ(bars[0].y_value, a.top);
  EXPECT_EQ(bars[0].y_base, a.bottom);
  EXPECT_EQ(bars[1].series, 1);
  EXPECT_NEAR(bars[1].y_value, a.bottom - 0.25 * h, 0.5);
  EXPECT_FALSE(bars[1].has_error_bar);
  // Group 1: bc = 0.5 with its interval [0.3, 0.7].
  EXPECT_EQ(bars[2].group, 1);
  EXPECT_NEAR(bars[2].y_value, a.bottom - 0.5 * h, 0.5);
  ASSERT_TRUE(bars[2].has_error_bar);
  EXPECT_NEAR(bars[2].y_lo, a.bottom - 0.3 * h, 0.5);
  EXPECT_NEAR(bars[2].y_hi, a.bottom - 0.7 * h, 0.5);
  // Bars are left to right without overlap, inside the area.
  EXPECT_LT(bars[0].x1, bars[1].x0);
  EXPECT_LT(bars[1].x1, bars[2].x0);
  EXPECT_GE(bars[0].x0, a.left);
  EXPECT_LE(bars[2].x1, a.right);
}

TEST(BarChartTest, DrawsTheBarsAndErrorBarsWhereTheLayoutSays) {
  const BarChart c = TwoByTwo();
  const RgbImage img = RenderBarChart(c, 800, 400);
  ASSERT_EQ(img.width, 800);
  ASSERT_EQ(img.height, 400);
  ASSERT_EQ(img.rgb.size(), 800u * 400u * 3u);
  const std::vector<BarGeometry> bars = LayoutBars(c, 800, 400);
  // Inside each bar (away from the error bar in its middle): the series colour.
  for (const BarGeometry& b : bars) {
    const int x = b.x0 + 2, y = (b.y_value + b.y_base) / 2;
    EXPECT_EQ(img.at(x, y), PlotColor(b.series)) << "series " << b.series << " group " << b.group;
  }
  // The error bar of bc on push_t: black at its centre line, above the bar (0.5 -> 0.7).
  const BarGeometry& b = bars[2];
  const int xc = (b.x0 + b.x1) / 2;
  EXPECT_EQ(img.at(xc, (b.y_value + b.y_hi) / 2), kBlack);
  // Above diffusion's short bar there is background (or a light grid line), not a bar.
  const std::array<uint8_t, 3> above = img.at(bars[1].x0 + 2, bars[1].y_value - 10);
  EXPECT_GE(above[0], 220);
  EXPECT_GE(above[1], 220);
  // No bar where diffusion's value on push_t is NaN: the spot beside bc's bar in group 1 is background.
  const int gap_x = b.x1 + (bars[1].x1 - bars[1].x0) / 2;
  EXPECT_EQ(img.at(gap_x, (b.y_value + b.y_base) / 2)[2], kWhite[2]);
}

TEST(BarChartTest, LongGroupLabelsAreDrawnVerticallyAndShrinkTheArea) {
  BarChart c = TwoByTwo();
  const PlotArea wide = BarChartArea(c, 800, 400);
  c.groups = {"a_very_long_task_name_that_does_not_fit_under_its_bars", "another_equally_long_task_name_x"};
  const PlotArea narrow = BarChartArea(c, 300, 400);
  EXPECT_LT(narrow.bottom, wide.bottom);
  EXPECT_NO_THROW(RenderBarChart(c, 300, 400));
}

TEST(BarChartTest, RejectsMismatchedSeriesAndTinyImages) {
  BarChart c = TwoByTwo();
  c.series[0].values = {1.0};
  EXPECT_THAT(InvalidArgumentOf([&] { LayoutBars(c, 800, 400); }), HasSubstr("'bc (state)' needs 2 values"));
  c = TwoByTwo();
  c.series[0].lo = {0.1};
  EXPECT_THAT(InvalidArgumentOf([&] { RenderBarChart(c, 800, 400); }), HasSubstr("lo / hi"));
  c = TwoByTwo();
  c.y_max = c.y_min;
  EXPECT_THAT(InvalidArgumentOf([&] { RenderBarChart(c, 800, 400); }), HasSubstr("y_min < y_max"));
  EXPECT_THAT(InvalidArgumentOf([&] { RenderBarChart(TwoByTwo(), 100, 100); }), HasSubstr("too small"));
}

int CountColour(const RgbImage& img, const std::array<uint8_t, 3>& c) {
  int n = 0;
  for (int y = 0; y < img.height; ++y) {
    for (int x = 0; x < img.width; ++x) n += img.at(x, y) == c ? 1 : 0;
  }
  return n;
}

TEST(LinePlotTest, DrawsEverySeriesInItsColourAndSkipsGaps) {
  LinePlot p;
  p.title = "training loss";
  p.x_label = "step";
  p.y_label = "loss";
  p.log_y = true;
  p.series = {{"bc", {0, 50, 100, 150}, {1.0, 0.1, 0.05, 0.01}},
              {"diffusion", {0, 50, 100, 150}, {0.9, kNaN, -1.0, 0.5}}};  // NaN and -1: gaps on a log axis
  const RgbImage img = RenderLinePlot(p, 640, 360);
  ASSERT_EQ(img.width, 640);
  ASSERT_EQ(img.height, 360);
  // Both colours appear well beyond the legend swatches (2 px thick lines; the legend has ~30 px each).
  EXPECT_GT(CountColour(img, PlotColor(0)), 300);
  EXPECT_GT(CountColour(img, PlotColor(1)), 40);
  // A series with nothing drawable still renders (legend only), and so does an empty plot.
  p.series = {{"empty", {1.0}, {kNaN}}};
  EXPECT_NO_THROW(RenderLinePlot(p, 640, 360));
  EXPECT_NO_THROW(RenderLinePlot(LinePlot{}, 640, 360));
}

// y_include widens the linear axis: a rate of 1.0 throughout is drawn at the top of a [0, 1] axis, not in
// the middle of the [0.5, 1.5] axis its data alone would give.
TEST(LinePlotTest, YIncludeSpansTheGivenValues) {
  LinePlot p;
  p.series = {{"seed 0", {0, 100, 200}, {1.0, 1.0, 1.0}}};
  auto mean_row = [](const RgbImage& img) {
    double sum = 0.0;
    int n = 0;
    for (int y = 0; y < img.height; ++y) {
      for (int x = 0; x < img.width; ++x) {
        if (img.at(x, y) == PlotColor(0)) sum += y, ++n;
      }
    }
    return n ? sum / n : kNaN;
  };
  const double alone = mean_row(RenderLinePlot(p, 640, 360));
  p.y_include = {0.0, 1.0};
  const double spanned = mean_row(RenderLinePlot(p, 640, 360));
  EXPECT_LT(spanned, alone - 40.0);
  p.log_y = true;  // ignored on a log axis
  p.y_include = {1e-9};
  EXPECT_NO_THROW(RenderLinePlot(p, 640, 360));
}

TEST(LinePlotTest, RejectsSeriesOfDifferentLengths) {
  LinePlot p;
  p.series = {{"bc", {0, 1}, {1.0}}};
  EXPECT_THAT(InvalidArgumentOf([&] { RenderLinePlot(p); }), HasSubstr("'bc' has 2 x values but 1 y values"));
}

// A solid image of one colour.
RgbImage Solid(int width, int height, uint8_t value) {
  RgbImage img;
  img.width = width;
  img.height = height;
  img.rgb.assign(static_cast<std::size_t>(width) * height * 3, value);
  return img;
}

uint8_t PixelAt(const RgbImage& img, int x, int y) {
  return img.rgb[(static_cast<std::size_t>(y) * img.width + x) * 3];
}

TEST(ComposePanelsTest, LaysRowsOutLeftToRightAndTopToBottomOnWhite) {
  // Row 1: a 3x2 image of 10 and a 2x2 image of 20; row 2: a 4x3 image of 30 (one column left white).
  const RgbImage out = ComposePanels({{Solid(3, 2, 10), Solid(2, 2, 20)}, {Solid(4, 3, 30)}}, 5);
  ASSERT_EQ(out.width, 5);
  ASSERT_EQ(out.height, 5);
  EXPECT_EQ(PixelAt(out, 0, 0), 10);
  EXPECT_EQ(PixelAt(out, 2, 1), 10);
  EXPECT_EQ(PixelAt(out, 3, 0), 20);
  EXPECT_EQ(PixelAt(out, 4, 1), 20);
  EXPECT_EQ(PixelAt(out, 0, 2), 30);
  EXPECT_EQ(PixelAt(out, 3, 4), 30);
  EXPECT_EQ(PixelAt(out, 4, 2), 255);
  EXPECT_EQ(PixelAt(out, 4, 4), 255);
}

TEST(ComposePanelsTest, RejectsEmptyRowsRowsTooWideAndImagesTallerThanTheirRow) {
  EXPECT_THAT(InvalidArgumentOf([] { ComposePanels({{}}, 4); }), HasSubstr("an empty row"));
  EXPECT_THAT(InvalidArgumentOf([] {
                ComposePanels({{Solid(3, 2, 0), Solid(2, 2, 0)}}, 4);
              }),
              HasSubstr("a row 5 wide in an image 4 wide"));
  EXPECT_THAT(InvalidArgumentOf([] {
                ComposePanels({{Solid(2, 2, 0), Solid(2, 3, 0)}}, 4);
              }),
              HasSubstr("taller than its row's first"));
}

TEST(WritePngTest, WritesAFileOrThrowsADataError) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("difftop_plot_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "chart.png").string();
  WritePng(RenderBarChart(TwoByTwo(), 400, 300), path);
  EXPECT_GT(std::filesystem::file_size(path), 1000u);
  try {
    WritePng(RenderBarChart(TwoByTwo(), 400, 300), (dir / "missing_dir" / "chart.png").string());
    ADD_FAILURE() << "expected a DataError";
  } catch (const DataError& e) {
    EXPECT_THAT(e.what(), HasSubstr("missing_dir/chart.png"));
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace difftop
