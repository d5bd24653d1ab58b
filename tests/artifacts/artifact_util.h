// Shared helpers of the visual-artifact regression tests (tests/artifacts/):
// running the real `penumbra mesh` on the scenes in tests/artifacts/scenes/,
// reading the lit mesh back, reconstructing the radiosity on one receiver
// the way the renderer does (linear interpolation of vertex radiosity), and
// an independent exact direct light to test it against.
//
// The exact direct light here shares no code with the product's meshing or
// backprojection: each occluder is a convex solid (a group of polygons, the
// convex hull of their vertices), clipped to the slab between the point and
// the light's plane, projected centrally from the point onto the light's
// plane (a convex polygon), and the visible part of the light is the light
// minus the union of those projections, by inclusion-exclusion over convex
// intersections (Sutherland-Hodgman). Its form factor is Lambert's contour
// formula (Baum, Rushmeier & Winget 1989), written out again below.
// ArtifactTruth checks it against tests/support/direct_truth.h (brute-force
// occlusion, Monte Carlo over the light).
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "io/ply.h"
#include "scene/obj_loader.h"
#include "scene/scene.h"
#include "support/run.h"

namespace penumbra::artifact {

inline std::string scene_path(const std::string& name) {
  return test::source_path("tests/artifacts/scenes/" + name + ".obj");
}

using test::seconds_since;

/// Runs `penumbra mesh OBJ -o DIR/TAG.ply --quiet --threads 1 ARGS` and reads
/// the lit mesh back. A failed run is a test failure and gives an empty mesh.
inline Mesh penumbra_mesh(const std::string& obj, const std::string& args, const test::TempDir& dir,
                          const std::string& tag) {
  const std::string ply = dir.file(tag + ".ply");
  const test::RunResult r =
      test::run_penumbra("mesh '" + obj + "' -o '" + ply + "' --quiet --threads 1 " + args, dir);
  if (r.exit_code != 0) {
    ADD_FAILURE() << "penumbra mesh " << obj << " " << args << " exited " << r.exit_code << ": " << r.err;
    return {};
  }
  return read_ply(ply);
}

inline std::size_t vertices_on(const Mesh& m, int polygon) {
  return std::size_t(std::count(m.vertex_polygon.begin(), m.vertex_polygon.end(), polygon));
}

/// A uniform mesh (`--mesh uniform`) of the scene whose receiver has about
/// `target` vertices (within 5 %, else the closest of a few tries): since the
/// count goes as 1/max_edge^2, each try rescales max_edge by sqrt(n/target).
struct Matched {
  Mesh mesh;
  double max_edge = 0;
  std::size_t vertices = 0;
};
inline Matched matched_uniform(const std::string& obj, const std::string& args, int receiver, std::size_t target,
                               double max_edge, const test::TempDir& dir) {
  Matched best;
  double h = max_edge;
  for (int attempt = 0; attempt < 5; ++attempt) {
    char opt[64];
    std::snprintf(opt, sizeof opt, " --max-edge %.9g", h);
    Mesh m = penumbra_mesh(obj, "--mesh uniform " + args + opt, dir, "uniform" + std::to_string(attempt));
    const std::size_t n = vertices_on(m, receiver);
    auto off = [&](std::size_t k) { return std::abs(double(k) - double(target)); };
    if (best.mesh.vertex_count() == 0 || off(n) < off(best.vertices)) best = {std::move(m), h, n};
    if (off(best.vertices) <= 0.05 * double(target) || n == 0) break;
    h *= std::sqrt(double(n) / double(target));
  }
  return best;
}

// ---------------------------------------------------------------------------
// 2D convex polygon helpers (counter-clockwise loops).

using Loop = std::vector<Vec2>;

/// Keeps the part of `poly` where a.q + b >= 0.
inline Loop clip_halfplane(const Loop& poly, const Vec2& a, double b) {
  Loop out;
  const std::size_t n = poly.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Vec2 &p = poly[i], &q = poly[(i + 1) % n];
    const double dp = dot(a, p) + b, dq = dot(a, q) + b;
    if (dp >= 0) out.push_back(p);
    if ((dp >= 0) != (dq >= 0)) out.push_back(p + (q - p) * (dp / (dp - dq)));
  }
  return out;
}

