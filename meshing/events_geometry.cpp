// Geometry of critical-surface tracing (meshing/events_internal.h): clipping
// a wedge's line to a receiver polygon, the shadow regions of VE and EV
// wedges, and locating visibility changes by bisection. Plain double.
#include <algorithm>
#include <cmath>

#include "meshing/events_internal.h"

namespace penumbra {
namespace events {

// ---- Clipping lines to a receiver polygon ------------------------------------

ReceiverClip::ReceiverClip(std::span<const Vec3> polygon, double tol)
    : frame_(Frame::from_polygon(polygon)), tol_(tol) {
  poly_.reserve(polygon.size());
  for (const Vec3& p : polygon) poly_.push_back(frame_.to_local(p));
  for (const Vec2& a : poly_)
    for (const Vec2& b : poly_) diameter_ = std::max(diameter_, length(a - b));
}

bool ReceiverClip::contains_2d(const Vec2& q) const {
  return point_in_polygon(poly_, q) || boundary_distance(poly_, q) <= tol_;
}

bool ReceiverClip::contains(const Vec3& x) const { return contains_2d(frame_.to_local(x)); }

std::vector<Piece> ReceiverClip::clip_line(const Vec2& q0, const Vec2& d, double t0, double t1) const {
  // The polygon's extent along the line bounds the search.
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  for (const Vec2& p : poly_) {
    lo = std::min(lo, dot(d, p - q0));
    hi = std::max(hi, dot(d, p - q0));
  }
  lo = std::max(lo, t0);
  hi = std::min(hi, t1);
  if (!(hi - lo > tol_)) return {};
  // Cut at every edge crossing and at every vertex within tol of the line.
  std::vector<double> cuts{lo, hi};
  const Vec2 side{-d.y, d.x};
  for (std::size_t i = 0, n = poly_.size(); i < n; ++i) {
    const Vec2 &a = poly_[i], &b = poly_[(i + 1) % n];
    const double sa = dot(side, a - q0), sb = dot(side, b - q0);
    if (std::abs(sa) <= tol_) cuts.push_back(dot(d, a - q0));
    if ((sa > tol_ && sb < -tol_) || (sa < -tol_ && sb > tol_))
      cuts.push_back(dot(d, a + (b - a) * (sa / (sa - sb)) - q0));
  }
  std::sort(cuts.begin(), cuts.end());
  std::vector<std::pair<double, double>> runs;
  for (std::size_t i = 0; i + 1 < cuts.size(); ++i) {
    const double c0 = std::max(cuts[i], lo), c1 = std::min(cuts[i + 1], hi);
    if (!(c1 > c0) || !contains_2d(q0 + d * (0.5 * (c0 + c1)))) continue;
    if (!runs.empty() && runs.back().second >= c0)
      runs.back().second = c1;
    else
      runs.emplace_back(c0, c1);
  }
  std::vector<Piece> out;
  for (const auto& [c0, c1] : runs)
    if (c1 - c0 > tol_) out.push_back({frame_.to_world(q0 + d * c0), frame_.to_world(q0 + d * c1)});
  return out;
}

std::vector<Piece> ReceiverClip::trace_plane(const Vec3& normal, const Vec3& point,
                                             std::span<const HalfSpace> constraints) const {
  // In the receiver's frame the plane is the 2D line dot(alpha, q) = beta.
  const Vec2 alpha{dot(normal, frame_.u), dot(normal, frame_.v)};
  const double a2 = dot(alpha, alpha), la = std::sqrt(a2);
  const double beta = dot(normal, point - frame_.origin);
  // The 2D origin is a polygon vertex: a line farther than the diameter misses
  // the polygon (this also rejects planes parallel to the receiver).
  if (!(a2 > 0) || std::abs(beta) > la * (diameter_ + tol_)) return {};
  const Vec2 q0 = alpha * (beta / a2);
  const Vec2 d{-alpha.y / la, alpha.x / la};
  const Vec3 x0 = frame_.to_world(q0), d3 = frame_.u * d.x + frame_.v * d.y;
  double t0 = -HUGE_VAL, t1 = HUGE_VAL;
  for (const HalfSpace& h : constraints) {
    const double v0 = h.value(x0), slope = dot(h.normal, d3);
    if (slope > 0)
      t0 = std::max(t0, -v0 / slope);
    else if (slope < 0)
      t1 = std::min(t1, -v0 / slope);
    else if (v0 < 0)
      return {};
  }
  if (!(t1 > t0)) return {};
  return clip_line(q0, d, t0, t1);
}

std::vector<Piece> ReceiverClip::clip_segment(const Vec3& a, const Vec3& b) const {
  const Vec2 qa = frame_.to_local(a), qb = frame_.to_local(b);
  const double len = length(qb - qa);
  if (!(len > tol_)) return {};
  return clip_line(qa, (qb - qa) * (1.0 / len), 0.0, len);
}

// ---- Wedges ------------------------------------------------------------------

bool wedge_normal(const Vec3& apex, const Vec3& a, const Vec3& b, double tol, Vec3& out) {
  const Vec3 c = cross(a - apex, b - apex);
  // |c| / |b - a| is the apex's distance from the segment's line.
  if (!(length(c) > tol * length(b - a))) return false;
  out = normalize(c);
  return true;
}

namespace {

/// Half-space of the wedge plane (normal m) bounded by the line through p and
/// q, on the side that holds `toward`.
HalfSpace side_of_line(const Vec3& m, const Vec3& p, const Vec3& q, const Vec3& toward) {
  Vec3 g = normalize(cross(m, q - p));
  if (dot(g, toward - p) < 0) g = -g;
  return {g, p};
}

}  // namespace

std::vector<HalfSpace> ve_region(const Vec3& v, const Vec3& a, const Vec3& b, const Vec3& m) {
  HalfSpace beyond = side_of_line(m, a, b, v);
  beyond.normal = -beyond.normal;  // the side of [a, b] away from v: s >= 1
  return {side_of_line(m, v, a, b), side_of_line(m, v, b, a), beyond};
}

std::vector<HalfSpace> ev_region(const Vec3& w, const Vec3& l0, const Vec3& l1, const Vec3& m) {
  const Vec3 d0 = w - l0, d1 = w - l1;  // the cone's edges, pointing away from the light
  return {side_of_line(m, w, w + d0, w + d1), side_of_line(m, w, w + d1, w + d0)};
}

double crossing_parameter(const Vec3& a, const Vec3& b, const Vec3& p, const Vec3& d) {
  const Vec3 e = b - a, w0 = a - p;
  const double ee = dot(e, e), ed = dot(e, d), dd = dot(d, d);
  const double denom = ee * dd - ed * ed;
  if (!(denom > 0)) return 0.5;  // parallel lines: no crossing, any point will do
  const double t = (ed * dot(d, w0) - dd * dot(e, w0)) / denom;
  return std::clamp(t, 0.0, 1.0);
}

// ---- Trimming ----------------------------------------------------------------

std::vector<std::pair<double, double>> visible_intervals(const std::function<bool(double)>& visible,
                                                         int samples, int bisections) {
  const int n = std::max(samples, 2);
  auto at = [n](int k) { return double(k) / double(n - 1); };
  auto change = [&](double lo, double hi, bool state_lo) {
    for (int i = 0; i < bisections; ++i) {
      const double mid = 0.5 * (lo + hi);
      (visible(mid) == state_lo ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
  };
  std::vector<std::pair<double, double>> out;
  bool prev = visible(0.0);
  double start = 0.0;
  for (int k = 1; k < n; ++k) {
    const bool cur = visible(at(k));
    if (cur == prev) continue;
    const double t = change(at(k - 1), at(k), prev);
    if (cur)
      start = t;
    else
      out.emplace_back(start, t);
    prev = cur;
  }
  if (prev) out.emplace_back(start, 1.0);
  return out;
}

}  // namespace events

}  // namespace penumbra
