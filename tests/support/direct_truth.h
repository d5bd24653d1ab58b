// Independent ground truth for direct light and visibility: a brute-force
// double-precision segment-polygon occlusion test against every scene
// polygon (no Embree, no shaft culling, no backprojection) and stratified
// Monte Carlo integrals of the point-to-light form factor over the light's
// area (a parallelogram, or any convex polygon by its fan triangles).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include "geometry/polygon.h"
#include "scene/scene.h"
#include "util/random.h"

namespace penumbra::test {

/// Every scene polygon (but those skipped) as a plane, a 2D frame and a
/// loop; blocked(a, b) says whether the open segment (a, b) passes through
/// the interior of one of them.
class BruteOcclusion {
 public:
  explicit BruteOcclusion(const Scene& scene, std::span<const int> skip = {}) {
    for (std::size_t p = 0; p < scene.polygons.size(); ++p)
      if (std::find(skip.begin(), skip.end(), int(p)) == skip.end()) entries_.push_back(entry(scene, p));
  }

  /// The open segment: a hit counts only strictly between the ends (relative
  /// parameter in (1e-12, 1 - 1e-12)) and strictly inside the polygon
  /// (crossing number), so the surfaces a and b lie on never block.
  bool blocked(const Vec3& a, const Vec3& b) const {
    return std::any_of(entries_.begin(), entries_.end(), [&](const Entry& e) { return crosses(e, a, b); });
  }

  /// Every polygon (scene index) the open segment (a, b) passes through.
  std::vector<int> blockers(const Vec3& a, const Vec3& b) const {
    std::vector<int> out;
    for (const Entry& e : entries_)
      if (crosses(e, a, b)) out.push_back(e.polygon);
    return out;
  }

