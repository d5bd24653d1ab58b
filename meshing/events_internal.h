// Internals of the critical-surface tracer (meshing/events.cpp; implemented in
// meshing/events_geometry.cpp), exposed for
// tests: clipping a critical plane to a receiver polygon, the shadow regions
// of vertex-edge wedges, and visibility trimming by sampling and bisection.
// Plain double geometry only; exactness is the arrangement's job.
#pragma once

#include <functional>
#include <span>
#include <utility>
#include <vector>

#include "geometry/polygon.h"
#include "geometry/vec.h"

namespace penumbra::events {

/// The closed half-space dot(normal, x - point) >= 0.
struct HalfSpace {
  Vec3 normal;
  Vec3 point;
  double value(const Vec3& x) const { return dot(normal, x - point); }
};

/// A piece of a trace in world coordinates.
struct Piece {
  Vec3 a, b;
};

/// A receiver polygon in its own 2D frame, for clipping lines and segments
/// lying in its plane. Non-convex polygons are fine: a line is cut at every
/// edge crossing and each gap is kept when its midpoint is inside or within
/// `tol` of the boundary (so traces running along the boundary survive).
class ReceiverClip {
 public:
  ReceiverClip(std::span<const Vec3> polygon, double tol);

  /// Pieces of the line where the plane through `point` with unit `normal`
  /// meets the receiver's plane that satisfy every constraint and lie in the
  /// polygon. Empty when the planes are parallel or the line misses the polygon.
  std::vector<Piece> trace_plane(const Vec3& normal, const Vec3& point,
                                 std::span<const HalfSpace> constraints) const;
  /// Pieces of the segment [a, b] (assumed in the receiver's plane) inside the polygon.
  std::vector<Piece> clip_segment(const Vec3& a, const Vec3& b) const;
  /// Inside or within tol of the boundary, after projection into the plane.
  bool contains(const Vec3& x) const;
  const Frame& frame() const { return frame_; }

 private:
  std::vector<Piece> clip_line(const Vec2& q0, const Vec2& d, double t0, double t1) const;
  bool contains_2d(const Vec2& q) const;

  Frame frame_;
  std::vector<Vec2> poly_;
  double tol_;
  double diameter_ = 0;  // of the 2D polygon, bounds where a line can meet it
};

/// Unit normal of the wedge plane through a point and a segment; false when
/// the apex is within `tol` of the segment's line (no plane is defined).
bool wedge_normal(const Vec3& apex, const Vec3& a, const Vec3& b, double tol, Vec3& out);

/// Shadow region of the segment [a, b] seen from `v`, within the wedge plane:
/// the points x of that plane whose segment [v, x] meets [a, b], i.e.
/// x = v + s (p - v) with p on the segment and s >= 1 (Heckbert 1992's VE
/// wedge). Three half-spaces: the two sides of the cone and "beyond [a, b]".
std::vector<HalfSpace> ve_region(const Vec3& v, const Vec3& a, const Vec3& b, const Vec3& normal);
/// Region of the EV wedge with apex w and light edge [l0, l1]: the points
/// x = w + mu (w - l) with l on the edge and mu >= 0 (the light edge seen
/// through w). Two half-spaces bounding the cone.
std::vector<HalfSpace> ev_region(const Vec3& w, const Vec3& l0, const Vec3& l1, const Vec3& normal);

/// Parameter t of the point a + t (b - a) of line (a, b) closest to the line
/// through p with direction d (their crossing when they meet), clamped to [0, 1].
double crossing_parameter(const Vec3& a, const Vec3& b, const Vec3& p, const Vec3& d);

/// Sub-intervals of [0, 1] where `visible` holds: `samples` evenly spaced
/// tests (at least 2, ends included), each change of state located by
/// `bisections` halvings. Hidden parts narrower than the sample spacing and
/// lying between two visible samples are missed (and vice versa).
std::vector<std::pair<double, double>> visible_intervals(const std::function<bool(double)>& visible,
                                                         int samples, int bisections);

}  // namespace penumbra::events
