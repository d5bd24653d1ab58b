// Independent ground truth for direct light, for the discontinuity-mesh
// tests: a brute-force double-precision segment-polygon occlusion test
// against every scene polygon (no Embree, no shaft culling, no
// backprojection) and a stratified Monte Carlo integral of the point-to-light
// form factor over the light's area.
#pragma once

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
    for (std::size_t p = 0; p < scene.polygons.size(); ++p) {
      bool skipped = false;
      for (int s : skip) skipped |= std::size_t(s) == p;
      if (skipped) continue;
      const ScenePolygon& poly = scene.polygons[p];
      Entry e;
      e.frame = Frame::from_polygon(poly.vertices);
      e.n = e.frame.n;
      e.d = dot(e.n, e.frame.origin);
      for (const Vec3& v : poly.vertices) {
        const Vec2 q = e.frame.to_local(v);
        e.loop.push_back(q);
        e.lo = {std::min(e.lo.x, q.x), std::min(e.lo.y, q.y)};
        e.hi = {std::max(e.hi.x, q.x), std::max(e.hi.y, q.y)};
      }
      entries_.push_back(std::move(e));
    }
  }

  /// The open segment: a hit counts only strictly between the ends (relative
  /// parameter in (1e-12, 1 - 1e-12)) and strictly inside the polygon
  /// (crossing number), so the surfaces a and b lie on never block.
  bool blocked(const Vec3& a, const Vec3& b) const {
    for (const Entry& e : entries_) {
      const double da = dot(e.n, a) - e.d, db = dot(e.n, b) - e.d;
      if (!((da < 0 && db > 0) || (da > 0 && db < 0))) continue;
      const double t = da / (da - db);
      if (!(t > 1e-12 && t < 1 - 1e-12)) continue;
      const Vec3 x = a + (b - a) * t;
      const Vec2 q = e.frame.to_local(x);
      if (q.x <= e.lo.x || q.x >= e.hi.x || q.y <= e.lo.y || q.y >= e.hi.y) continue;
      if (inside(e.loop, q)) return true;
    }
    return false;
  }

 private:
  struct Entry {
    Frame frame;
    Vec3 n;
    double d = 0;
    std::vector<Vec2> loop;
    Vec2 lo{HUGE_VAL, HUGE_VAL}, hi{-HUGE_VAL, -HUGE_VAL};
  };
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

/// Form factor from (p, n) to a parallelogram light (vertices v0..v3, front
/// side = its right-hand normal), by jittered stratified sampling: the light
/// is cut into per_side x per_side cells with one uniform sample each, and
/// each sample contributes K(y) * A / N with K = cos(theta) cos(theta') /
/// (pi r^2), times the brute-force visibility. The standard error is
/// estimated conservatively by treating each pair of neighbouring cells as
/// one stratum with two samples: var ~ sum over pairs of (g_a - g_b)^2.
inline McFactor mc_light_factor(const ScenePolygon& light, const BruteOcclusion& occ, const Vec3& p,
                                const Vec3& n, int per_side, std::uint64_t seed) {
  const Vec3 o = light.vertices[0];
  const Vec3 e1 = light.vertices[1] - light.vertices[0];
  const Vec3 e2 = light.vertices[3] - light.vertices[0];
  const Vec3 nl = light.normal;
  const double area = length(cross(e1, e2));
  const double w = area / (double(per_side) * double(per_side));
  Rng rng(seed);
  McFactor out;
  double var = 0, prev = 0;
  for (int j = 0; j < per_side; ++j) {
    for (int i = 0; i < per_side; ++i) {
      const double s = (i + rng.uniform()) / per_side, t = (j + rng.uniform()) / per_side;
      const Vec3 y = o + e1 * s + e2 * t;
      const Vec3 d = y - p;
      const double r2 = dot(d, d);
      const double c0 = dot(n, d), c1 = -dot(nl, d);
      double g = 0;
      if (c0 > 0 && c1 > 0) {
        const double k = c0 * c1 / (kPi * r2 * r2) * w;
        out.unoccluded += k;
        if (occ.blocked(p, y))
          ++out.blocked;
        else
          g = k;
      }
      out.factor += g;
      ++out.samples;
      if (i % 2 == 1) var += (g - prev) * (g - prev);
      prev = g;
    }
  }
  out.sigma = std::sqrt(var);
  return out;
}

}  // namespace penumbra::test
