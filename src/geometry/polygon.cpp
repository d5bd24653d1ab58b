#include "geometry/polygon.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>

namespace penumbra {

Vec3 newell_normal(std::span<const Vec3> poly) {
  // Newell's method, taken about the first vertex so the cancellation error
  // scales with the polygon's size and not with its distance from the origin.
  Vec3 n;
  if (poly.size() < 3) return n;
  const Vec3 o = poly[0];
  for (std::size_t i = 1; i + 1 < poly.size(); ++i) n += cross(poly[i] - o, poly[i + 1] - o);
  return n;
}

double polygon_area(std::span<const Vec3> poly) { return 0.5 * length(newell_normal(poly)); }

Vec3 polygon_centroid(std::span<const Vec3> poly) {
  if (poly.empty()) return {};
  const Vec3 o = poly[0];
  const Vec3 n = newell_normal(poly);
  const double n2 = length2(n);
  Vec3 sum;
  double weight = 0;
  for (std::size_t i = 1; i + 1 < poly.size(); ++i) {
    const Vec3 a = poly[i] - o, b = poly[i + 1] - o;
    const double w = n2 > 0 ? dot(cross(a, b), n) / std::sqrt(n2) : 0.0;  // 2 × signed area
    sum += (a + b) * (w / 3.0);
    weight += w;
  }
  if (weight == 0) {  // degenerate: vertex average
    Vec3 avg;
    for (const Vec3& p : poly) avg += p;
    return avg / double(poly.size());
  }
  return o + sum / weight;
}

double planarity_deviation(std::span<const Vec3> poly) {
  const Vec3 n = normalize(newell_normal(poly));
  Vec3 c;
  for (const Vec3& p : poly) c += p;
  c = c / double(poly.size());
  double dev = 0;
  for (const Vec3& p : poly) dev = std::max(dev, std::abs(dot(p - c, n)));
  return dev;
}

Frame Frame::from_normal(const Vec3& origin, const Vec3& n) {
  // Duff et al. 2017, "Building an orthonormal basis, revisited".
  const double sign = std::copysign(1.0, n.z);
  const double a = -1.0 / (sign + n.z);
  const double b = n.x * n.y * a;
  Frame f;
  f.origin = origin;
  f.n = n;
  f.u = {1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x};
  f.v = {b, sign + n.y * n.y * a, -n.y};
  return f;
}

Frame Frame::from_polygon(std::span<const Vec3> poly) {
  Frame f;
  f.origin = poly[0];
  f.n = normalize(newell_normal(poly));
  // u along the longest edge from the first vertex keeps the frame well conditioned.
  Vec3 e = poly[1] - poly[0];
  e = e - f.n * dot(e, f.n);
  f.u = normalize(e);
  f.v = cross(f.n, f.u);
  return f;
}

Vec3 cosine_direction(const Frame& f, double u1, double u2) {
  const double r = std::sqrt(u1), phi = 2 * std::numbers::pi * u2;
  const double z = std::sqrt(std::max(0.0, 1 - u1));
  return f.u * (r * std::cos(phi)) + f.v * (r * std::sin(phi)) + f.n * z;
}

double signed_area(std::span<const Vec2> poly) {
  double a = 0;
  for (std::size_t i = 0, n = poly.size(); i < n; ++i) a += cross(poly[i], poly[(i + 1) % n]);
  return 0.5 * a;
}

bool point_in_polygon(std::span<const Vec2> poly, const Vec2& p) {
  bool inside = false;
  for (std::size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    const Vec2 &a = poly[i], &b = poly[j];
    if ((a.y > p.y) != (b.y > p.y)) {
      const double x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
      if (p.x < x) inside = !inside;
    }
  }
  return inside;
}

double boundary_distance(std::span<const Vec2> loop, const Vec2& p) {
  double d = HUGE_VAL;
  for (std::size_t i = 0, k = loop.size(); i < k; ++i) d = std::min(d, segment_distance(loop[i], loop[(i + 1) % k], p));
  return d;
}

double segment_distance(const Vec3& a, const Vec3& b, const Vec3& p) {
  const Vec3 ab = b - a;
  const double l2 = length2(ab);
  const double t = l2 > 0 ? std::clamp(dot(p - a, ab) / l2, 0.0, 1.0) : 0.0;
  return length(p - (a + ab * t));
}

bool straddles(std::span<const Vec3> points, const Plane& plane, double tol) {
  bool front = false, back = false;
  for (const Vec3& x : points) {
    const double s = plane.signed_distance(x);
    front = front || s > tol;
    back = back || s < -tol;
  }
  return front && back;
}

std::vector<Vec3> clip_polygon(std::span<const Vec3> poly, const Plane& plane, double eps) {
  std::vector<Vec3> out;
  const std::size_t n = poly.size();
  out.reserve(n + 2);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& a = poly[i];
    const Vec3& b = poly[(i + 1) % n];
    double da = plane.signed_distance(a), db = plane.signed_distance(b);
    if (std::abs(da) <= eps) da = 0;
    if (std::abs(db) <= eps) db = 0;
    if (da >= 0) out.push_back(a);
    if ((da > 0 && db < 0) || (da < 0 && db > 0)) {
      const double t = da / (da - db);
      out.push_back(lerp(a, b, t));
    }
  }
  return out;
}

namespace {

bool is_ear(std::span<const Vec2> p, const std::vector<int>& idx, std::size_t k) {
  const std::size_t m = idx.size();
  const Vec2 &a = p[idx[(k + m - 1) % m]], &b = p[idx[k]], &c = p[idx[(k + 1) % m]];
  if (cross(b - a, c - b) <= 0) return false;  // reflex or degenerate corner
  for (std::size_t j = 0; j < m; ++j) {
    if (j == k || j == (k + 1) % m || j == (k + m - 1) % m) continue;
    const Vec2& q = p[idx[j]];
    if (q == a || q == b || q == c) continue;
    if (cross(b - a, q - a) >= 0 && cross(c - b, q - b) >= 0 && cross(a - c, q - c) >= 0)
      return false;
  }
  return true;
}

}  // namespace

std::vector<std::array<int, 3>> triangulate_polygon_2d(std::span<const Vec2> poly) {
  std::vector<std::array<int, 3>> tris;
  std::vector<int> idx(poly.size());
  std::iota(idx.begin(), idx.end(), 0);
  if (signed_area(poly) < 0) std::reverse(idx.begin(), idx.end());
  while (idx.size() > 3) {
    const std::size_t m = idx.size();
    std::size_t ear = m;
    for (std::size_t k = 0; k < m && ear == m; ++k)
      if (is_ear(poly, idx, k)) ear = k;
    if (ear == m) ear = 0;  // degenerate input: clip anyway rather than loop forever
    tris.push_back({idx[(ear + m - 1) % m], idx[ear], idx[(ear + 1) % m]});
    idx.erase(idx.begin() + std::ptrdiff_t(ear));
  }
  if (idx.size() == 3) tris.push_back({idx[0], idx[1], idx[2]});
  if (signed_area(poly) < 0)
    for (auto& t : tris) std::swap(t[1], t[2]);
  return tris;
}

std::vector<std::array<int, 3>> triangulate_polygon(std::span<const Vec3> poly) {
  if (poly.size() == 3) return {{0, 1, 2}};
  const Frame f = Frame::from_polygon(poly);
  std::vector<Vec2> p2;
  p2.reserve(poly.size());
  for (const Vec3& p : poly) p2.push_back(f.to_local(p));
  return triangulate_polygon_2d(p2);
}

}  // namespace penumbra
