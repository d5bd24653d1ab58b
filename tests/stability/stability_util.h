// Helpers of the hard-case suite (tests/stability/test_stability.cpp): every
// invariant one run of the pipeline must keep, checked on any scene.
//  - the mesh is a valid, conforming partition of every polygon
//    (tests/support/mesh_checks.h, with tolerances scaled to the scene's
//    size and coordinate magnitude);
//  - vertex radiosity is finite;
//  - direct light at vertices agrees with an independent brute-force truth
//    (LightTruth of tests/support/direct_truth.h: stratified Monte Carlo
//    over any convex light polygon, every light, each light's own
//    visibility);
//  - no energy gain, and identical lit-PLY bytes on repeats and thread counts.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include "geometry/mesh.h"
#include "geometry/polygon.h"
#include "io/ply.h"
#include "pipeline/pipeline.h"
#include "radiosity/form_factor.h"
#include "scene/scene.h"
#include "support/direct_truth.h"
#include "support/mesh_checks.h"
#include "support/run.h"
#include "support/scene_builder.h"
#include "util/random.h"

namespace penumbra::stability {

/// The distance below which two points of the mesh are "the same" for the
/// checks here: 1e-9 of the scene's size, or a few of the scene's own length
/// tolerances where coordinates are far from the origin (a vertex rebuilt
/// from a 2D frame at 1e5 carries ulps of 1e5, not of the scene's size).
inline double check_tolerance(const Scene& scene) {
  return std::max(scene.size() * 1e-9, 8 * SceneTolerances::of(scene).length);
}

using test::AxisIndex;
using test::loop_in;
using test::outline_distance;
using test::PartitionFigures;
using test::transformed;

/// The partition checks at this suite's tolerances: check_tolerance for
/// positions, 1e-8 of each polygon's area for the sum of its triangles' (the
/// sum of thousands of triangle areas computed from coordinates far from the
/// origin).
inline PartitionFigures expect_valid_partition(const Scene& scene, const Mesh& mesh, const std::string& what) {
  return test::expect_valid_partition(scene, mesh, what, {check_tolerance(scene), 1e-8});
}

/// T-vertices across shared boundaries at check_tolerance.
inline std::size_t count_t_vertices(const Scene& scene, const Mesh& mesh, std::size_t* shared_checked = nullptr) {
  return test::count_t_vertices(scene, mesh, check_tolerance(scene), shared_checked);
}

// ---------------------------------------------------------------------------
// Independent direct light.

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

/// The brightest radiosity a receiver can have: rho E (a factor of 1), over
/// receivers and lights.
inline double brightest_receiver(const Scene& scene) {
  double peak = 0;  // rho E over receivers and lights
  for (int l : scene.lights) peak = std::max(peak, double(scene.material_of(l).emission.r) * kPi);
  double rho_max = 0;
  for (const auto& m : scene.materials) rho_max = std::max(rho_max, double(m.reflectance.r));
  return peak * rho_max;
}

/// Irradiance at x on polygon p from every other light, unoccluded.
inline double unoccluded_irradiance(const Scene& scene, int p, const Vec3& x) {
  double open = 0;
  for (int l : scene.lights)
    if (l != p)
      open += double(scene.material_of(l).emission.r) * kPi *
              point_front_form_factor(x, scene.polygons[std::size_t(p)].normal, scene.polygons[std::size_t(l)].vertices,
                                      scene.polygons[std::size_t(l)].normal);
  return open;
}

/// Up to `count` receiver vertices (with reflectance), in a seeded random
/// order: half among those the mesh puts in a penumbra (0 < B - E <
/// rho H_unoccluded by more than 1 %), the rest among the others.
inline std::vector<std::size_t> pick_truth_vertices(const Scene& scene, const Mesh& mesh, int count, std::uint64_t seed,
                                                    double hair) {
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
    const double open = unoccluded_irradiance(scene, p, x);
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
  return picked;
}

/// Vertex v's radiosity against the brute-force truth, into `fig` (a failure
/// is reported with everything needed to look at it).
inline void expect_vertex_matches_truth(const Scene& scene, const Mesh& mesh, const test::LightTruth& truth,
                                        std::size_t v, double hair, double peak, int per_side, std::uint64_t seed,
                                        const std::string& what, DirectFigures& fig) {
  const int p = mesh.vertex_polygon[v];
  const Material& m = scene.material_of(p);
  const Vec3 x = mesh.positions[v] + mesh.side_of(v) * hair;
  const test::LightTruth::Value t = truth.at(x, p, per_side, hash_ids(seed, v));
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

/// Vertex radiosity of a direct-only run (bounces 0) against the brute-force
/// truth B = E + rho H at up to `count` vertices: half chosen among those the
/// mesh puts in a penumbra (0 < B - E < rho H_unoccluded by more than 1 %),
/// the rest at random (seeded). Tolerance: 2e-3 relative, or 5 Monte Carlo
/// standard errors, or 1e-6 of the brightest radiosity a receiver can have
/// (rho E: a factor of 1), whichever is largest.
inline DirectFigures expect_direct_matches_truth(const Scene& scene, const Mesh& mesh, const std::string& what,
                                                 int count, int per_side, std::uint64_t seed) {
  DirectFigures fig;
  const test::LightTruth truth(scene);
  const double hair = SceneTolerances::of(scene).side_offset;  // the pipeline's D0 side offset
  const double band = 1e-6 * scene.size();
  const double peak = brightest_receiver(scene);
  for (std::size_t v : pick_truth_vertices(scene, mesh, count, seed, hair)) {
    if (ambiguous_vertex(scene, mesh, v, band)) {
      ++fig.skipped_ambiguous;
      continue;
    }
    expect_vertex_matches_truth(scene, mesh, truth, v, hair, peak, per_side, seed, what, fig);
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
    // Of the copies at x, the one whose side points most nearly the same
    // way. More than two copies make a contact corner, whose copies take the
    // light's limit along their own triangles, which two meshes need not
    // share: not compared.
    std::size_t found = SIZE_MAX, copies = 0;
    double best = 0;
    index[std::size_t(p)].near(x, x, tol, [&](std::size_t u) {
      if (distance(ma.positions[u], x) > tol) return;
      ++copies;
      const double along = dot(ma.side_of(u), mb.side_of(v));
      if (along >= 0 && (length2(ma.side_of(u)) > 0) == (length2(mb.side_of(v)) > 0) &&
          (found == SIZE_MAX || along > best)) {
        found = u;
        best = along;
      }
    });
    if (found == SIZE_MAX || copies > 2) continue;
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
  return test::slurp(path);
}

}  // namespace penumbra::stability
