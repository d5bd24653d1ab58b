// Pinhole camera from a CameraSpec.
#pragma once

#include "scene/camera.h"
#include "visibility/visibility.h"

namespace penumbra {

class PinholeCamera {
 public:
  PinholeCamera(const CameraSpec& spec, int width, int height);
  /// Ray through image-plane position (x, y) in pixels, (0, 0) the top-left corner.
  Ray ray(double x, double y) const;
  /// The image-plane position (pixels) of p; false when p is not in front of
  /// the eye.
  bool project(const Vec3& p, double& x, double& y) const;
  int width() const { return width_; }
  int height() const { return height_; }

 private:
  Vec3 eye_, forward_, right_, up_;
  double tan_half_ = 1, aspect_ = 1;
  int width_, height_;
};

}  // namespace penumbra
