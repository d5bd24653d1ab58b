// Point-to-polygon form factors by Lambert's contour formula, as used for
// radiosity by Baum, Rushmeier & Winget 1989 ("Improving radiosity solutions
// through the use of analytically determined form-factors", SIGGRAPH '89) and
// in Heckbert's thesis ("Simulating global illumination using adaptive
// meshing", UC Berkeley 1991):
//
//   F(p, n -> P) = 1/(2 pi) | sum_i beta_i (n . gamma_i) |,
//   beta_i = angle subtended at p by edge i, gamma_i = unit normal of the plane
//   through p and edge i.
//
// The formula assumes P lies entirely in front of the differential area, so P
// is first clipped to that half-space (as BRW89 do for polygons crossing the
// receiver's plane). What is left are the configurations where p lies on P's
// plane: on an edge, at a vertex, or on an edge created by the clip. There the
// value is defined as a one-sided limit (approach_direction()), computed edge
// by edge (edge_term()).
#include "radiosity/form_factor.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "geometry/polygon.h"
#include "scene/scene.h"
#include "util/random.h"
#include "visibility/visibility.h"

namespace penumbra {
namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();

// Every length comparison below uses one tolerance, 64 ulps of the
// configuration's scale. The scale is the larger of the largest absolute
// coordinate (a difference v - p of two stored points is only known to about
// eps * |coordinate|, which is what translating a scene far from the origin
// costs) and the polygon's size (the error of everything derived from the
// polygon: clip points, its normal, cross products of edge vectors). 64 ulps
// covers the few roundings of a point computed to lie on an edge (a mesh vertex
// interpolated along it, a clip point) with a wide margin, and is still
// 1e-14 of the geometry: no point meant to be off an edge is treated as on it.
constexpr double kToleranceUlps = 64;

double length_tolerance(const Vec3& p, std::span<const Vec3> poly) {
  Bounds3 box;
  for (const Vec3& v : poly) box.extend(v);
  const double scale = std::max({max_abs_component(p), box.max_abs(), length(box.diagonal())});
  return kToleranceUlps * kEps * scale;
}

bool all_finite(const Vec3& p, const Vec3& n, std::span<const Vec3> poly) {
  if (!is_finite(p) || !is_finite(n)) return false;
  for (const Vec3& v : poly)
    if (!is_finite(v)) return false;
  return true;
}

/// The part of `poly` in front of the plane through p with unit normal n,
/// without repeated vertices (the clip duplicates vertices lying on the plane,
/// and a zero-length edge has no direction to take a limit along).
std::vector<Vec3> front_part(const Vec3& p, const Vec3& n, std::span<const Vec3> poly, double tol) {
  std::vector<Vec3> clipped = clip_polygon(poly, Plane::through(p, n), tol);
  std::vector<Vec3> out;
  out.reserve(clipped.size());
  for (const Vec3& v : clipped)
    if (out.empty() || distance(out.back(), v) > tol) out.push_back(v);
  while (out.size() > 1 && distance(out.front(), out.back()) <= tol) out.pop_back();
  return out;
}

/// Largest height of the polygon above the receiver plane; a polygon that does
/// not rise above it (lies in it, or touches it along an edge) has factor 0.
double max_height(const Vec3& p, const Vec3& n, std::span<const Vec3> poly) {
  double h = 0;
  for (const Vec3& v : poly) h = std::max(h, dot(v - p, n));
  return h;
}

/// Direction d along which p is moved to define the factor when p lies on the
/// polygon's plane (F is discontinuous there): F(p) = lim F(p + t d), t -> 0+.
///
/// - d is tangent to the receiver (d . n = 0), so the clipped polygon does not
///   change along the path and the limit can be taken edge by edge.
/// - d points to the polygon's FRONT side (d . m > 0, m its right-hand normal).
///   In a consistently oriented closed model (a room, the inside of a box) a
///   receiver sharing an edge with the polygon lies on that polygon's front
///   side, so this is the limit taken from inside the receiver; it is also the
///   side a light emits to (point_front_form_factor). When the polygon is
///   perpendicular to the receiver (the wall meeting a ceiling light) the side
///   does not matter: reflecting in the polygon's plane keeps n, the polygon
///   and p, so both limits agree (0.5 at an edge midpoint).
/// - d is never in the polygon's plane (d . m = |m_t| > 0), so p + t d is off
///   the plane and every edge term has a limit: no second perturbation needed.
/// - When p is at a vertex from which an edge runs along the receiver plane,
///   that edge's direction is added (it lies in both planes, so it is
///   orthogonal to m_t and d . m is unchanged). At the corner of a box this is
///   the diagonal into the receiver face, for which the five faces seen from
///   the corner sum to 1: each wall gets 3/8 instead of the 1/4 seen from the
///   receiver's edge. (At corners that are not right angles no direction
///   known from p, n and one polygon can make every polygon agree; callers that
///   need exact closure there must evaluate at a point inside the receiver.)
Vec3 approach_direction(const Vec3& p, const Vec3& n, const Vec3& m, std::span<const Vec3> poly, double tol) {
  const Vec3 mt = m - n * dot(m, n);  // the polygon's normal, tangent to the receiver
  const double lt = length(mt);
  // lt == 0: the polygon is parallel to the receiver. Then p is never in its
  // plane (a polygon in the receiver plane was rejected as not rising above
  // it), no edge passes through p and d is not used: any tangent will do.
  Vec3 d = lt > 0 ? mt / lt : Frame::from_normal(p, n).u;
  const std::size_t k = poly.size();
  for (std::size_t i = 0; i < k; ++i) {
    if (distance(poly[i], p) > tol) continue;
    for (const Vec3& w : {poly[(i + 1) % k], poly[(i + k - 1) % k]}) {
      if (std::abs(dot(w - p, n)) <= tol) {
        d = normalize(d + normalize(w - p));
        break;
      }
    }
    break;
  }
  return d;
}

/// The term beta (n . gamma) of the edge from p + a0 to p + b0, or its limit
/// for p moving along d (approach_direction) when p lies on the edge.
double edge_term(const Vec3& a0, const Vec3& b0, const Vec3& n, const Vec3& d, double tol) {
  const bool a_at_p = length(a0) <= tol, b_at_p = length(b0) <= tol;
  if (a_at_p && b_at_p) return 0;  // no length left: subtends nothing
  if (!a_at_p && !b_at_p) {
    const Vec3 c = cross(a0, b0);
    const double lc = length(c);
    const Vec3 e = b0 - a0;
    // |a0 x b0| / |e| is the distance from p to the edge's line.
    if (lc <= tol * length(e)) {
      // p on the line beyond an end: a0 and b0 point the same way, beta = 0.
      if (dot(a0, b0) > 0) return 0;
      // p inside the edge: a0, b0 antiparallel. With a = a0 - t d, b = b0 - t d,
      // a x b = t (e x d) exactly (a0 x b0 = 0), so gamma -> unit(e x d), and
      // beta -> pi. e x d != 0: e is in the polygon's plane, d is not.
      return kPi * dot(n, normalize(cross(e, d)));
    }
    // Regular edge. beta = atan2(|a x b|, a . b) is accurate at every angle;
    // acos of the normalised dot product loses half the digits near 0 and pi.
    return std::atan2(lc, dot(a0, b0)) * dot(n, c) / lc;
  }
  // p at one end: that end's direction from p + t d is -d (t -> 0), the other
  // end's tends to the fixed vector. Their cross product is not zero: d is off
  // the polygon's plane, the other end is in it.
  const Vec3 a = a_at_p ? -d : a0, b = b_at_p ? -d : b0;
  const Vec3 c = cross(a, b);
  const double lc = length(c);
  if (lc == 0) return 0;
  return std::atan2(lc, dot(a, b)) * dot(n, c) / lc;
}

double contour_sum(const Vec3& p, const Vec3& n, std::span<const Vec3> poly, const Vec3& d, double tol) {
  double sum = 0;
  for (std::size_t i = 0, k = poly.size(); i < k; ++i)
    sum += edge_term(poly[i] - p, poly[(i + 1) % k] - p, n, d, tol);
  // |sum| <= 2 pi up to rounding; the clamp keeps a polygon covering the
  // whole hemisphere from reporting 1 + 1 ulp.
  return std::min(1.0, std::abs(sum) / (2 * kPi));
}

/// F for a unit receiver normal n, a polygon with unit normal m (which side is
/// its front) and the shared tolerance.
double contour_factor(const Vec3& p, const Vec3& n, std::span<const Vec3> poly, const Vec3& m, double tol) {
  double lowest = HUGE_VAL, highest = 0;
  for (const Vec3& v : poly) {
    const double h = dot(v - p, n);
    lowest = std::min(lowest, h);
    highest = std::max(highest, h);
  }
  if (highest <= tol) return 0;  // nothing rises above the receiver's plane
  if (lowest > tol) {
    // Wholly in front (the common case): no clip. No vertex or edge can pass
    // through p (they are above its plane), so the approach direction is never
    // used and repeated vertices only make zero terms.
    return contour_sum(p, n, poly, n, tol);
  }
  const std::vector<Vec3> front = front_part(p, n, poly, tol);
  if (front.size() < 3 || max_height(p, n, front) <= tol) return 0;
  return contour_sum(p, n, front, approach_direction(p, n, m, front, tol), tol);
}

}  // namespace