/// Intersection of a polygon with a convex counter-clockwise polygon.
inline Loop clip_convex(Loop poly, const Loop& convex) {
  for (std::size_t i = 0; i < convex.size() && poly.size() >= 3; ++i) {
    const Vec2 &p = convex[i], &q = convex[(i + 1) % convex.size()];
    const Vec2 inward{-(q.y - p.y), q.x - p.x};  // left of p->q
    poly = clip_halfplane(poly, inward, -dot(inward, p));
  }
  return poly.size() >= 3 ? poly : Loop{};
}

inline double loop_area(const Loop& l) {
  double a = 0;
  for (std::size_t i = 0, n = l.size(); i < n; ++i) a += cross(l[i], l[(i + 1) % n]);
  return 0.5 * a;
}

/// Convex hull, counter-clockwise (Andrew's monotone chain).
inline Loop convex_hull(std::vector<Vec2> pts) {
  std::sort(pts.begin(), pts.end(), [](const Vec2& a, const Vec2& b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
  if (pts.size() < 3) return {};
  Loop h(2 * pts.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    while (k >= 2 && cross(h[k - 1] - h[k - 2], pts[i] - h[k - 2]) <= 0) --k;
    h[k++] = pts[i];
  }
  for (std::size_t i = pts.size() - 1, t = k + 1; i-- > 0;) {
    while (k >= t && cross(h[k - 1] - h[k - 2], pts[i] - h[k - 2]) <= 0) --k;
    h[k++] = pts[i];
  }
  h.resize(k - 1);
  return h.size() >= 3 ? h : Loop{};
}

// ---------------------------------------------------------------------------
// Exact direct light.

/// Lambert's formula: the form factor from (p, n) to a planar polygon lying
/// wholly in front of p's tangent plane, F = (1/2pi) |sum_i theta_i n.g_i|,
/// g_i the unit normal of the plane through p and edge i, theta_i its angle.
inline double lambert_factor(const Vec3& p, const Vec3& n, std::span<const Vec3> poly) {
  double s = 0;
  for (std::size_t i = 0, k = poly.size(); i < k; ++i) {
    const Vec3 a = poly[i] - p, b = poly[(i + 1) % k] - p;
    const Vec3 c = cross(a, b);
    const double lc = length(c);
    if (!(lc > 0)) continue;
    s += std::atan2(lc, dot(a, b)) * dot(n, c) / lc;
  }
  return std::abs(s) / (2 * kPi);
}

struct Direct {
  double factor = 0;      // visible part of the light
  double unoccluded = 0;  // whole light (above the horizon)
  int cls = 2;            // 0 light hidden, 1 partly visible (penumbra), 2 wholly visible
};

class ExactDirect {
 public:
  /// `bodies`: groups of polygon indices, each a convex solid (or one convex
  /// polygon); everything that can hide a light must be in one. Lights may be
  /// in bodies too (they hide other lights); a body never hides its own light.
  ExactDirect(const Scene& scene, std::vector<std::vector<int>> bodies) : scene_(scene) {
    for (const auto& group : bodies) {
      Body b;
      b.polygons = group;
      for (int p : group)
        for (const Vec3& v : scene.polygons[std::size_t(p)].vertices)
          if (std::find(b.points.begin(), b.points.end(), v) == b.points.end()) b.points.push_back(v);
      bodies_.push_back(std::move(b));
    }
  }

  /// Direct light from polygon `light` at (p, n).
  Direct light(int light, const Vec3& p, const Vec3& n) const {
    const ScenePolygon& L = scene_.polygons[std::size_t(light)];
    const Frame f = Frame::from_polygon(L.vertices);  // n = the light's front normal
    const double sp = dot(f.n, p - f.origin);         // p's height in front of the light
    Direct out;
    if (!(sp > 0)) {
      out.cls = 0;
      return out;
    }
    Loop base;
    for (const Vec3& v : L.vertices) base.push_back(f.to_local(v));
    // The horizon: keep the light where dot(n, x - p) >= 0, x = to_world(q).
    const Vec2 a{dot(n, f.u), dot(n, f.v)};
    base = clip_halfplane(base, a, dot(n, f.origin - p));
    if (base.size() < 3) {
      out.cls = 0;
      return out;
    }
    out.unoccluded = factor_of(f, base, p, n);
    std::vector<Loop> shadows;
    for (const Body& b : bodies_) {
      if (std::find(b.polygons.begin(), b.polygons.end(), light) != b.polygons.end()) continue;
      Loop s = project(b, f, p, sp);
      if (!s.empty()) s = clip_convex(s, base);
      if (!s.empty()) shadows.push_back(std::move(s));
    }
    // Inclusion-exclusion over the (convex) shadows on the light.
    double hidden_f = 0, hidden_a = 0;
    const std::size_t k = shadows.size();
    for (std::uint32_t mask = 1; mask < (1u << k); ++mask) {
      Loop region = base;
      int bits = 0;
      for (std::size_t i = 0; i < k && !region.empty(); ++i)
        if (mask & (1u << i)) region = clip_convex(region, shadows[i]), ++bits;
      if (region.empty()) continue;
      const double sign = bits % 2 ? 1.0 : -1.0;
      hidden_f += sign * factor_of(f, region, p, n);
      hidden_a += sign * loop_area(region);
    }
    out.factor = std::max(0.0, out.unoccluded - hidden_f);
    const double area = loop_area(base), rel = 1e-9;
    out.cls = hidden_a <= rel * area ? 2 : hidden_a >= (1 - rel) * area ? 0 : 1;
    if (out.cls == 0) out.factor = 0;
    return out;
  }

  /// Direct radiosity B = E + rho * sum over lights of pi Ke F (red channel:
  /// the artifact scenes are grey) at p on polygon r, and the class of the
  /// first light.
  double radiosity(int r, const Vec3& p, int* cls = nullptr, bool occlusion = true) const {
    const auto [b, open] = radiosity_pair(r, p, cls);
    return occlusion ? b : open;
  }
  /// The same, with occlusion and without (one pass).
  std::pair<double, double> radiosity_pair(int r, const Vec3& p, int* cls = nullptr) const {
    const ScenePolygon& R = scene_.polygons[std::size_t(r)];
    const Material& m = scene_.material_of(r);
    double h = 0, h_open = 0;
    bool first = true;
    for (int l : scene_.lights) {
      if (l == r) continue;
      const Direct d = light(l, p, R.normal);
      const double e = double(scene_.material_of(l).emitted_radiosity().r);
      h += e * d.factor;
      h_open += e * d.unoccluded;
      if (cls && first) *cls = d.cls;
      first = false;
    }
    const double e = double(m.emitted_radiosity().r), rho = double(m.reflectance.r);
    return {e + rho * h, e + rho * h_open};
  }

  const Scene& scene() const { return scene_; }

 private:
  struct Body {
    std::vector<int> polygons;
    std::vector<Vec3> points;
  };

  static double factor_of(const Frame& f, const Loop& region, const Vec3& p, const Vec3& n) {
    std::vector<Vec3> w;
    for (const Vec2& q : region) w.push_back(f.to_world(q));
    return lambert_factor(p, n, w);
  }

  /// The body clipped to the slab 0 <= s <= sp (1 - 1e-7) between the light's
  /// plane and p (s: height in front of the light), projected from p onto
  /// the light's plane, as a convex loop in the light's frame. Clipping a
  /// convex point set by a half-space keeps the points inside and adds where
  /// each inside-outside pair crosses the plane (a superset of the clipped
  /// hull's vertices, all within it). Near p the projection runs far out (up
  /// to ~1e7 times the distance), which only hides more of what lies beyond
  /// the light anyway; the slab left out is within 1e-7 sp of p's height.
  Loop project(const Body& b, const Frame& f, const Vec3& p, double sp) const {
    std::vector<Vec3> pts = b.points;
    auto height = [&](const Vec3& v) { return dot(f.n, v - f.origin); };
    auto clip = [&](double lo, double hi) {
      std::vector<Vec3> in, out;
      auto keep = [&](const Vec3& v) { const double s = height(v); return s >= lo && s <= hi; };
      for (const Vec3& v : pts) (keep(v) ? in : out).push_back(v);
      std::vector<Vec3> res = in;
      for (const Vec3& u : in)
        for (const Vec3& o : out) {
          const double su = height(u), so = height(o), cut = so < lo ? lo : hi;
          res.push_back(u + (o - u) * ((cut - su) / (so - su)));
        }
      pts = std::move(res);
    };
    clip(0, sp * (1 - 1e-7));
    std::vector<Vec2> q;
    for (const Vec3& v : pts) {
      const double s = height(v);
      q.push_back(f.to_local(p + (v - p) * (sp / (sp - s))));
    }
    return convex_hull(std::move(q));
  }

  const Scene& scene_;
  std::vector<Body> bodies_;
};

// ---------------------------------------------------------------------------
// Reconstruction on one receiver: what the renderer shows.

class Reconstruction {
 public:
  Reconstruction(const Mesh& m, const ScenePolygon& poly, int polygon) {
    frame_ = Frame::from_polygon(poly.vertices);
    lo_ = {HUGE_VAL, HUGE_VAL};
    hi_ = {-HUGE_VAL, -HUGE_VAL};
    for (std::size_t t = 0; t < m.triangle_count(); ++t) {
      if (m.triangle_polygon[t] != polygon) continue;
      Tri tr;
      for (int k = 0; k < 3; ++k) {
        tr.v[std::size_t(k)] = m.triangles[t][std::size_t(k)];
        tr.q[std::size_t(k)] = frame_.to_local(m.positions[std::size_t(tr.v[std::size_t(k)])]);
        tr.b[std::size_t(k)] = double(m.radiosity[std::size_t(tr.v[std::size_t(k)])].r);
        lo_ = {std::min(lo_.x, tr.q[std::size_t(k)].x), std::min(lo_.y, tr.q[std::size_t(k)].y)};
        hi_ = {std::max(hi_.x, tr.q[std::size_t(k)].x), std::max(hi_.y, tr.q[std::size_t(k)].y)};
      }
      tr.area2 = cross(tr.q[1] - tr.q[0], tr.q[2] - tr.q[0]);
      tris_.push_back(tr);
    }
    n_ = std::max<std::size_t>(1, std::size_t(std::sqrt(double(tris_.size()))));
    cells_.assign(n_ * n_, {});
    for (std::size_t i = 0; i < tris_.size(); ++i) {
      const Tri& t = tris_[i];
      const auto [x0, y0] = cell(Vec2{std::min({t.q[0].x, t.q[1].x, t.q[2].x}), std::min({t.q[0].y, t.q[1].y, t.q[2].y})});
      const auto [x1, y1] = cell(Vec2{std::max({t.q[0].x, t.q[1].x, t.q[2].x}), std::max({t.q[0].y, t.q[1].y, t.q[2].y})});
      for (std::size_t y = y0; y <= y1; ++y)
        for (std::size_t x = x0; x <= x1; ++x) cells_[y * n_ + x].push_back(i);
    }
  }

  Vec2 local(const Vec3& x) const { return frame_.to_local(x); }
  Vec3 world(const Vec2& q) const { return frame_.to_world(q); }
  std::size_t triangles() const { return tris_.size(); }

  /// The interpolated radiosity at q (in the receiver's frame), or nothing
  /// outside the mesh. Of the triangles containing q, the one it is deepest in.
  std::optional<double> at(const Vec2& q) const {
    if (q.x < lo_.x || q.y < lo_.y || q.x > hi_.x || q.y > hi_.y) return std::nullopt;
    const auto [cx, cy] = cell(q);
    double best = -1e-9, value = 0;
    bool found = false;
    for (std::size_t i : cells_[cy * n_ + cx]) {
      const Tri& t = tris_[i];
      const double l0 = cross(t.q[1] - q, t.q[2] - q) / t.area2, l1 = cross(t.q[2] - q, t.q[0] - q) / t.area2,
                   l2 = 1 - l0 - l1;
      const double depth = std::min({l0, l1, l2});
      if (depth > best) {
        best = depth;
        value = l0 * t.b[0] + l1 * t.b[1] + l2 * t.b[2];
        found = true;
      }
    }
    return found ? std::optional<double>(value) : std::nullopt;
  }
  std::optional<double> at(const Vec3& x) const { return at(local(x)); }

  /// Exact integral of the interpolated radiosity over a convex region (in
  /// the receiver's frame, counter-clockwise): each triangle clipped to it,
  /// the linear function integrated over the pieces (area times the mean of
  /// the corner values, per fan triangle).
  double integral(const Loop& region) const {
    double sum = 0;
    for (const Tri& t : tris_) {
      Loop tri{t.q[0], t.q[1], t.q[2]};
      if (t.area2 < 0) std::reverse(tri.begin(), tri.end());
      const Loop piece = clip_convex(tri, region);
      if (piece.empty()) continue;
      auto value = [&](const Vec2& q) {
        const double l0 = cross(t.q[1] - q, t.q[2] - q) / t.area2, l1 = cross(t.q[2] - q, t.q[0] - q) / t.area2;
        return l0 * t.b[0] + l1 * t.b[1] + (1 - l0 - l1) * t.b[2];
      };
      for (std::size_t i = 1; i + 1 < piece.size(); ++i) {
        const double a = 0.5 * std::abs(cross(piece[i] - piece[0], piece[i + 1] - piece[0]));
        sum += a * (value(piece[0]) + value(piece[i]) + value(piece[i + 1])) / 3;
      }
    }
    return sum;
  }

 private:
  struct Tri {
    std::array<int, 3> v;
    std::array<Vec2, 3> q;
    std::array<double, 3> b;
    double area2 = 0;
  };
  std::pair<std::size_t, std::size_t> cell(const Vec2& q) const {
    auto idx = [&](double x, double lo, double hi) {
      const double t = (x - lo) / std::max(hi - lo, 1e-300) * double(n_);
      return std::size_t(std::clamp(t, 0.0, double(n_ - 1)));
    };
    return {idx(q.x, lo_.x, hi_.x), idx(q.y, lo_.y, hi_.y)};
  }

  Frame frame_;
  Vec2 lo_, hi_;
  std::vector<Tri> tris_;
  std::size_t n_ = 1;
  std::vector<std::vector<std::size_t>> cells_;
};

/// Midpoint-rule integral of f over the rectangle [x0, x1] x [y0, y1] of a
/// receiver's frame, nx x ny cells.
template <class F>
double integrate_rect(F&& f, double x0, double x1, double y0, double y1, int nx, int ny) {
  double s = 0;
  const double hx = (x1 - x0) / nx, hy = (y1 - y0) / ny;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) s += f(Vec2{x0 + (i + 0.5) * hx, y0 + (j + 0.5) * hy});
  return s * hx * hy;
}

inline Loop rect(double x0, double x1, double y0, double y1) { return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}; }

/// The artifact scenes (tests/artifacts/scenes/NAME.obj), the convex
/// occluders of each for ExactDirect, and the receivers it is checked on.
struct SceneInfo {
  std::string name;
  std::vector<std::vector<int>> bodies;
  std::vector<int> receivers;
};
inline const std::vector<SceneInfo>& artifact_scenes() {
  static const std::vector<SceneInfo> s{
      {"blocky_shadow", {{2}}, {0}},
      {"mach_bands", {{2}}, {0}},
      {"thin_features", {{2, 3, 4, 5, 6}, {7, 8, 9, 10, 11, 12}}, {0}},
      {"wall_spot", {}, {0}},
      {"contact_box", {{2, 3, 4, 5, 6}}, {0}},
      {"tiled_floor", {{6, 7, 8, 9, 10}}, {0, 1, 2}},
  };
  return s;
}
inline const SceneInfo& scene_info(const std::string& name) {
  for (const SceneInfo& s : artifact_scenes())
    if (s.name == name) return s;
  throw std::runtime_error("no artifact scene " + name);
}

/// One line of figures, greppable in the test log.
inline void figure(const std::string& text) { std::printf("[ figures  ] %s\n", text.c_str()); }

}  // namespace penumbra::artifact
