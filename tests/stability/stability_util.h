// Helpers of the hard-case suite (tests/stability/test_stability.cpp): every
// invariant one run of the pipeline must keep, checked on any scene.
//  - the mesh is a valid, conforming partition of every polygon (adapted
//    from tests/test_discontinuity.cpp, with tolerances scaled to the
//    scene's size and coordinate magnitude, and a polygon-bucketed T-vertex
//    search so meshes of tens of thousands of vertices stay cheap);
//  - vertex radiosity is finite;
//  - direct light at vertices agrees with an independent brute-force truth
//    (BruteOcclusion of tests/direct_truth.h, stratified Monte Carlo over any
//    convex light polygon, every light, each light's own visibility);
//  - no energy gain, and identical lit-PLY bytes on repeats and thread counts.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <map>
#include <set>
#include <span>
#include <string>
#include <vector>

#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include "direct_truth.h"
#include "geometry/mesh.h"
#include "geometry/polygon.h"
#include "io/ply.h"
#include "pipeline/pipeline.h"
#include "radiosity/form_factor.h"
#include "scene/scene.h"
#include "test_util.h"
#include "util/random.h"

namespace penumbra::stability {

/// The distance below which two points of the mesh are "the same" for the
/// checks here: 1e-9 of the scene's size, or a few of the scene's own length
/// tolerances where coordinates are far from the origin (a vertex rebuilt
/// from a 2D frame at 1e5 carries ulps of 1e5, not of the scene's size).
inline double check_tolerance(const Scene& scene) {
  return std::max(scene.size() * 1e-9, 8 * SceneTolerances::of(scene).length);
}

inline std::vector<Vec2> loop_in(const ScenePolygon& poly, const Frame& f) {
  std::vector<Vec2> loop;
  for (const Vec3& v : poly.vertices) loop.push_back(f.to_local(v));
  return loop;
}

inline double outline_distance(const std::vector<Vec2>& loop, const Vec2& q) {
  double d = HUGE_VAL;
  for (std::size_t i = 0; i < loop.size(); ++i) d = std::min(d, segment_distance(loop[i], loop[(i + 1) % loop.size()], q));
  return d;
}

inline bool on_outline_edge(const ScenePolygon& poly, const Vec3& a, const Vec3& b, double tol) {
  const auto& v = poly.vertices;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const Vec3 &p = v[i], &q = v[(i + 1) % v.size()];
    if (segment_distance(p, q, a) <= tol && segment_distance(p, q, b) <= tol) return true;
  }
  return false;
}

struct PartitionFigures {
  double thinnest = HUGE_VAL;  // smallest 2A / longest_edge^2 (~ smallest angle, radians)
  std::size_t triangles = 0;
};