double point_polygon_form_factor(const Vec3& p, const Vec3& n, std::span<const Vec3> poly) {
  // Non-finite input would make NaN; it has no factor to report.
  if (poly.size() < 3 || !all_finite(p, n, poly)) return 0;
  const Vec3 un = normalize(n), m = normalize(newell_normal(poly));
  if (length2(un) == 0 || length2(m) == 0) return 0;  // no receiver / zero-area polygon
  return contour_factor(p, un, poly, m, length_tolerance(p, poly));
}

namespace {

/// Radon's 7-point rule of degree 5 over a triangle (Radon 1948; Stroud
/// 1971, T2:5-1): the centroid (weight 9/40) and two orbits of three points
/// (a, b, b) in barycentric coordinates, b = (6 -+ sqrt 15) / 21. Returns the
/// weighted sum of f, whose weights sum to 1 (times the area: the integral).
template <class T, class F>
T radon_rule(const std::array<Vec3, 3>& tri, F&& f) {
  static constexpr double kS = 3.872983346207417;  // sqrt(15)
  struct Orbit { double a, b, w; };
  static constexpr Orbit kOrbits[2] = {{1 - 2 * (6 - kS) / 21, (6 - kS) / 21, (155 - kS) / 1200},
                                       {1 - 2 * (6 + kS) / 21, (6 + kS) / 21, (155 + kS) / 1200}};
  T sum = f((tri[0] + tri[1] + tri[2]) / 3.0) * 0.225;
  for (const Orbit& o : kOrbits)
    for (std::size_t k = 0; k < 3; ++k)
      sum += f(tri[k] * o.a + tri[(k + 1) % 3] * o.b + tri[(k + 2) % 3] * o.b) * o.w;
  return sum;
}

/// The differential kernel cos cos' / r^2 (without 1 / pi) from (p, n) to a
/// point y of a surface with normal m facing p; 0 behind either.
double front_kernel(const Vec3& p, const Vec3& n, const Vec3& y, const Vec3& m) {
  const Vec3 d = y - p;
  const double r2 = dot(d, d);
  return r2 > 0 ? std::max(0.0, dot(n, d)) * std::max(0.0, -dot(m, d)) / (r2 * r2) : 0.0;
}

double triangle_area(const std::array<Vec3, 3>& tri) { return 0.5 * length(cross(tri[1] - tri[0], tri[2] - tri[0])); }

}  // namespace

