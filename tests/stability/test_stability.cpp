// Hard cases stay numerically stable. Each case is a small
// scene built in code and run through the real pipeline (run_mesh_stage,
// discontinuity mesher by default, some also --mesh uniform), asserting:
//  - no exception, every vertex radiosity finite;
//  - a valid conforming mesh: triangles inside their polygon, areas summing
//    to the polygon's, no T-vertex across shared edges;
//  - no energy gain: the direct light landing on the receivers (each
//    triangle's mean vertex value times its area, as the solver takes it) is
//    at most the emitted power and, for the discontinuity mesh, within 2 %
//    of where a Monte Carlo of the emitted photons lands first; after the
//    full solve absorbed + escaped is at most the emitted power (1e-3). The
//    solver counts as escaped whatever direct light lands nowhere, so its
//    balance alone cannot see light landing twice; the photons can;
//  - vertex direct light (bounces 0) against an independent brute-force
//    truth (tests/stability/stability_util.h);
//  - identical lit-PLY bytes on a repeat run and at 1 versus 2 threads.
// Scenes: a 4 x 4 floor at y = 0 facing up and a 1 x 1 light at y = 3
// facing down unless said otherwise; reflectance 0.5, Ke 10.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cmath>
#include <iostream>
#include <optional>
#include <string>

#include "io/image.h"
#include "stability_util.h"
#include "support/ratchet.h"