/// Every triangle on its polygon's plane and inside it (vertices within tol
/// of it, centroid strictly inside), counter-clockwise about the polygon's
/// normal with positive area, no directed edge used twice, and the areas of
/// each polygon's triangles summing to its area (relative 1e-8: the sum of
/// thousands of triangle areas computed from coordinates far from the
/// origin). Returns the thinnest triangle for the figures.
inline PartitionFigures expect_valid_partition(const Scene& scene, const Mesh& mesh, const std::string& what) {
  PartitionFigures out;
  out.triangles = mesh.triangle_count();
  EXPECT_EQ(mesh.vertex_polygon.size(), mesh.vertex_count()) << what;
  EXPECT_EQ(mesh.triangle_polygon.size(), mesh.triangle_count()) << what;
  if (mesh.vertex_polygon.size() != mesh.vertex_count() || mesh.triangle_polygon.size() != mesh.triangle_count())
    return out;
  const double tol = check_tolerance(scene);
  std::vector<double> area(scene.polygons.size(), 0.0);
  std::vector<Frame> frames;
  std::vector<std::vector<Vec2>> loops;
  for (const auto& poly : scene.polygons) {
    frames.push_back(Frame::from_polygon(poly.vertices));
    loops.push_back(loop_in(poly, frames.back()));
  }
  std::set<std::pair<int, int>> directed;
  std::size_t bad_plane = 0, bad_inside = 0, bad_orient = 0, bad_poly = 0, dup_edges = 0, bad_index = 0;
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
    const int p = mesh.triangle_polygon[t];
    if (p < 0 || std::size_t(p) >= scene.polygons.size()) {
      ++bad_index;
      continue;
    }
    const auto& poly = scene.polygons[std::size_t(p)];
    const auto& f = mesh.triangles[t];
    bool indices_ok = true;
    for (int k = 0; k < 3; ++k) indices_ok &= f[std::size_t(k)] >= 0 && std::size_t(f[std::size_t(k)]) < mesh.vertex_count();
    if (!indices_ok) {
      ++bad_index;
      continue;
    }
    for (int k = 0; k < 3; ++k) {
      const std::size_t v = std::size_t(f[std::size_t(k)]);
      if (mesh.vertex_polygon[v] != p) ++bad_poly;
      if (!(std::abs(poly.plane.signed_distance(mesh.positions[v])) <= tol)) ++bad_plane;
      const Vec2 q = frames[std::size_t(p)].to_local(mesh.positions[v]);
      if (!point_in_polygon(loops[std::size_t(p)], q) && !(outline_distance(loops[std::size_t(p)], q) <= tol))
        ++bad_inside;
      if (!directed.insert({f[std::size_t(k)], f[std::size_t((k + 1) % 3)]}).second) ++dup_edges;
    }
    const Vec3 &a = mesh.positions[std::size_t(f[0])], &b = mesh.positions[std::size_t(f[1])],
               &c = mesh.positions[std::size_t(f[2])];
    if (!(dot(cross(b - a, c - a), poly.normal) > 0)) ++bad_orient;
    const double longest = std::max({distance(a, b), distance(b, c), distance(c, a)});
    if (longest > 0) out.thinnest = std::min(out.thinnest, 2 * mesh.triangle_area(t) / (longest * longest));
    if (!point_in_polygon(loops[std::size_t(p)], frames[std::size_t(p)].to_local(mesh.triangle_centroid(t))))
      ++bad_inside;
    area[std::size_t(p)] += mesh.triangle_area(t);
  }
  EXPECT_EQ(bad_index, 0u) << what << ": triangles with bad indices";
  EXPECT_EQ(bad_poly, 0u) << what << ": triangle vertices of another polygon";
  EXPECT_EQ(bad_plane, 0u) << what << ": vertices off their polygon's plane (tol " << tol << ")";
  EXPECT_EQ(bad_inside, 0u) << what << ": vertices or centroids outside their polygon";
  EXPECT_EQ(bad_orient, 0u) << what << ": flipped or zero-area triangles";
  EXPECT_EQ(dup_edges, 0u) << what << ": directed edges used twice (overlap or fold)";
  for (std::size_t p = 0; p < area.size(); ++p)
    EXPECT_NEAR(area[p], scene.polygons[p].area, scene.polygons[p].area * 1e-8) << what << ", polygon " << p;
  return out;
}

/// Vertices sorted along one axis (the widest of their bounding box), for
/// the look-ups of count_t_vertices: those within [lo - tol, hi + tol] of
/// an edge's extent along that axis.
class AxisIndex {
 public:
  AxisIndex() = default;
  AxisIndex(const Mesh& mesh, std::vector<std::size_t> vertices) : mesh_(&mesh), v_(std::move(vertices)) {
    Bounds3 b;
    for (std::size_t v : v_) b.extend(mesh.positions[v]);
    const Vec3 d = b.diagonal();
    axis_ = d.x >= d.y && d.x >= d.z ? 0 : d.y >= d.z ? 1 : 2;
    std::sort(v_.begin(), v_.end(), [&](std::size_t a, std::size_t c) { return key(a) < key(c); });
  }
  template <class F>
  void near(const Vec3& a, const Vec3& b, double tol, F&& f) const {
    if (v_.empty()) return;
    const double lo = std::min(a[axis_], b[axis_]) - tol, hi = std::max(a[axis_], b[axis_]) + tol;
    auto it = std::lower_bound(v_.begin(), v_.end(), lo, [&](std::size_t v, double x) { return key(v) < x; });
    for (; it != v_.end() && key(*it) <= hi; ++it) f(*it);
  }