double far_triangle_form_factor(const Vec3& p, const Vec3& n, const std::array<Vec3, 3>& tri, const Vec3& tri_normal) {
  const double sum = radon_rule<double>(tri, [&](const Vec3& y) { return front_kernel(p, n, y, tri_normal); });
  return sum * (triangle_area(tri) / kPi);
}

FactorMoment triangle_factor_moment(const Vec3& p, const Vec3& n, const std::array<Vec3, 3>& tri,
                                    const Vec3& tri_normal) {
  // One rule, the same seven kernel values for the factor and the moment.
  struct Sum {
    double f = 0;
    Vec3 w;
    Sum operator*(double s) const { return {f * s, w * s}; }
    Sum& operator+=(const Sum& o) { f += o.f, w += o.w; return *this; }
  };
  const Vec3 c = (tri[0] + tri[1] + tri[2]) / 3.0;
  const Sum sum = radon_rule<Sum>(tri, [&](const Vec3& y) {
    const double k = front_kernel(p, n, y, tri_normal);
    return Sum{k, (y - c) * k};
  });
  const double scale = triangle_area(tri) / kPi;
  return {sum.f * scale, sum.w * scale};
}

double point_front_form_factor(const Vec3& p, const Vec3& n, std::span<const Vec3> poly,
                               const Vec3& poly_normal) {
  if (poly.size() < 3 || !all_finite(p, n, poly) || !is_finite(poly_normal)) return 0;
  const Vec3 un = normalize(n), m = normalize(poly_normal);
  if (length2(un) == 0 || length2(m) == 0) return 0;
  const double tol = length_tolerance(p, poly);
  // Height of p above the polygon's plane, measured from the vertex average.
  // A point on the plane (within the rounding tolerance plus the polygon's own
  // non-planarity, which scenes allow up to SceneTolerances::planarity) is not
  // behind it: its value is the limit from the front side, which is the side
  // contour_factor approaches from. That keeps the perpendicular wall's 0.5 at
  // the light's edge; elsewhere on the plane the limit is 0 (outside the light)
  // or the factor just in front of it (inside it).
  Vec3 c;
  for (const Vec3& v : poly) c += v;
  c = c / double(poly.size());
  double planarity = 0;
  for (const Vec3& v : poly) planarity = std::max(planarity, std::abs(dot(v - c, m)));
  if (dot(p - c, m) < -(tol + planarity)) return 0;
  return contour_factor(p, un, poly, m, tol);
}

