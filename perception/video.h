#pragma once
/// Writing rollout videos (MP4 through OpenCV's video I/O; OpenCV stays out of this header).

#include <memory>
#include <string>

#include "core/observation.h"

namespace difftop {

class VideoWriter {
 public:
  /// Opens `path` for frames of width x height at `fps`. The container follows the extension: .mp4
  /// (MPEG-4 part 2, 'mp4v') or .avi (MJPG). Throws DataError if it cannot be opened.
  VideoWriter(const std::string& path, int width, int height, double fps);
  ~VideoWriter();
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;
  /// Appends the RGB image of a view (its size must match).
  void Write(const CameraImage& image);
  int frames() const { return frames_; }
  void Close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string path_;
  int width_, height_;
  int frames_ = 0;
};

}  // namespace difftop