 private:
  double key(std::size_t v) const { return mesh_->positions[v][axis_]; }
  const Mesh* mesh_ = nullptr;
  std::vector<std::size_t> v_;
  int axis_ = 0;
};

/// T-vertices (as tests/test_discontinuity.cpp counts them): a vertex
/// strictly inside an open edge (used by one triangle) of its own polygon,
/// or of another polygon's outline edge when the vertex is on its own
/// polygon's outline (the two share that stretch of boundary). Candidates
/// come from per-polygon axis indices, so meshes of tens of thousands of
/// vertices stay cheap.
inline std::size_t count_t_vertices(const Scene& scene, const Mesh& mesh, std::size_t* shared_checked = nullptr) {
  const double tol = check_tolerance(scene);
  const std::size_t n = scene.polygons.size();
  std::vector<std::vector<std::size_t>> of_polygon(n), outline_of(n);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
    const auto p = std::size_t(mesh.vertex_polygon[v]);
    of_polygon[p].push_back(v);
    if (on_outline_edge(scene.polygons[p], mesh.positions[v], mesh.positions[v], tol)) outline_of[p].push_back(v);
  }
  std::vector<AxisIndex> own(n), outline(n);
  for (std::size_t p = 0; p < n; ++p) {
    own[p] = AxisIndex(mesh, of_polygon[p]);
    outline[p] = AxisIndex(mesh, outline_of[p]);
  }
  std::size_t bad = 0, checked = 0;
  const auto test = [&](std::size_t v, int p, const Vec3& a, const Vec3& b) {
    const Vec3& x = mesh.positions[v];
    if (distance(x, a) <= tol || distance(x, b) <= tol) return;
    if (mesh.vertex_polygon[v] != p) ++checked;
    if (segment_distance(a, b, x) > tol) return;
    if (++bad <= 5)
      ADD_FAILURE() << "T-vertex " << x << " (polygon " << mesh.vertex_polygon[v] << ") inside edge " << a << " - "
                    << b << " of polygon " << p;
  };
  for (const auto& e : test::open_edges(mesh)) {
    const int p = mesh.vertex_polygon[std::size_t(e[0])];
    const Vec3& a = mesh.positions[std::size_t(e[0])];
    const Vec3& b = mesh.positions[std::size_t(e[1])];
    own[std::size_t(p)].near(a, b, tol, [&](std::size_t v) { test(v, p, a, b); });
    if (!on_outline_edge(scene.polygons[std::size_t(p)], a, b, tol)) continue;
    Bounds3 eb;
    eb.extend(a - Vec3{tol, tol, tol});
    eb.extend(b + Vec3{tol, tol, tol});
    for (std::size_t q = 0; q < n; ++q)
      if (int(q) != p && scene.polygons[q].bounds.overlaps(eb))
        outline[q].near(a, b, tol, [&](std::size_t v) { test(v, p, a, b); });
  }
  if (shared_checked) *shared_checked = checked;
  return bad;
}

inline std::size_t count_non_finite(const Mesh& mesh) {
  std::size_t bad = 0;
  for (const Rgb& b : mesh.radiosity) bad += !b.finite();
  for (const Vec3& p : mesh.positions) bad += !is_finite(p);
  return bad;
}

// ---------------------------------------------------------------------------
// Independent direct light.