namespace {

/// Area-preserving map of the unit square onto a triangle (Shirley 1992;
/// Pharr et al., PBRT §13.6.5): jittered strata of the square map to strata of
/// equal area on the triangle.
Vec3 square_to_triangle(const Vec3& a, const Vec3& b, const Vec3& c, double u, double v) {
  const double su = std::sqrt(u);
  return a * (1 - su) + b * (su * (1 - v)) + c * (su * v);
}

struct LightSample {
  Vec3 x;
  double area = 0;  // the sample's share of the light's area
};

/// Stratified points on the light: the sample count is shared among its
/// triangles in proportion to their area (at least one each), and each
/// triangle's k samples are a jittered nx x ny grid (nx = ceil(sqrt k),
/// ny = ceil(k / nx), so slightly more than k when k is not a product).
std::vector<LightSample> light_samples(const ScenePolygon& light, int samples, Rng& rng) {
  const auto& v = light.vertices;
  const auto tris = triangulate_polygon(v);
  std::vector<double> area(tris.size());
  double total = 0;
  for (std::size_t t = 0; t < tris.size(); ++t) {
    const Vec3& a = v[std::size_t(tris[t][0])];
    area[t] = 0.5 * length(cross(v[std::size_t(tris[t][1])] - a, v[std::size_t(tris[t][2])] - a));
    total += area[t];
  }
  std::vector<LightSample> out;
  if (total <= 0) return out;
  for (std::size_t t = 0; t < tris.size(); ++t) {
    const int count = std::max(1, int(std::lround(samples * area[t] / total)));
    const int nx = int(std::ceil(std::sqrt(double(count))));
    const int ny = (count + nx - 1) / nx;
    const Vec3 &a = v[std::size_t(tris[t][0])], &b = v[std::size_t(tris[t][1])],
               &c = v[std::size_t(tris[t][2])];
    const double share = area[t] / double(nx * ny);
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix) {
        const double u = (ix + rng.uniform()) / nx, w = (iy + rng.uniform()) / ny;
        out.push_back({square_to_triangle(a, b, c, u, w), share});
      }
  }
  return out;
}

}  // namespace

double point_light_factor(const Vec3& p, const Vec3& n, const ScenePolygon& light, const Visibility& vis,
                          int samples, std::uint64_t seed) {
  const double exact = point_front_form_factor(p, n, light.vertices, light.normal);
  if (samples <= 0 || exact == 0) return exact;
  Rng rng(seed);
  const std::vector<LightSample> pts = light_samples(light, samples, rng);
  const Vec3 un = normalize(n);
  // Visible fraction weighted by the form-factor kernel cos cos / r^2 (times
  // the sample's area), so F_exact * fraction estimates the shadowed factor
  // with the exact factor's accuracy when nothing is in the way.
  double sum_w = 0, sum_wv = 0;
  for (const LightSample& s : pts) {
    const Vec3 r = s.x - p;
    const double r2 = length2(r);
    if (r2 == 0) continue;
    const double cos_p = std::max(0.0, dot(un, r)), cos_x = std::max(0.0, -dot(light.normal, r));
    const double w = cos_p * cos_x / (r2 * r2) * s.area;  // cos cos / r^2 (r unnormalised)
    if (w <= 0) continue;
    sum_w += w;
    if (!vis.occluded(p, s.x)) sum_wv += w;
  }
  if (sum_w > 0) return exact * sum_wv / sum_w;
  // Every sample has zero kernel although the exact factor is not zero: p is
  // on the light's plane (at its edge, where the exact factor is a one-sided
  // limit). Estimate the visible fraction by area instead of returning 0,
  // which would leave a dark seam where a wall meets a flush light.
  double sum_a = 0, sum_av = 0;
  for (const LightSample& s : pts) {
    if (dot(un, s.x - p) < 0 || s.x == p) continue;
    sum_a += s.area;
    if (!vis.occluded(p, s.x)) sum_av += s.area;
  }
  return sum_a > 0 ? exact * sum_av / sum_a : 0.0;
}

}  // namespace penumbra
