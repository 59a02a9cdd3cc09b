#include "perception/video.h"

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "core/errors.h"

namespace difftop {

struct VideoWriter::Impl {
  cv::VideoWriter writer;
};

VideoWriter::VideoWriter(const std::string& path, int width, int height, double fps)
    : impl_(std::make_unique<Impl>()), path_(path), width_(width), height_(height) {
  const bool avi = path.size() >= 4 && path.compare(path.size() - 4, 4, ".avi") == 0;
  const int fourcc = avi ? cv::VideoWriter::fourcc('M', 'J', 'P', 'G') : cv::VideoWriter::fourcc('m', 'p', '4', 'v');
  impl_->writer.open(path, cv::CAP_FFMPEG, fourcc, fps, cv::Size(width, height));
  if (!impl_->writer.isOpened()) {
    throw DataError({path, 0, 0}, "cannot open the video for writing (is the directory writable? use .mp4 or .avi)");
  }
}

VideoWriter::~VideoWriter() { Close(); }

void VideoWriter::Write(const CameraImage& image) {
  if (image.intrinsics.width != width_ || image.intrinsics.height != height_ ||
      image.rgb.size() != static_cast<std::size_t>(width_) * height_ * 3) {
    throw std::invalid_argument("VideoWriter: frame of camera '" + image.name + "' is not " + std::to_string(width_) +
                                "x" + std::to_string(height_) + " RGB");
  }
  cv::Mat rgb(height_, width_, CV_8UC3, const_cast<uint8_t*>(image.rgb.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  impl_->writer.write(bgr);
  ++frames_;
}

void VideoWriter::Close() {
  if (impl_ && impl_->writer.isOpened()) impl_->writer.release();
}

}  // namespace difftop
