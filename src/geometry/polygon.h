// Planar polygons in 3D: normals, areas, planes, local 2D frames, clipping
// and triangulation. Vertices are counter-clockwise seen from the front
// (right-hand normal); surfaces emit and receive on the front side only.
#pragma once

#include <array>
#include <algorithm>
#include <span>
#include <vector>

#include "geometry/vec.h"

namespace penumbra {

/// Newell's normal: its length is twice the polygon's area, its direction the
/// right-hand normal. Robust for non-convex and slightly non-planar polygons.
Vec3 newell_normal(std::span<const Vec3> poly);
double polygon_area(std::span<const Vec3> poly);
Vec3 polygon_centroid(std::span<const Vec3> poly);  // area centroid

struct Plane {
  Vec3 normal;          // unit
  double offset = 0;    // plane: dot(normal, x) == offset
  double signed_distance(const Vec3& p) const { return dot(normal, p) - offset; }
  static Plane through(const Vec3& point, const Vec3& unit_normal) {
    return {unit_normal, dot(unit_normal, point)};
  }
};

/// Largest distance of a vertex from the polygon's best plane (Newell normal
/// through the vertex centroid): the measure of non-planarity.
double planarity_deviation(std::span<const Vec3> poly);

/// Orthonormal frame (u, v, n) with an origin; maps the plane of a polygon to 2D.
struct Frame {
  Vec3 origin, u, v, n;
  static Frame from_normal(const Vec3& origin, const Vec3& unit_normal);
  /// u along the polygon's first edge, n its unit normal, origin its first vertex.
  static Frame from_polygon(std::span<const Vec3> poly);
  Vec2 to_local(const Vec3& p) const { return {dot(p - origin, u), dot(p - origin, v)}; }
  Vec3 to_world(const Vec2& q) const { return origin + u * q.x + v * q.y; }
};

/// A unit direction about f.n, cosine-distributed (Malley's method: a
/// uniform point of the unit disc in (u, v), lifted to the hemisphere) for
/// u1, u2 uniform in [0, 1).
Vec3 cosine_direction(const Frame& f, double u1, double u2);

/// Signed area of a 2D polygon (positive when counter-clockwise).
double signed_area(std::span<const Vec2> poly);
/// Inside test for a 2D polygon (even-odd); points on the boundary are unspecified.
bool point_in_polygon(std::span<const Vec2> poly, const Vec2& p);
/// Distance from p to the segment [a, b], in the plane or in space.
template <class V>
double segment_distance(const V& a, const V& b, const V& p) {
  const V ab = b - a;
  const double l2 = dot(ab, ab);
  const double t = l2 > 0 ? std::clamp(dot(p - a, ab) / l2, 0.0, 1.0) : 0.0;
  return length(p - (a + ab * t));
}
double segment_distance(const Vec3& a, const Vec3& b, const Vec3& p);
/// Distance from p to the boundary of the closed 2D loop (its nearest edge).
double boundary_distance(std::span<const Vec2> loop, const Vec2& p);

/// Whether some of `points` lie beyond `tol` on each side of the plane.
bool straddles(std::span<const Vec3> points, const Plane& plane, double tol);

/// Keeps the part of a polygon where signed_distance >= 0 (Sutherland–Hodgman
/// against one plane). Vertices within `eps` of the plane count as on it.
std::vector<Vec3> clip_polygon(std::span<const Vec3> poly, const Plane& plane, double eps = 0);

/// Triangulates a simple planar polygon (convex or not) by ear clipping in its
/// own plane. Returns index triples into `poly`, counter-clockwise like it.
std::vector<std::array<int, 3>> triangulate_polygon(std::span<const Vec3> poly);
std::vector<std::array<int, 3>> triangulate_polygon_2d(std::span<const Vec2> poly);

}  // namespace penumbra
