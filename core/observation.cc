#include "core/observation.h"

#include <cmath>

namespace difftop {

Intrinsics Intrinsics::FromFov(int width, int height, double fov_deg) {
  Intrinsics k;
  k.width = width;
  k.height = height;
  k.fy = 0.5 * height / std::tan(0.5 * fov_deg * M_PI / 180.0);
  k.fx = k.fy;
  k.cx = 0.5 * width;
  k.cy = 0.5 * height;
  return k;
}

}  // namespace difftop
