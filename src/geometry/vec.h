// Small fixed-size vectors in double precision. All geometry in Penumbra is
// double; Embree's float copy lives only inside visibility/.
#pragma once

#include <algorithm>
#include <cmath>
#include <ostream>

namespace penumbra {

/// The largest coordinate magnitude any input (OBJ vertex, PLY vertex,
/// camera) may have. Embree intersects in single precision, forming products
/// of up to three coordinate differences: (2e12)^3 = 8e36 stays below
/// FLT_MAX (3.4e38), and the scene's size and areas stay far from overflow
/// in double.
constexpr double kMaxCoordinate = 1e12;

struct Vec3 {
  double x = 0, y = 0, z = 0;

  constexpr Vec3() = default;
  constexpr Vec3(double x_, double y_, double z_) : x(x_), y(y_), z(z_) {}

  constexpr double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
  constexpr double& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }

  constexpr Vec3 operator-() const { return {-x, -y, -z}; }
  constexpr Vec3& operator+=(const Vec3& o) { x += o.x; y += o.y; z += o.z; return *this; }
  constexpr Vec3& operator-=(const Vec3& o) { x -= o.x; y -= o.y; z -= o.z; return *this; }
  constexpr Vec3& operator*=(double s) { x *= s; y *= s; z *= s; return *this; }
  constexpr bool operator==(const Vec3&) const = default;
};

constexpr Vec3 operator+(Vec3 a, const Vec3& b) { return a += b; }
constexpr Vec3 operator-(Vec3 a, const Vec3& b) { return a -= b; }
constexpr Vec3 operator*(Vec3 a, double s) { return a *= s; }
constexpr Vec3 operator*(double s, Vec3 a) { return a *= s; }
constexpr Vec3 operator/(const Vec3& a, double s) { return {a.x / s, a.y / s, a.z / s}; }

constexpr double dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
constexpr Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
constexpr double length2(const Vec3& a) { return dot(a, a); }
inline double length(const Vec3& a) { return std::sqrt(length2(a)); }
inline double distance(const Vec3& a, const Vec3& b) { return length(a - b); }
inline Vec3 normalize(const Vec3& a) {
  const double l = length(a);
  return l > 0 ? a / l : Vec3{};
}
constexpr Vec3 min(const Vec3& a, const Vec3& b) {
  return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)};
}
constexpr Vec3 max(const Vec3& a, const Vec3& b) {
  return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)};
}
inline double max_abs_component(const Vec3& a) {
  return std::max({std::abs(a.x), std::abs(a.y), std::abs(a.z)});
}
inline bool is_finite(const Vec3& a) {
  return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z);
}
constexpr Vec3 lerp(const Vec3& a, const Vec3& b, double t) { return a + (b - a) * t; }
/// `a` scaled by a power of two so that its largest component is in [0.5, 1).
/// The scaling is exact, so a direction, or the direction of a cross product,
/// computed from it is bitwise the one computed from `a` wherever that does
/// not overflow (components past 1e154) or underflow (below 1e-154).
inline Vec3 rescaled(const Vec3& a) {
  const double m = max_abs_component(a);
  if (!(m > 0) || !std::isfinite(m)) return a;
  int e = 0;
  std::frexp(m, &e);
  return {std::ldexp(a.x, -e), std::ldexp(a.y, -e), std::ldexp(a.z, -e)};
}
/// normalize() for any finite magnitude: the unit vector along `a`, zero for zero.
inline Vec3 direction_of(const Vec3& a) { return normalize(rescaled(a)); }

struct Vec2 {
  double x = 0, y = 0;
  constexpr Vec2() = default;
  constexpr Vec2(double x_, double y_) : x(x_), y(y_) {}
  constexpr bool operator==(const Vec2&) const = default;
};
constexpr Vec2 operator+(const Vec2& a, const Vec2& b) { return {a.x + b.x, a.y + b.y}; }
constexpr Vec2 operator-(const Vec2& a, const Vec2& b) { return {a.x - b.x, a.y - b.y}; }
constexpr Vec2 operator*(const Vec2& a, double s) { return {a.x * s, a.y * s}; }
constexpr Vec2 operator*(double s, const Vec2& a) { return {a.x * s, a.y * s}; }
constexpr double dot(const Vec2& a, const Vec2& b) { return a.x * b.x + a.y * b.y; }
/// z component of the 3D cross product: positive when b is counter-clockwise of a.
constexpr double cross(const Vec2& a, const Vec2& b) { return a.x * b.y - a.y * b.x; }
inline double length(const Vec2& a) { return std::sqrt(dot(a, a)); }

/// Axis-aligned box; empty until a point is added.
struct Bounds3 {
  Vec3 lo{HUGE_VAL, HUGE_VAL, HUGE_VAL};
  Vec3 hi{-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};

  void extend(const Vec3& p) { lo = min(lo, p); hi = max(hi, p); }
  void extend(const Bounds3& b) { lo = min(lo, b.lo); hi = max(hi, b.hi); }
  bool empty() const { return lo.x > hi.x; }
  Vec3 diagonal() const { return empty() ? Vec3{} : hi - lo; }
  /// Largest absolute coordinate: what float rounding error scales with.
  double max_abs() const {
    return empty() ? 0.0 : std::max(max_abs_component(lo), max_abs_component(hi));
  }
  /// Whether the boxes meet, or come within `margin` of each other.
  bool overlaps(const Bounds3& b, double margin = 0) const {
    return lo.x <= b.hi.x + margin && b.lo.x <= hi.x + margin && lo.y <= b.hi.y + margin &&
           b.lo.y <= hi.y + margin && lo.z <= b.hi.z + margin && b.lo.z <= hi.z + margin;
  }
};

/// Prints at 17 significant digits so a logged value pastes into a test exactly.
std::ostream& operator<<(std::ostream& os, const Vec3& v);
std::ostream& operator<<(std::ostream& os, const Vec2& v);

}  // namespace penumbra