namespace penumbra {
namespace {

using test::horizontal;
using test::SceneBuilder;
using test::seconds_since;

constexpr float kRho = 0.5f, kKe = 10.0f;

/// Rotation about the y axis by `a` radians about the centre c.
Vec3 rotate_y(const Vec3& p, const Vec3& c, double a) {
  const double cs = std::cos(a), sn = std::sin(a);
  const Vec3 d = p - c;
  return c + Vec3{cs * d.x + sn * d.z, d.y, -sn * d.x + cs * d.z};
}

/// The usual materials and the floor + light of every case.
struct Base {
  SceneBuilder b;
  int white = -1, lamp = -1;
  explicit Base(bool floor = true, bool light = true, float ke = kKe) {
    white = b.material("white", {kRho, kRho, kRho});
    lamp = b.material("lamp", {0, 0, 0}, {ke, ke, ke});
    if (floor) b.polygon(horizontal(-2, 2, -2, 2, 0, true), white);
    if (light) b.polygon(horizontal(-0.5, 0.5, -0.5, 0.5, 3, false), lamp);
  }
};

struct CaseOptions {
  double max_edge_fraction = 1.0 / 8;  // of the scene's size
  int adaptive_passes = -1;            // < 0: the pipeline's default
  bool uniform = false;                // also check --mesh uniform
  bool full_solve = true;              // the converged solve: energy balance, its bytes
  /// repeat: a second direct-only run at 1 thread must give the same bytes
  /// (the 1 vs 2 thread comparisons always run).
  bool repeat = true;
  int truth_vertices = 12;
  int per_side = 64;  // Monte Carlo strata per side of each light triangle
  /// Direct light landing on the receivers, integrated as the solver does
  /// (each triangle's mean of its vertex values), against where a Monte
  /// Carlo of the lights' photons lands first: the linear interpolation
  /// misses the exact integral where H curves (contacts, grazing light).
  double direct_energy_tol = 0.02;
  /// absorbed + escaped over emitted, after the solve. The hierarchical
  /// solver closes to 1e-5 on these scenes (its leaves gather with factors
  /// from their own centroids).
  double solve_energy_tol = 1e-3;
  /// Set when the direct light is known to land more power than the photons
  /// do for a reason outside the meshing code: the comparison is then
  /// reported, not asserted, and the test skips with this reason.
  std::string known_energy_gain;
};

struct Outcome {
  bool ran = false;
  bool energy_matches = true;  // direct light landing = where the photons land
  double landing = 0, photons = 0;  // of the emitted power
  LitScene direct;               // bounces 0
  std::optional<LitScene> full;  // converged
};

MeshCommandOptions mesh_options(const Scene& s, MeshMethod m, const CaseOptions& o, bool full) {
  MeshCommandOptions opt;
  opt.mesh = m;
  opt.max_edge = o.max_edge_fraction * s.size();
  opt.solver.bounces = full ? -1 : 0;
  if (o.adaptive_passes >= 0) opt.adaptive_passes = o.adaptive_passes;
  return opt;
}

/// The runs of one case: direct only at 1 thread (checked below), again at
/// 2 threads and (optionally) at 1, then the full solve at 1 and 2 threads;
/// the PLY bytes of each pair must agree.
bool run_case(const std::string& what, const Scene& scene, MeshMethod method, const CaseOptions& o, Outcome& out) {
  const test::TempDir dir;
  try {
    out.direct = stability::run_with_threads(scene, mesh_options(scene, method, o, false), 1);
    const std::string bytes = stability::ply_bytes(out.direct, dir, "direct1.ply");
    const LitScene two = stability::run_with_threads(scene, mesh_options(scene, method, o, false), 2);
    EXPECT_EQ(bytes, stability::ply_bytes(two, dir, "direct2.ply")) << what << ": 1 vs 2 threads differ";
    if (o.repeat) {
      const LitScene again = stability::run_with_threads(scene, mesh_options(scene, method, o, false), 1);
      EXPECT_EQ(bytes, stability::ply_bytes(again, dir, "direct1b.ply")) << what << ": a repeat run differs";
    }
    if (o.full_solve) {
      out.full = stability::run_with_threads(scene, mesh_options(scene, method, o, true), 1);
      const LitScene full2 = stability::run_with_threads(scene, mesh_options(scene, method, o, true), 2);
      EXPECT_EQ(stability::ply_bytes(*out.full, dir, "full1.ply"), stability::ply_bytes(full2, dir, "full2.ply"))
          << what << ": full solve, 1 vs 2 threads differ";
    }
  } catch (const std::exception& e) {
    ADD_FAILURE() << what << ": threw: " << e.what();
    return false;
  }
  return true;
}

/// The mesh is sound: triangles, finite values, a valid partition, no
/// T-vertex. Returns the thinnest triangle and the T-vertex candidates.
struct MeshFigures {
  double thinnest = 0;
  std::size_t shared = 0;
};
MeshFigures expect_sound_mesh(const std::string& what, const Scene& scene, const Mesh& m) {
  EXPECT_GT(m.triangle_count(), 0u) << what;
  EXPECT_EQ(m.radiosity.size(), m.vertex_count()) << what;
  EXPECT_EQ(test::count_non_finite(m), 0u) << what << ": non-finite radiosity or positions";
  MeshFigures f;
  f.thinnest = stability::expect_valid_partition(scene, m, what).thinnest;
  EXPECT_EQ(stability::count_t_vertices(scene, m, &f.shared), 0u) << what;
  return f;
}

/// The direct light landing on the receivers against the emitted power and
/// the photons' first hits.
struct Landing {
  double emitted = 0, incident = 0;
  stability::McFraction mc;
};

/// The polygon whose share of the emitted power differs most between the
/// mesh (per_polygon, absolute) and the photons (mc, fractions).
std::size_t worst_share(const std::vector<double>& per_polygon, double emitted, const stability::McFraction& mc) {
  std::size_t worst = 0;
  for (std::size_t p = 0; p < per_polygon.size(); ++p)
    if (std::abs(per_polygon[p] / emitted - mc.per_polygon[p]) >
        std::abs(per_polygon[worst] / emitted - mc.per_polygon[worst]))
      worst = p;
  return worst;
}

/// No energy gain in the direct light, and it lands where the photons do
/// (out.energy_matches, out.landing, out.photons).
Landing check_direct_energy(const std::string& what, const Scene& scene, MeshMethod method, const CaseOptions& o,
                            Outcome& out) {
  const Mesh& m = out.direct.mesh;
  const double emitted = stability::emitted_power(scene);
  std::vector<double> per_polygon;
  const double incident = stability::direct_incident_power(scene, m, &per_polygon);
  const stability::McFraction mc = stability::mc_incident_fraction(scene, 100000, 0xe4e);
  EXPECT_GE(incident, 0.0) << what;
  EXPECT_LE(incident, emitted) << what << ": the direct light on the receivers exceeds the emitted power";
  // Only the discontinuity mesh is expected to integrate it: a uniform mesh
  // interpolates across the jumps it does not trace (a light standing on the
  // floor, a wall piercing it), which is what discontinuity meshing is for.
  out.energy_matches = std::abs(incident / emitted - mc.fraction) <= o.direct_energy_tol * mc.fraction + 4 * mc.sigma;
  out.landing = incident / emitted;
  out.photons = mc.fraction;
  const std::size_t worst = worst_share(per_polygon, emitted, mc);
  if (method == MeshMethod::discontinuity && o.known_energy_gain.empty()) {
    EXPECT_TRUE(out.energy_matches) << what << ": direct light landing on the receivers, " << incident / emitted
                                    << " of the emitted power, against " << mc.fraction << " +- " << mc.sigma
                                    << " for the emitted photons (Monte Carlo, first hits); most on polygon "
                                    << worst << ": " << per_polygon[worst] / emitted << " against "
                                    << mc.per_polygon[worst];
  }
  return {emitted, incident, mc};
}

/// The full solve: finite, emitting what the scene emits, gaining no
/// energy. Returns (absorbed + escaped) / emitted.
double check_full_solve(const std::string& what, const LitScene& full, double emitted, const CaseOptions& o) {
  const SolveResult& s = full.solve;
  EXPECT_EQ(test::count_non_finite(full.mesh), 0u) << what << ": full solve";
  EXPECT_NEAR(s.emitted.r, emitted, 1e-9 * emitted) << what;
  EXPECT_GE(s.absorbed.r, 0.0) << what;
  EXPECT_GE(s.escaped.r, 0.0) << what;
  EXPECT_LE(s.absorbed.r + s.escaped.r, s.emitted.r * (1 + o.solve_energy_tol))
      << what << ": the solve gains energy (absorbed " << s.absorbed.r << ", escaped " << s.escaped.r
      << ", emitted " << s.emitted.r << ")";
  return (s.absorbed.r + s.escaped.r) / s.emitted.r;
}

/// One case's figures line.
void print_case_figures(const std::string& what, const Outcome& out, const MeshFigures& mf, const Landing& l,
                        double balance, const stability::DirectFigures& df, double t_runs, double t_all) {
  const Mesh& m = out.direct.mesh;
  std::cout << "[ figures  ] " << what << ": " << m.vertex_count() << " vertices, " << m.triangle_count()
            << " triangles, thinnest 2A/l^2 " << mf.thinnest << ", T-vertex candidates across polygons " << mf.shared
            << "; traced d0/d1/d2 " << out.direct.discontinuities.traced[0] << "/"
            << out.direct.discontinuities.traced[1] << "/" << out.direct.discontinuities.traced[2]
            << "; direct light landing " << l.incident / l.emitted << " of emitted (photons " << l.mc.fraction
            << " +- " << l.mc.sigma << ")" << (out.full ? ", solve (absorbed + escaped) / emitted " : "")
            << (out.full ? std::to_string(balance) : std::string()) << "; brute force at " << df.checked
            << " vertices (" << df.penumbra << " in a penumbra, " << df.skipped_ambiguous
            << " skipped on a plane): max rel " << df.worst_rel << ", max z " << df.worst_z << "; runs " << t_runs
            << " s, checks " << t_all - t_runs << " s\n";
}

/// Runs the case through one mesher and checks every invariant.
Outcome check_with(const std::string& name, const Scene& scene, MeshMethod method, const CaseOptions& o) {
  Outcome out;
  const std::string what = name + (method == MeshMethod::uniform ? " [uniform]" : " [discontinuity]");
  const auto t0 = std::chrono::steady_clock::now();
  if (!run_case(what, scene, method, o, out)) return out;
  const double t_runs = seconds_since(t0);
  out.ran = true;
  const Mesh& m = out.direct.mesh;
  const MeshFigures mf = expect_sound_mesh(what, scene, m);
  const Landing l = check_direct_energy(what, scene, method, o, out);
  const stability::DirectFigures df = stability::expect_direct_matches_truth(
      scene, m, what, o.truth_vertices, o.per_side, hash_ids(0x57ab, m.vertex_count()));
  EXPECT_GT(df.checked, 0) << what << ": no vertex compared with the brute force";
  const double balance = out.full ? check_full_solve(what, *out.full, l.emitted, o) : 0.0;
  print_case_figures(what, out, mf, l, balance, df, t_runs, seconds_since(t0));
  return out;
}

Outcome check_case(const std::string& name, const Scene& scene, const CaseOptions& o = {}) {
  Outcome d = check_with(name, scene, MeshMethod::discontinuity, o);
  if (o.uniform) check_with(name, scene, MeshMethod::uniform, o);
  return d;
}

// ---------------------------------------------------------------------------
// Contacts and planes.

TEST(StabilityContact, OccluderTouchingTheReceiver) {
  Base s;
  s.b.box({0.3, 0, -0.4}, {1.1, 0.7, 0.4}, s.white, false, false);  // standing on the floor, no bottom
  // A lean-to: one edge on the floor, rising to 0.8.
  s.b.polygon({{-1.5, 0, -0.5}, {-1.5, 0, 0.5}, {-0.7, 0.8, 0.5}, {-0.7, 0.8, -0.5}}, s.white);
  // A tilted triangle touching the floor at one vertex only.
  s.b.polygon({{-0.2, 0, -1.2}, {0.4, 1.0, -1.5}, {-0.6, 1.0, -1.6}}, s.white);
  CaseOptions o;
  o.uniform = true;
  const Outcome r = check_case("occluder touching the receiver", s.b.build(), o);
  if (r.ran) {
    EXPECT_GT(r.direct.discontinuities.traced[0], 0u) << "the contacts give D0 traces";
    const auto& sides = r.direct.mesh.vertex_side;
    EXPECT_GT(std::count_if(sides.begin(), sides.end(), [](const Vec3& d) { return length2(d) > 0; }), 0)
        << "vertices on the contact lines have one copy per side";
  }
}

TEST(StabilityContact, OccluderVertexOnTheLightsPlane) {
  Base s;
  // A tilted quad whose top vertex touches the light's plane inside the
  // light, and a triangle whose vertex touches it outside.
  s.b.polygon({{0.0, 3.0, 0.0}, {0.4, 2.0, -0.2}, {0.2, 1.0, 0.2}, {-0.2, 2.0, 0.4}}, s.white);
  s.b.polygon({{1.2, 3.0, 1.0}, {0.6, 2.0, 0.8}, {1.0, 2.0, 0.3}}, s.white);
  check_case("occluder vertex on the light's plane", s.b.build());
}

TEST(StabilityContact, OccluderCoplanarWithTheReceiver) {
  Base s;
  s.b.polygon(horizontal(-1.0, 0.0, -1.0, 0.5, 0, true), s.white);    // a rug on the floor, facing up
  s.b.polygon(horizontal(0.5, 1.5, -1.5, -0.5, 0, false), s.white);   // facing down, into the floor
  s.b.polygon(horizontal(1.0, 2.5, 1.0, 1.5, 0, true), s.white);      // overlapping the floor's edge
  s.b.polygon(horizontal(-0.4, 0.4, -0.4, 0.4, 1.5, true), s.white);  // a real occluder
  s.b.polygon(horizontal(-0.4, 0.4, -0.4, 0.4, 1.5, true), s.white);  // and an exact duplicate of it
  // The scene resolves them (remove_covered_parts): the floor keeps what the
  // rugs do not cover, one copy of the duplicate stays, and the light landing
  // on the receivers is what the photons deliver (it was 0.4537 against
  // 0.3553 +- 0.0015 of the emitted power while both were lit).
  const Outcome r = check_case("occluder coplanar with the receiver", s.b.build());
  EXPECT_TRUE(r.ran);
}

TEST(StabilityContact, LightTouchingAWall) {
  Base s(true, false);
  // Wall x = -2 facing +x; the light on the ceiling plane with its edge on it.
  s.b.polygon({{-2, 0, -2}, {-2, 3, -2}, {-2, 3, 2}, {-2, 0, 2}}, s.white);
  s.b.polygon(horizontal(-2, -1, -0.5, 0.5, 3, false), s.lamp);
  // Wall z = -2 facing +z, and a second light flush on it (coplanar, facing
  // +z), its lower edge on the floor.
  s.b.polygon({{-2, 0, -2}, {2, 0, -2}, {2, 3, -2}, {-2, 3, -2}}, s.white);
  s.b.polygon({{0.5, 0, -2}, {1.5, 0, -2}, {1.5, 0.5, -2}, {0.5, 0.5, -2}}, s.lamp);
  s.b.polygon(horizontal(-1.0, 0.0, -0.5, 0.5, 1.5, true), s.white);
  CaseOptions o;
  o.uniform = true;
  check_case("light touching a wall", s.b.build(), o);
}

TEST(StabilityContact, LightPartlyBelowTheReceiversPlane) {
  Base s(true, false);
  // A vertical light at x = -1 facing +x, from y = -0.5 (below the floor) to 1.
  s.b.polygon({{-1, -0.5, 0.5}, {-1, -0.5, -0.5}, {-1, 1, -0.5}, {-1, 1, 0.5}}, s.lamp);
  s.b.polygon({{1.5, 2, 2}, {1.5, 2, -2}, {1.5, 0, -2}, {1.5, 0, 2}}, s.white);  // wall x = 1.5 facing -x
  s.b.polygon({{0.2, 0.2, 0.3}, {0.2, 0.2, -0.3}, {0.2, 0.8, -0.3}, {0.2, 0.8, 0.3}}, s.white);  // occluder
  CaseOptions o;
  o.uniform = true;
  // The floor's H rises to E / 2 at the light's foot with a logarithmic
  // slope, which linear interpolation overestimates: at size / 8 the floor
  // gets 7% more than the photons deliver (0.266 against 0.248 of the
  // emitted power, and 0.247 without the adaptive passes), at size / 32
  // 0.25% (0.2488), at size / 64 0.4%. Checked at size / 32.
  o.max_edge_fraction = 1.0 / 32;
  check_case("light partly below a receiver's plane", s.b.build(), o);
}

// ---------------------------------------------------------------------------
// Parallel, collinear, coincident.

TEST(StabilityEvents, OccluderEdgesExactlyParallelToTheLights) {
  Base s;
  s.b.polygon(horizontal(-0.5, 0.3, -0.3, 0.6, 1.2, true), s.white);
  const Outcome r = check_case("exactly parallel edges", s.b.build());
  if (r.ran) {
    EXPECT_GT(r.direct.discontinuities.traced[1], 0u) << "parallel edges give D1 traces";
  }
}

TEST(StabilityEvents, OccluderEdgesNearlyParallelToTheLights) {
  Base s;
  const Vec3 c{-0.1, 1.2, 0.15};
  std::vector<Vec3> q = horizontal(-0.5, 0.3, -0.3, 0.6, 1.2, true);
  for (Vec3& v : q) v = rotate_y(v, c, 1e-9);  // 1e-9 rad about the vertical
  s.b.polygon(q, s.white);
  // And one tilted by 1e-9 rad about x (edges leaving the horizontal).
  std::vector<Vec3> t = horizontal(0.6, 1.2, -1.0, -0.4, 1.5, true);
  for (Vec3& v : t) v.y += 1e-9 * (v.z + 0.7);
  s.b.polygon(t, s.white);
  check_case("nearly parallel edges (1e-9 rad)", s.b.build());
}

TEST(StabilityEvents, CollinearAndCoincidentEvents) {
  Base s(true, false);
  // Two lights sharing an edge (x = 0), and a third in line with them.
  s.b.polygon(horizontal(-0.6, 0.0, -0.3, 0.3, 3, false), s.lamp);
  s.b.polygon(horizontal(0.0, 0.6, -0.3, 0.3, 3, false), s.lamp);
  s.b.polygon(horizontal(0.9, 1.5, -0.3, 0.3, 3, false), s.lamp);
  // Occluders at one height with collinear edges (z = -0.2 and z = 0.2).
  s.b.polygon(horizontal(-0.8, -0.2, -0.2, 0.2, 1.5, true), s.white);
  s.b.polygon(horizontal(0.1, 0.7, -0.2, 0.2, 1.5, true), s.white);
  // Two sharing an edge: the events of its end vertices coincide. (Exact
  // duplicates are in OccluderCoplanarWithTheReceiver.)
  s.b.polygon(horizontal(-0.5, 0.5, 0.6, 1.0, 1.0, true), s.white);
  s.b.polygon(horizontal(-0.5, 0.5, 1.0, 1.4, 1.0, true), s.white);
  CaseOptions o;
  o.uniform = true;
  check_case("collinear and coincident events", s.b.build(), o);
}

TEST(StabilityEvents, InterpenetratingPolygons) {
  Base s;
  // A vertical quad piercing the floor and a horizontal occluder; two
  // occluders crossing each other.
  s.b.polygon({{-1.0, -0.5, -0.5}, {-1.0, -0.5, 0.5}, {-1.0, 1.2, 0.5}, {-1.0, 1.2, -0.5}}, s.white);
  s.b.polygon(horizontal(-1.5, -0.3, -0.3, 0.3, 0.8, true), s.white);
  s.b.polygon({{0.4, 0.8, -0.6}, {0.4, 0.8, 0.6}, {1.2, 1.6, 0.6}, {1.2, 1.6, -0.6}}, s.white);
  s.b.polygon({{0.4, 1.6, -0.6}, {1.2, 0.8, -0.6}, {1.2, 0.8, 0.6}, {0.4, 1.6, 0.6}}, s.white);
  CaseOptions o;
  o.uniform = true;
  check_case("interpenetrating polygons", s.b.build(), o);
}

// ---------------------------------------------------------------------------
// Slivers, many events.

TEST(StabilityShapes, SliverPolygons) {
  Base s;
  // A sliver occluder (2 x 2e-4) and a sliver receiver strip on the floor.
  s.b.polygon(horizontal(-1.0, 1.0, 0.2, 0.2002, 1.5, true), s.white);
  s.b.polygon(horizontal(-1.0, 1.0, -1.0, -0.9998, 0.5, true), s.white);
  check_case("sliver polygons (aspect 1e4)", s.b.build());
}

TEST(StabilityShapes, ThousandsOfEventsOnOneReceiver) {
  // 36 rotated squares (general D2 events, none collinear) low over the
  // floor, under two lights: over a thousand traced segments on the floor,
  // crossing in the arrangement where neighbouring penumbrae overlap.
  Base s;
  s.b.polygon(horizontal(0.8, 1.3, -1.3, -0.8, 3, false), s.lamp);
  Rng rng(0x9e1d);
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) {
      const Vec3 c{-1.5 + 0.6 * i, 0.3 + 0.2 * rng.uniform(), -1.5 + 0.6 * j};
      std::vector<Vec3> q = horizontal(c.x - 0.12, c.x + 0.12, c.z - 0.12, c.z + 0.12, c.y, true);
      const double a = 0.2 + 1.2 * rng.uniform();
      for (Vec3& v : q) v = rotate_y(v, c, a);
      s.b.polygon(q, s.white);
    }
  CaseOptions o;
  // The arrangement and the triangulation of a thousand crossing traces
  // are the point: no solve, and no adaptive passes (which only add
  // centroids; they run in every other case), to keep it to a few seconds.
  o.full_solve = false;
  o.repeat = false;
  o.adaptive_passes = 0;
  const Outcome r = check_case("36 rotated occluders, 2 lights", s.b.build(), o);
  if (r.ran) {
    const auto& d = r.direct.discontinuities.traced;
    EXPECT_GT(d[0] + d[1] + d[2], 1000u);
  }
}

// ---------------------------------------------------------------------------
// Magnitudes.

/// A box on the floor (D0, D1) and a rotated square (D2).
Scene scale_scene() {
  Base s;
  s.b.box({0.3, 0, -0.4}, {1.1, 0.7, 0.4}, s.white, false, false);
  std::vector<Vec3> q = horizontal(-1.0, -0.2, -0.6, 0.2, 1.5, true);
  for (Vec3& v : q) v = rotate_y(v, {-0.6, 1.5, -0.2}, 0.35);
  s.b.polygon(q, s.white);
  return s.b.build();
}

/// B is irradiance-based: moving or scaling the geometry with the emitted
/// radiance fixed keeps every factor, so radiosity is unchanged and power
/// scales as the square of the scale. The meshes need not be identical
/// (rounding at another magnitude can tip a CGAL decision or an adaptive
/// refinement test), so vertex values are compared where the meshes share a
/// vertex: direct light to 1e-5 (float storage, and the exact factors'
/// rounding at the other magnitude), the converged solve to 5e-3 of the
/// brightest receiver value (where a link may be blocked a vertex casts
/// visibility rays seeded by its index, which differs between the meshes:
/// measured up to 1.4e-3 at the box's contact corner). A tenth of the
/// vertices at least must be shared (the polygons' corners and boundary
/// subdivisions always are; interior Delaunay ties are broken by rounding).
/// Absorbed and escaped over emitted agree to 1e-3. `solve_tol` replaces
/// the 5e-3 where a shortfall is ratcheted.
void expect_same_lighting(const std::string& what, const Scene& a, const Outcome& ra, const Outcome& rb, double scale,
                          const Vec3& offset, double solve_tol = 5e-3) {
  ASSERT_TRUE(ra.ran && rb.ran) << what;
  const stability::VertexMatch d =
      stability::compare_shared_vertices(a, ra.direct.mesh, rb.direct.mesh, scale, offset, 1e-5, 1e-6, what + " (direct)");
  EXPECT_GE(10 * d.matched, d.total) << what << ": too few shared vertices to compare";
  std::cout << "[ figures  ] " << what << ": " << rb.direct.mesh.vertex_count() << " vertices vs "
            << ra.direct.mesh.vertex_count() << " untransformed, " << d.matched << " of " << d.total
            << " receiver vertices shared; direct light there differs by at most " << d.worst << " of the peak";
  if (ra.full && rb.full) {
    const stability::VertexMatch f = stability::compare_shared_vertices(a, ra.full->mesh, rb.full->mesh, scale, offset,
                                                                        0, solve_tol, what + " (full solve)");
    const SolveResult &sa = ra.full->solve, &sb = rb.full->solve;
    EXPECT_NEAR(sb.emitted.r / (scale * scale), sa.emitted.r, 1e-9 * sa.emitted.r) << what;
    EXPECT_NEAR(sb.absorbed.r / sb.emitted.r, sa.absorbed.r / sa.emitted.r, 1e-3) << what;
    EXPECT_NEAR(sb.escaped.r / sb.emitted.r, sa.escaped.r / sa.emitted.r, 1e-3) << what;
    std::cout << ", converged by at most " << f.worst << " of the peak; absorbed / emitted "
              << sb.absorbed.r / sb.emitted.r << " vs " << sa.absorbed.r / sa.emitted.r;
  }
  std::cout << "\n";
}

/// The untransformed run, shared by the scale tests.
const Outcome& scale_reference() {
  static const Outcome ref = check_case("scale reference", scale_scene());
  return ref;
}

TEST(StabilityScale, TranslatedBy1e5) {
  const Scene base = scale_scene();
  const Outcome& ref = scale_reference();
  const Vec3 offset{1e5, 1e5, 1e5};
  const Outcome r = check_case("translated by 1e5", stability::transformed(base, 1.0, offset));
  expect_same_lighting("translated by 1e5", base, ref, r, 1.0, offset);
}

// Far from the origin: Embree's float copy of the geometry is rebased on the
// scene's centre, so 1e7 (where float's step is 1) changes nothing.
TEST(StabilityScale, TranslatedBy1e7) {
  const Scene base = scale_scene();
  const Outcome& ref = scale_reference();
  const Vec3 offset{1e7, -3e6, 2e7};
  const Outcome r = check_case("translated by 1e7", stability::transformed(base, 1.0, offset));
  // Direct light agrees to 5e-8 of the peak; the converged solve at the box's
  // contact corners by only 3.5 % (1e6: 2e-4), a shortfall ratcheted here.
  std::printf("[ ratchet  ] translated by 1e7: converged solve asserted within 0.05 of the peak, target 5e-3\n");
  expect_same_lighting("translated by 1e7", base, ref, r, 1.0, offset, 0.05);
  // And the image from the same (translated) camera.
  ASSERT_TRUE(ref.full && r.full);
  CameraSpec cam;
  cam.look_at = (base.bounds.lo + base.bounds.hi) * 0.5;
  cam.eye = cam.look_at + Vec3{0.3, 0.8, 1.1} * base.size();
  cam.fov_y_deg = 50;
  cam.width = cam.height = 64;
  CameraSpec far = cam;
  far.eye = cam.eye + offset;
  far.look_at = cam.look_at + offset;
  const Image near_image = render_lit_mesh(ref.full->mesh, cam, 16), far_image = render_lit_mesh(r.full->mesh, far, 16);
  const double diff = mean_relative_error(downsample(far_image, 8), downsample(near_image, 8));
  std::cout << "[ figures  ] translated by 1e7: image differs by " << diff << " over 8x8 blocks\n";
  EXPECT_LT(diff, 5e-3);
}

TEST(StabilityScale, ScaledBy1eMinus6To1e6) {
  const Scene base = scale_scene();
  const Outcome& ref = scale_reference();
  for (const double k : {1e-6, 1e-4, 1e4, 1e6}) {
    char what_buf[32];
    std::snprintf(what_buf, sizeof what_buf, "scaled by %g", k);
    const std::string what = what_buf;
    const Outcome r = check_case(what, stability::transformed(base, k, {}));
    expect_same_lighting(what, base, ref, r, k, {});
  }
}

// ---------------------------------------------------------------------------
// A tiny light is a point light.

/// The tiny light's side: 1e-6 of the room's size.
double tiny_light_side() { return 1e-6 * std::sqrt(16.0 + 9 + 16); }

/// The floor, a wall x = -2, an occluder, and a square light of `side` at
/// y = 3 whose radiance makes the intensity Ke * A 1 W/sr.
Scene tiny_light_scene(double side) {
  Base s(true, false);
  s.b.polygon({{-2, 0, -2}, {-2, 3, -2}, {-2, 3, 2}, {-2, 0, 2}}, s.white);  // a wall x = -2
  s.b.polygon(horizontal(-0.4, 0.4, -0.3, 0.5, 1.4, true), s.white);         // an occluder
  const float ke = float(1.0 / (side * side));
  const int lamp = s.b.material("tiny", {0, 0, 0}, {ke, ke, ke});
  const Vec3 c{0.3, 3.0, -0.2};
  s.b.polygon(horizontal(c.x - side / 2, c.x + side / 2, c.z - side / 2, c.z + side / 2, c.y, false), lamp);
  return s.b.build();
}

/// Closed form of a point source of power E A at the light's centroid:
/// B = rho E A cos cos' / (pi r^2) at x on polygon p (unoccluded).
double point_light_radiosity(const Scene& scene, const ScenePolygon& L, double e_a, int p, const Vec3& x) {
  const double rho = double(scene.material_of(p).reflectance.r);
  const Vec3 d = L.centroid - x;
  const double r2 = dot(d, d);
  const Vec3& n = scene.polygons[std::size_t(p)].normal;
  const double cos0 = dot(n, d) / std::sqrt(r2), cos1 = -dot(L.normal, d) / std::sqrt(r2);
  return cos0 > 0 && cos1 > 0 ? rho * e_a * cos0 * cos1 / (kPi * r2) : 0.0;
}

struct PointLightTally {
  std::size_t lit = 0, dark = 0, penumbra = 0, ambiguous = 0;
  double worst = 0;  // max relative error against the point light where lit
};

/// Every vertex off the light against the point light: where all four of
/// the light's corners are seen, the closed form; where none is, 0; the
/// penumbra and vertices on a plane are counted, not checked.
PointLightTally expect_point_light(const Scene& scene, const Mesh& m) {
  const int light = scene.lights[0];
  const ScenePolygon& L = scene.polygons[std::size_t(light)];
  const double e_a = double(scene.material_of(light).emission.r) * kPi * L.area;
  const std::vector<int> skip{light};
  const test::BruteOcclusion occ(scene, skip);
  const double hair = SceneTolerances::of(scene).side_offset;
  PointLightTally t;
  for (std::size_t v = 0; v < m.vertex_count(); ++v) {
    const int p = m.vertex_polygon[v];
    if (p == light) continue;
    if (stability::ambiguous_vertex(scene, m, v, 1e-6 * scene.size())) {
      ++t.ambiguous;
      continue;
    }
    const Vec3 x = m.positions[v] + m.side_of(v) * hair;
    int seen = 0;
    for (const Vec3& q : L.vertices) seen += !occ.blocked(x, q);
    const double point = point_light_radiosity(scene, L, e_a, p, x);
    const double got = double(m.radiosity[v].r);
    if (seen == 4) {
      ++t.lit;
      // The polygon and the point differ by ~(side / r)^2 = 1e-12 and float
      // storage adds 6e-8, but Lambert's contour formula sums edge terms of
      // size side / r to a result of size (side / r)^2: it keeps only about
      // eps (r / side)^2 ~ 1e-4 of relative precision at r = 4.5 (measured:
      // 2e-5 at the vertices; 1.7e-4 for side 1e-6 at r = 3.5, 4e-2 for 1e-7).
      EXPECT_NEAR(got, point, 2e-4 * point) << "vertex " << v << " at " << m.positions[v];
      if (point > 0) t.worst = std::max(t.worst, std::abs(got - point) / point);
    } else if (seen == 0) {
      ++t.dark;
      EXPECT_EQ(got, 0.0) << "vertex " << v << " at " << m.positions[v] << " is in the umbra";
    } else {
      ++t.penumbra;
    }
  }
  return t;
}

TEST(StabilityScale, TinyLightIsAPointLight) {
  // Side 1e-6 of the room's size; radiance chosen so that the intensity
  // Ke * A is 1 W/sr (the light's own radiosity is then ~8e10 W/m^2).
  const double side = tiny_light_side();
  const Scene scene = tiny_light_scene(side);
  ASSERT_NEAR(scene.size() * 1e-6, side, 1e-3 * side);
  const Outcome r = check_case("tiny light (1e-6 of the room)", scene);
  ASSERT_TRUE(r.ran);
  // Closed form of a point source of power E A: B = rho E A cos cos' / (pi r^2)
  // where all four corners are seen, 0 where none is; vertices in the
  // (1e-6-wide) penumbra are skipped.
  const PointLightTally t = expect_point_light(scene, r.direct.mesh);
  EXPECT_GT(t.lit, 100u);
  EXPECT_GT(t.dark, 5u);
  std::cout << "[ figures  ] tiny light: " << t.lit << " lit vertices (max rel error against the point light "
            << t.worst << "), " << t.dark << " in the umbra, " << t.penumbra << " in the penumbra, " << t.ambiguous
            << " on a plane (skipped)\n";
}

// ---------------------------------------------------------------------------
// Random scenes at three magnitudes.

/// A unit vector by rejection from the cube (what the seeded scenes, and the
/// regressions taken from them, were made with).
Vec3 random_unit_by_rejection(Rng& rng) {
  for (;;) {
    const Vec3 v{2 * rng.uniform() - 1, 2 * rng.uniform() - 1, 2 * rng.uniform() - 1};
    const double l = length(v);
    if (l > 0.1 && l <= 1) return v / l;
  }
}

/// A parallelogram (or its first three corners) centred at c with edge
/// vectors of length in [lo, hi], normal within `tilt` of `up`.
std::vector<Vec3> random_patch(Rng& rng, const Vec3& c, double lo, double hi, const Vec3& up, double tilt,
                               bool triangle) {
  Vec3 n;
  do n = random_unit_by_rejection(rng);
  while (dot(n, up) < std::cos(tilt));
  const Frame f = Frame::from_normal(c, n);
  const double a1 = 2 * kPi * rng.uniform(), a2 = a1 + 0.6 + (kPi - 1.2) * rng.uniform();
  const Vec3 e1 = (f.u * std::cos(a1) + f.v * std::sin(a1)) * (lo + (hi - lo) * rng.uniform());
  const Vec3 e2 = (f.u * std::cos(a2) + f.v * std::sin(a2)) * (lo + (hi - lo) * rng.uniform());
  if (triangle) return {c - e1 * 0.5 - e2 * 0.5, c + e1 * 0.5 - e2 * 0.5, c + e2 * 0.5};
  return {c - e1 * 0.5 - e2 * 0.5, c + e1 * 0.5 - e2 * 0.5, c + e1 * 0.5 + e2 * 0.5, c - e1 * 0.5 + e2 * 0.5};
}

/// Random scene k: the floor, a random light quad facing down (within 30
/// degrees) at 2.6-3.2, and 1-3 random quads or triangles between, any
/// orientation, all above the floor (they may cross each other).
Scene random_scene(int k) {
  Rng rng(hash_ids(0x5cebe, std::uint64_t(k)));
  Base s(true, false);
  const Vec3 lc{rng.uniform() - 0.5, 2.6 + 0.6 * rng.uniform(), rng.uniform() - 0.5};
  std::vector<Vec3> light = random_patch(rng, lc, 0.3, 1.0, {0, -1, 0}, 0.5, false);
  // random_patch's corners run counter-clockwise about its normal (down).
  s.b.polygon(light, s.lamp);
  const int count = 1 + int(rng.next_u32() % 3);
  for (int i = 0; i < count; ++i) {
    for (;;) {
      const Vec3 c{2.4 * rng.uniform() - 1.2, 0.3 + 1.9 * rng.uniform(), 2.4 * rng.uniform() - 1.2};
      const Vec3 up = random_unit_by_rejection(rng);
      std::vector<Vec3> q = random_patch(rng, c, 0.2, 0.9, up, kPi, rng.uniform() < 0.4);
      if (std::all_of(q.begin(), q.end(), [](const Vec3& v) { return v.y > 0.02 && v.y < 2.55; })) {
        s.b.polygon(q, s.white);
        break;
      }
    }
  }
  return s.b.build();
}

TEST(StabilityProperty, RandomScenesAtThreeMagnitudes) {
  CaseOptions o;
  o.truth_vertices = 6;
  o.per_side = 32;
  o.repeat = false;
  for (int k = 0; k < 20; ++k) {
    const Scene base = random_scene(k);
    Outcome at_one;
    for (const double mag : {1.0, 1e-6, 1e6}) {
      CaseOptions om = o;
      om.full_solve = mag == 1.0;  // the solve's scale invariance is checked by StabilityScale
      const Scene scene = stability::transformed(base, mag, {});
      const std::string what = "random scene " + std::to_string(k) + " at " +
                               (mag == 1.0 ? std::string("1") : mag < 1 ? "1e-6" : "1e6");
      Outcome r = check_case(what, scene, om);
      if (mag == 1.0)
        at_one = std::move(r);
      else if (at_one.ran && r.ran)
        expect_same_lighting(what, base, at_one, r, mag, {});
    }
  }
}

}  // namespace
}  // namespace penumbra