 private:
  struct Entry {
    int polygon = -1;
    Frame frame;
    Vec3 n;
    double d = 0;
    std::vector<Vec2> loop;
    Vec2 lo{HUGE_VAL, HUGE_VAL}, hi{-HUGE_VAL, -HUGE_VAL};
  };
  static Entry entry(const Scene& scene, std::size_t p) {
    const ScenePolygon& poly = scene.polygons[p];
    Entry e;
    e.polygon = int(p);
    e.frame = Frame::from_polygon(poly.vertices);
    e.n = e.frame.n;
    e.d = dot(e.n, e.frame.origin);
    for (const Vec3& v : poly.vertices) {
      const Vec2 q = e.frame.to_local(v);
      e.loop.push_back(q);
      e.lo = {std::min(e.lo.x, q.x), std::min(e.lo.y, q.y)};
      e.hi = {std::max(e.hi.x, q.x), std::max(e.hi.y, q.y)};
    }
    return e;
  }
  static bool crosses(const Entry& e, const Vec3& a, const Vec3& b) {
    const double da = dot(e.n, a) - e.d, db = dot(e.n, b) - e.d;
    if (!((da < 0 && db > 0) || (da > 0 && db < 0))) return false;
    const double t = da / (da - db);
    if (!(t > 1e-12 && t < 1 - 1e-12)) return false;
    const Vec2 q = e.frame.to_local(a + (b - a) * t);
    if (q.x <= e.lo.x || q.x >= e.hi.x || q.y <= e.lo.y || q.y >= e.hi.y) return false;
    return inside(e.loop, q);
  }
  static bool inside(const std::vector<Vec2>& loop, const Vec2& q) {
    bool in = false;
    for (std::size_t i = 0, k = loop.size(), j = k - 1; i < k; j = i++) {
      const Vec2 &a = loop[i], &b = loop[j];
      if ((a.y > q.y) != (b.y > q.y) && q.x < (b.x - a.x) * (q.y - a.y) / (b.y - a.y) + a.x) in = !in;
    }
    return in;
  }
  std::vector<Entry> entries_;
};

struct McFactor {
  double factor = 0;      // visibility-weighted form factor (estimate)
  double sigma = 0;       // conservative standard error of `factor`
  double unoccluded = 0;  // the same integral without visibility
  std::uint64_t blocked = 0, samples = 0;
};

/// One light sample y (cell weight w = cell area) seen from (p, n): adds its
/// kernel K(y) w = cos cos' / (pi r^2) w to `unoccluded` and returns it times
/// the brute-force visibility; nothing behind either surface.
inline double add_light_sample(McFactor& out, const BruteOcclusion& occ, const Vec3& p, const Vec3& n, const Vec3& y,
                               const Vec3& nl, double w) {
  const Vec3 d = y - p;
  const double r2 = dot(d, d);
  const double c0 = dot(n, d), c1 = -dot(nl, d);
  ++out.samples;
  if (!(c0 > 0 && c1 > 0 && r2 > 0)) return 0;
  const double k = c0 * c1 / (kPi * r2 * r2) * w;
  out.unoccluded += k;
  if (!occ.blocked(p, y)) return k;
  ++out.blocked;
  return 0;
}

/// per_side x per_side jittered strata of the unit square, one uniform
/// sample each, mapped to the light by `at(s, t)`, each of weight w. The
/// standard error is estimated conservatively by treating each pair of
/// neighbouring cells as one stratum with two samples: var ~ sum over pairs
/// of (g_a - g_b)^2 (added to *var).
template <class At>
void sample_strata(McFactor& out, double* var, const BruteOcclusion& occ, const Vec3& p, const Vec3& n,
                   const Vec3& nl, double w, int per_side, Rng& rng, At&& at) {
  double prev = 0;
  for (int j = 0; j < per_side; ++j)
    for (int i = 0; i < per_side; ++i) {
      const double s = (i + rng.uniform()) / per_side, t = (j + rng.uniform()) / per_side;
      const double g = add_light_sample(out, occ, p, n, at(s, t), nl, w);
      out.factor += g;
      if (i % 2 == 1) *var += (g - prev) * (g - prev);
      prev = g;
    }
}

/// Form factor from (p, n) to a parallelogram light (vertices v0..v3, front
/// side = its right-hand normal), by jittered stratified sampling: the light
/// is cut into per_side x per_side cells with one uniform sample each, and
/// each sample contributes K(y) * A / N, times the brute-force visibility.
inline McFactor mc_light_factor(const ScenePolygon& light, const BruteOcclusion& occ, const Vec3& p,
                                const Vec3& n, int per_side, std::uint64_t seed) {
  const Vec3 o = light.vertices[0];
  const Vec3 e1 = light.vertices[1] - light.vertices[0];
  const Vec3 e2 = light.vertices[3] - light.vertices[0];
  const double w = length(cross(e1, e2)) / (double(per_side) * double(per_side));
  Rng rng(seed);
  McFactor out;
  double var = 0;
  sample_strata(out, &var, occ, p, n, light.normal, w, per_side, rng,
                [&](double s, double t) { return o + e1 * s + e2 * t; });
  out.sigma = std::sqrt(var);
  return out;
}

/// Form factor from (p, n) to the front of a convex light, with p's
/// visibility of each sample decided by `occ` (which must not hold the light
/// itself): the light's fan triangles each get per_side^2 jittered strata of
/// the unit square, mapped to the triangle by the area-preserving square-to-
/// triangle map (so the strata stay equal-area strata).
inline McFactor mc_polygon_factor(const ScenePolygon& light, const BruteOcclusion& occ, const Vec3& p, const Vec3& n,
                                  int per_side, std::uint64_t seed) {
  McFactor out;
  Rng rng(seed);
  double var = 0;
  for (std::size_t k = 1; k + 1 < light.vertices.size(); ++k) {
    const Vec3 &a = light.vertices[0], &b = light.vertices[k], &c = light.vertices[k + 1];
    const double w = 0.5 * length(cross(b - a, c - a)) / (double(per_side) * double(per_side));
    sample_strata(out, &var, occ, p, n, light.normal, w, per_side, rng, [&](double u, double v) {
      const double su = std::sqrt(u);
      return a * (1 - su) + b * (su * (1 - v)) + c * (su * v);
    });
  }
  out.sigma = std::sqrt(var);
  return out;
}

/// Brute-force direct light from every light of a scene: each light's
/// occlusion by every polygon but that light.
class LightTruth {
 public:
  explicit LightTruth(const Scene& scene) : scene_(scene) {
    for (int l : scene.lights) {
      const std::vector<int> skip{l};
      occ_.emplace_back(scene, skip);
    }
  }
  struct Value {
    double irradiance = 0;  // H, W/m^2 (red channel)
    double sigma = 0;
    std::uint64_t blocked = 0, samples = 0;
  };
  /// H at p (on polygon `receiver`, normal n) from every light.
  Value at(const Vec3& p, int receiver, int per_side, std::uint64_t seed) const {
    Value out;
    const Vec3& n = scene_.polygons[std::size_t(receiver)].normal;
    double var = 0;
    for (std::size_t k = 0; k < scene_.lights.size(); ++k) {
      const int l = scene_.lights[k];
      if (l == receiver) continue;  // a planar polygon does not light itself
      const double e = double(scene_.material_of(l).emission.r) * kPi;
      const McFactor f =
          mc_polygon_factor(scene_.polygons[std::size_t(l)], occ_[k], p, n, per_side, hash_ids(seed, std::uint64_t(l)));
      out.irradiance += e * f.factor;
      var += e * e * f.sigma * f.sigma;
      out.blocked += f.blocked;
      out.samples += f.samples;
    }
    out.sigma = std::sqrt(var);
    return out;
  }

 private:
  const Scene& scene_;
  std::vector<BruteOcclusion> occ_;
};

}  // namespace penumbra::test