/// Form factor from (p, n) to the front of a convex light, with p's
/// visibility of each sample decided by `occ` (which must not hold the light
/// itself): the light's fan triangles each get per_side^2 jittered strata of
/// the unit square, mapped to the triangle by the area-preserving square-to-
/// triangle map (so the strata stay equal-area strata). The standard error
/// pairs neighbouring strata, as test::mc_light_factor does.
inline test::McFactor mc_polygon_factor(const ScenePolygon& light, const test::BruteOcclusion& occ, const Vec3& p,
                                        const Vec3& n, int per_side, std::uint64_t seed) {
  test::McFactor out;
  Rng rng(seed);
  double var = 0;
  const Vec3& nl = light.normal;
  for (std::size_t k = 1; k + 1 < light.vertices.size(); ++k) {
    const Vec3 &a = light.vertices[0], &b = light.vertices[k], &c = light.vertices[k + 1];
    const double area = 0.5 * length(cross(b - a, c - a));
    const double w = area / (double(per_side) * double(per_side));
    double prev = 0;
    for (int j = 0; j < per_side; ++j)
      for (int i = 0; i < per_side; ++i) {
        const double u = (i + rng.uniform()) / per_side, v = (j + rng.uniform()) / per_side;
        const double su = std::sqrt(u);
        const Vec3 y = a * (1 - su) + b * (su * (1 - v)) + c * (su * v);
        const Vec3 d = y - p;
        const double r2 = dot(d, d);
        const double c0 = dot(n, d), c1 = -dot(nl, d);
        double g = 0;
        if (c0 > 0 && c1 > 0 && r2 > 0) {
          const double kf = c0 * c1 / (kPi * r2 * r2) * w;
          out.unoccluded += kf;
          if (occ.blocked(p, y))
            ++out.blocked;
          else
            g = kf;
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

/// Brute-force occlusion for each light: every polygon but that light.
class Truth {
 public:
  explicit Truth(const Scene& scene) : scene_(scene) {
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
      const test::McFactor f =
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
  std::vector<test::BruteOcclusion> occ_;
};

/// A vertex is ambiguous for a point evaluation when it lies within `band`
/// of the plane of another polygon that reaches within `band` of it: on that
/// plane whether the polygon hides the light is a convention (both the
/// pipeline and the brute force say it does not, but within rounding of the
/// plane they need not agree), and the value may jump there (a contact line
/// no vertex copy marks, a receiver meeting a light). D0 copies are not
/// ambiguous: they are evaluated a hair into their own side.
inline bool ambiguous_vertex(const Scene& scene, const Mesh& mesh, std::size_t v, double band) {
  if (length2(mesh.side_of(v)) > 0) return false;
  const Vec3& x = mesh.positions[v];
  const int own = mesh.vertex_polygon[v];
  for (std::size_t q = 0; q < scene.polygons.size(); ++q) {
    if (int(q) == own) continue;
    const ScenePolygon& poly = scene.polygons[q];
    if (std::abs(poly.plane.signed_distance(x)) > band) continue;
    const Frame f = Frame::from_polygon(poly.vertices);
    const std::vector<Vec2> loop = loop_in(poly, f);
    const Vec2 lq = f.to_local(x);
    if (point_in_polygon(loop, lq) || outline_distance(loop, lq) <= band) return true;
  }
  return false;
}

struct DirectFigures {
  int checked = 0, penumbra = 0, skipped_ambiguous = 0, failures = 0;
  double worst_rel = 0, worst_z = 0;
};

/// Vertex radiosity of a direct-only run (bounces 0) against the brute-force
/// truth B = E + rho H at up to `count` vertices: half chosen among those the
/// mesh puts in a penumbra (0 < B - E < rho H_unoccluded by more than 1 %),
/// the rest at random (seeded). Tolerance: 2e-3 relative, or 5 Monte Carlo
/// standard errors, or 1e-6 of the brightest radiosity a receiver can have
/// (rho E: a factor of 1), whichever is largest.
inline DirectFigures expect_direct_matches_truth(const Scene& scene, const Mesh& mesh, const std::string& what,
                                                 int count, int per_side, std::uint64_t seed) {
  DirectFigures fig;
  const Truth truth(scene);
  const double hair = 1e-7 * scene.size();  // the pipeline's D0 side offset (radiosity/direct.cpp)
  const double band = 1e-6 * scene.size();
  double peak = 0;  // rho E over receivers and lights
  for (int l : scene.lights) peak = std::max(peak, double(scene.material_of(l).emission.r) * kPi);
  double rho_max = 0;
  for (const auto& m : scene.materials) rho_max = std::max(rho_max, double(m.reflectance.r));
  peak *= rho_max;
  // Candidates: receivers with reflectance, shuffled.
  std::vector<std::size_t> order;
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v)
    if (scene.material_of(mesh.vertex_polygon[v]).reflectance.r > 0) order.push_back(v);
  Rng rng(seed);
  for (std::size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[std::size_t(rng.next_u32() % i)]);
  std::vector<std::size_t> picked;
  int pen_quota = count / 2, other_quota = count - pen_quota;
  for (std::size_t v : order) {
    if (pen_quota == 0 && other_quota == 0) break;
    const int p = mesh.vertex_polygon[v];
    const Material& m = scene.material_of(p);
    const Vec3 x = mesh.positions[v] + mesh.side_of(v) * hair;
    double open = 0;
    for (int l : scene.lights)
      if (l != p)
        open += double(scene.material_of(l).emission.r) * kPi *
                point_front_form_factor(x, scene.polygons[std::size_t(p)].normal, scene.polygons[std::size_t(l)].vertices,
                                        scene.polygons[std::size_t(l)].normal);
    const double got_h = (double(mesh.radiosity[v].r) - double(m.emission.r) * kPi) / double(m.reflectance.r);
    const bool pen = got_h > 0.01 * open && got_h < 0.99 * open;
    if (pen && pen_quota > 0) {
      --pen_quota;
      picked.push_back(v);
    } else if (!pen && other_quota > 0) {
      --other_quota;
      picked.push_back(v);
    }
  }
  for (std::size_t v : picked) {
    if (ambiguous_vertex(scene, mesh, v, band)) {
      ++fig.skipped_ambiguous;
      continue;
    }
    const int p = mesh.vertex_polygon[v];
    const Material& m = scene.material_of(p);
    const Vec3 x = mesh.positions[v] + mesh.side_of(v) * hair;
    const Truth::Value t = truth.at(x, p, per_side, hash_ids(seed, v));
    const double rho = double(m.reflectance.r);
    const double want = double(m.emission.r) * kPi + rho * t.irradiance;
    const double sigma = rho * t.sigma;
    const double got = double(mesh.radiosity[v].r);
    const double tol = std::max({2e-3 * want, 5 * sigma, 1e-6 * peak});
    ++fig.checked;
    fig.penumbra += t.blocked > 0 && t.blocked < t.samples && t.irradiance > 0;
    if (want > 0) fig.worst_rel = std::max(fig.worst_rel, std::abs(got - want) / want);
    if (sigma > 0) fig.worst_z = std::max(fig.worst_z, std::abs(got - want) / sigma);
    if (!(std::abs(got - want) <= tol)) {
      ++fig.failures;
      ADD_FAILURE() << what << ": vertex " << v << " at " << mesh.positions[v] << " side " << mesh.side_of(v)
                    << " polygon " << p << ": B = " << got << ", brute force " << want << " +- " << tol
                    << " (MC sigma " << sigma << ", blocked " << t.blocked << "/" << t.samples << ")";
    }
  }
  return fig;
}

// ---------------------------------------------------------------------------
// Energy.

/// Power of the direct light landing on the receivers (those with
/// reflectance, whose H is recoverable as (B - E) / rho), from a direct-only
/// run: the mean of the vertex values times the area of each triangle, which
/// is what the solver starts from. It can never exceed what the lights emit.
inline double direct_incident_power(const Scene& scene, const Mesh& mesh, std::vector<double>* per_polygon = nullptr) {
  double sum = 0;
  if (per_polygon) per_polygon->assign(scene.polygons.size(), 0.0);
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
    const Material& m = scene.material_of(mesh.triangle_polygon[t]);
    if (!(m.reflectance.r > 0)) continue;
    double h = 0;
    for (int v : mesh.triangles[t])
      h += (double(mesh.radiosity[std::size_t(v)].r) - double(m.emission.r) * kPi) / double(m.reflectance.r);
    sum += h / 3 * mesh.triangle_area(t);
    if (per_polygon) (*per_polygon)[std::size_t(mesh.triangle_polygon[t])] += h / 3 * mesh.triangle_area(t);
  }
  return sum;
}

inline double emitted_power(const Scene& scene) {
  double sum = 0;
  for (int l : scene.lights) sum += double(scene.material_of(l).emission.r) * kPi * scene.polygons[std::size_t(l)].area;
  return sum;
}

/// The nearest polygon a ray meets (brute force over every polygon, double
/// precision), for an independent estimate of where the lights' power lands.
class BruteRays {
 public:
  explicit BruteRays(const Scene& scene) : min_t_(1e-9 * scene.size()) {
    for (std::size_t p = 0; p < scene.polygons.size(); ++p) {
      const ScenePolygon& poly = scene.polygons[p];
      Entry e;
      e.frame = Frame::from_polygon(poly.vertices);
      e.d = dot(e.frame.n, e.frame.origin);
      e.loop = loop_in(poly, e.frame);
      entries_.push_back(std::move(e));
    }
  }
  /// Polygon index of the first hit beyond min_t along the unit direction, or -1.
  int first_hit(const Vec3& o, const Vec3& dir) const {
    int best = -1;
    double best_t = HUGE_VAL;
    for (std::size_t p = 0; p < entries_.size(); ++p) {
      const Entry& e = entries_[p];
      const double dd = dot(e.frame.n, dir);
      if (dd == 0) continue;
      const double t = (e.d - dot(e.frame.n, o)) / dd;
      if (!(t > min_t_ && t < best_t)) continue;
      if (!point_in_polygon(e.loop, e.frame.to_local(o + dir * t))) continue;
      best = int(p);
      best_t = t;
    }
    return best;
  }

 private:
  struct Entry {
    Frame frame;
    double d = 0;
    std::vector<Vec2> loop;
  };
  double min_t_;
  std::vector<Entry> entries_;
};

struct McFraction {
  double fraction = 0, sigma = 0;
  std::vector<double> per_polygon;  // fraction of the emitted power landing on each polygon first
};

/// Fraction of the lights' emitted power (red) whose first hit is the front
/// of a polygon with reflectance: `rays` per light from uniform points on
/// it, cosine-distributed about its normal, weighted by each light's power.
/// That is what the direct light landing on the receivers must integrate to.
inline McFraction mc_incident_fraction(const Scene& scene, int rays, std::uint64_t seed) {
  const BruteRays tracer(scene);
  double total = 0, landed = 0, var = 0;
  std::vector<double> per_polygon(scene.polygons.size(), 0.0);
  for (int l : scene.lights) {
    const ScenePolygon& light = scene.polygons[std::size_t(l)];
    const double power = double(scene.material_of(l).emission.r) * kPi * light.area;
    const Frame f = Frame::from_normal(light.centroid, light.normal);
    Rng rng(hash_ids(seed, std::uint64_t(l)));
    std::vector<double> cdf;  // fan triangles by area
    for (std::size_t k = 1; k + 1 < light.vertices.size(); ++k)
      cdf.push_back((cdf.empty() ? 0 : cdf.back()) +
                    0.5 * length(cross(light.vertices[k] - light.vertices[0], light.vertices[k + 1] - light.vertices[0])));
    int hits = 0;
    for (int i = 0; i < rays; ++i) {
      const double pick = rng.uniform() * cdf.back();
      const std::size_t k = std::size_t(std::lower_bound(cdf.begin(), cdf.end(), pick) - cdf.begin()) + 1;
      const double su = std::sqrt(rng.uniform()), v = rng.uniform();
      const Vec3 o = light.vertices[0] * (1 - su) + light.vertices[k] * (su * (1 - v)) + light.vertices[k + 1] * (su * v);
      const double r = std::sqrt(rng.uniform()), phi = 2 * kPi * rng.uniform();
      const Vec3 dir = f.u * (r * std::cos(phi)) + f.v * (r * std::sin(phi)) + f.n * std::sqrt(std::max(0.0, 1 - r * r));
      const int hit = tracer.first_hit(o, dir);
      if (hit < 0 || hit == l) continue;
      const ScenePolygon& q = scene.polygons[std::size_t(hit)];
      if (scene.material_of(hit).reflectance.r > 0 && dot(dir, q.normal) < 0) {
        ++hits;
        per_polygon[std::size_t(hit)] += power / rays;
      }
    }
    const double p = double(hits) / rays;
    total += power;
    landed += power * p;
    var += power * power * p * (1 - p) / rays;
  }
  for (double& f : per_polygon) f = total > 0 ? f / total : 0;
  return {total > 0 ? landed / total : 0, total > 0 ? std::sqrt(var) / total : 0, per_polygon};
}

// ---------------------------------------------------------------------------
// One scene at two placements.

struct VertexMatch {
  std::size_t matched = 0, total = 0, failures = 0;
  double worst = 0;  // largest |B_b - B_a| / (B_a's polygon peak)
};

/// Vertex radiosity of mesh b (of scene a moved by x -> x * scale + offset)
/// against mesh a at the vertices the two share: b's vertex mapped back lies
/// within 1e-8 of the scene of a vertex of a on the same polygon (and D0
/// copies on the same side). Vertex values are exact where computed, so
/// they must agree to `rel` of the larger plus `abs_of_peak` of the scene's
/// brightest receiver value, whatever the meshes do elsewhere.
inline VertexMatch compare_shared_vertices(const Scene& a, const Mesh& ma, const Mesh& mb, double scale,
                                           const Vec3& offset, double rel, double abs_of_peak,
                                           const std::string& what) {
  VertexMatch out;
  const double tol = 1e-8 * a.size();
  std::vector<std::vector<std::size_t>> of_polygon(a.polygons.size());
  double peak = 0;
  for (std::size_t v = 0; v < ma.vertex_count(); ++v) {
    of_polygon[std::size_t(ma.vertex_polygon[v])].push_back(v);
    if (a.material_of(ma.vertex_polygon[v]).reflectance.r > 0) peak = std::max(peak, double(ma.radiosity[v].r));
  }
  std::vector<AxisIndex> index;
  for (auto& list : of_polygon) index.emplace_back(ma, list);
  for (std::size_t v = 0; v < mb.vertex_count(); ++v) {
    const int p = mb.vertex_polygon[v];
    if (!(a.material_of(p).reflectance.r > 0)) continue;  // the lights' own radiosity is E everywhere
    ++out.total;
    const Vec3 x = (mb.positions[v] - offset) * (1 / scale);
    std::size_t found = SIZE_MAX;
    index[std::size_t(p)].near(x, x, tol, [&](std::size_t u) {
      if (found == SIZE_MAX && distance(ma.positions[u], x) <= tol && dot(ma.side_of(u), mb.side_of(v)) >= 0 &&
          (length2(ma.side_of(u)) > 0) == (length2(mb.side_of(v)) > 0))
        found = u;
    });
    if (found == SIZE_MAX) continue;
    ++out.matched;
    const double ba = double(ma.radiosity[found].r), bb = double(mb.radiosity[v].r);
    const double err = std::abs(bb - ba);
    if (peak > 0) out.worst = std::max(out.worst, err / peak);
    if (!(err <= rel * std::max(ba, bb) + abs_of_peak * peak) && ++out.failures <= 5)
      ADD_FAILURE() << what << ": vertex at " << x << " (polygon " << p << ") has B = " << bb << " against " << ba
                    << " untransformed";
  }
  EXPECT_EQ(out.failures, 0u) << what;
  return out;
}

// ---------------------------------------------------------------------------
// Runs and bytes.

/// run_mesh_stage on exactly `threads` TBB threads: the global limit set to
/// it (which may exceed the cores, so 2 threads run even where the process
/// is pinned to one core) and an arena of that size.
inline LitScene run_with_threads(const Scene& scene, const MeshCommandOptions& options, int threads) {
  const tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
  tbb::task_arena arena(threads);
  LitScene out;
  arena.execute([&] {
    EXPECT_EQ(tbb::this_task_arena::max_concurrency(), threads);
    out = run_mesh_stage(scene, options);
  });
  return out;
}

/// The lit PLY as `penumbra mesh` writes it (exposure from the radiance, as
/// the CLI picks it), read back as bytes.
inline std::string ply_bytes(const LitScene& lit, const test::TempDir& dir, const std::string& name) {
  std::vector<Rgb> radiance;
  for (const Rgb& b : lit.mesh.radiosity) radiance.push_back(b * float(1.0 / kPi));
  PlyWriteOptions po;
  po.exposure = auto_exposure(radiance);
  const std::string path = dir.file(name);
  write_ply(path, lit.mesh, polygon_obj_faces(lit.scene), po);
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// ---------------------------------------------------------------------------
// Scene transforms.

/// Every vertex mapped by x -> x * scale + offset (normals, areas and bounds
/// recomputed).
inline Scene transformed(Scene s, double scale, const Vec3& offset) {
  for (auto& p : s.polygons) {
    for (Vec3& v : p.vertices) v = v * scale + offset;
    p.update_geometry();
  }
  s.finalize();
  return s;
}

}  // namespace penumbra::stability
