#include "render/camera.h"

#include <cmath>

#include "scene/scene.h"

namespace penumbra {

PinholeCamera::PinholeCamera(const CameraSpec& spec, int width, int height)
    : eye_(spec.eye), width_(width), height_(height) {
  // Rescaled: eye, look_at and up may be huge or tiny (the camera file checks
  // only that look_at - eye is finite); the result is bitwise the plain one.
  forward_ = direction_of(spec.look_at - spec.eye);
  right_ = direction_of(cross(forward_, rescaled(spec.up)));
  up_ = cross(right_, forward_);
  tan_half_ = std::tan(0.5 * spec.fov_y_deg * kPi / 180.0);
  aspect_ = double(width) / double(height);
}

Ray PinholeCamera::ray(double x, double y) const {
  const double sx = (2.0 * x / width_ - 1.0) * tan_half_ * aspect_;
  const double sy = (1.0 - 2.0 * y / height_) * tan_half_;
  Ray r;
  r.origin = eye_;
  r.direction = normalize(forward_ + right_ * sx + up_ * sy);
  r.tnear = 0;
  return r;
}

bool PinholeCamera::project(const Vec3& p, double& x, double& y) const {
  const Vec3 d = p - eye_;
  const double depth = dot(d, forward_);
  if (!(depth > 0)) return false;
  x = (dot(d, right_) / (depth * tan_half_ * aspect_) + 1.0) * 0.5 * width_;
  y = (1.0 - dot(d, up_) / (depth * tan_half_)) * 0.5 * height_;
  return std::isfinite(x) && std::isfinite(y);
}

}  // namespace penumbra
