#include "perception/image_io.h"

#include <cmath>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/atomic_file.h"
#include "core/errors.h"

namespace difftop {
namespace {

// Encoded in memory, then written atomically (core/atomic_file.h).
void Write(const cv::Mat& bgr, const std::string& path) {
  std::vector<uchar> png;
  bool ok = false;
  try {
    ok = cv::imencode(".png", bgr, png);
  } catch (const cv::Exception& e) {
    throw DataError({path, 0, 0}, std::string("cannot encode PNG: ") + e.what());
  }
  if (!ok) throw DataError({path, 0, 0}, "cannot encode PNG");
  WriteFileAtomic(path, std::string(png.begin(), png.end()));
}

void CheckSize(const CameraImage& image, std::size_t n, std::size_t channels, const char* what) {
  const std::size_t expected = static_cast<std::size_t>(image.intrinsics.width) * image.intrinsics.height * channels;
  if (n != expected) {
    throw std::invalid_argument(std::string("camera '") + image.name + "': " + what + " has " + std::to_string(n) +
                                " values, expected " + std::to_string(expected));
  }
}

}  // namespace

void SegmentationColor(int id, unsigned char rgb[3]) {
  // Golden-angle hues with alternating value: neighbouring ids get distinct colours.
  const double hue = std::fmod(id * 137.508, 360.0);
  const double v = id % 2 == 0 ? 1.0 : 0.7;
  const double c = v * 0.85, x = c * (1 - std::abs(std::fmod(hue / 60.0, 2.0) - 1)), m = v - c;
  double r = 0, g = 0, b = 0;
  if (hue < 60) { r = c; g = x; }
  else if (hue < 120) { r = x; g = c; }
  else if (hue < 180) { g = c; b = x; }
  else if (hue < 240) { g = x; b = c; }
  else if (hue < 300) { r = x; b = c; }
  else { r = c; b = x; }
  rgb[0] = static_cast<unsigned char>(std::lround(255 * (r + m)));
  rgb[1] = static_cast<unsigned char>(std::lround(255 * (g + m)));
  rgb[2] = static_cast<unsigned char>(std::lround(255 * (b + m)));
}

void WriteRgbPng(const CameraImage& image, const std::string& path) {
  CheckSize(image, image.rgb.size(), 3, "rgb");
  cv::Mat rgb(image.intrinsics.height, image.intrinsics.width, CV_8UC3, const_cast<uint8_t*>(image.rgb.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  Write(bgr, path);
}

void WriteDepthPng(const CameraImage& image, const std::string& path) {
  CheckSize(image, image.depth_m.size(), 1, "depth_m");
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (float d : image.depth_m) {
    if (std::isfinite(d)) {
      lo = std::min(lo, d);
      hi = std::max(hi, d);
    }
  }
  const int h = image.intrinsics.height, w = image.intrinsics.width;
  cv::Mat gray(h, w, CV_8UC1, cv::Scalar(0));
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const float d = image.depth_m[v * w + u];
      if (!std::isfinite(d)) continue;
      const float t = hi > lo ? (hi - d) / (hi - lo) : 1.0f;
      gray.at<uint8_t>(v, u) = static_cast<uint8_t>(std::lround(40 + 215 * t));
    }
  }
  cv::Mat color;
  cv::applyColorMap(gray, color, cv::COLORMAP_TURBO);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      if (!std::isfinite(image.depth_m[v * w + u])) color.at<cv::Vec3b>(v, u) = cv::Vec3b(0, 0, 0);
    }
  }
  Write(color, path);
}

void WriteSegmentationPng(const CameraImage& image, const std::string& path) {
  CheckSize(image, image.segmentation.size(), 1, "segmentation");
  const int h = image.intrinsics.height, w = image.intrinsics.width;
  cv::Mat bgr(h, w, CV_8UC3, cv::Scalar(0, 0, 0));
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const int id = image.segmentation[v * w + u];
      if (id < 0) continue;
      unsigned char c[3];
      SegmentationColor(id, c);
      bgr.at<cv::Vec3b>(v, u) = cv::Vec3b(c[2], c[1], c[0]);
    }
  }
  Write(bgr, path);
}

}  // namespace difftop
