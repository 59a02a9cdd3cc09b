#pragma once
/// Writing camera images for people: PNG files and their visualizations (OpenCV inside, not in this
/// header). Images follow core/observation.h: row-major, row 0 at the top.

#include <string>

#include "core/observation.h"

namespace difftop {

/// Writes the RGB image as PNG. Throws DataError if it cannot be written.
void WriteRgbPng(const CameraImage& image, const std::string& path);
/// A visualized depth image: near = bright, far = dark (OpenCV's TURBO colour map over the finite depth
/// range of the image); no-hit pixels black.
void WriteDepthPng(const CameraImage& image, const std::string& path);
/// A visualized segmentation: one distinct colour per id (a fixed palette), background black.
void WriteSegmentationPng(const CameraImage& image, const std::string& path);
/// The colour the segmentation visualization uses for id (id >= 0), as r, g, b.
void SegmentationColor(int id, unsigned char rgb[3]);

}  // namespace difftop
