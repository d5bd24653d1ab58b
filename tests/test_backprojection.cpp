// visible_light_factor (backprojection, meshing/backprojection.cpp) against
// independent truth: closed-form factors of the visible part computed by hand,
// and Monte Carlo over the light with a brute-force segment-polygon test.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "geometry/polygon.h"
#include "meshing/backprojection.h"
#include "meshing/discontinuity.h"
#include "radiosity/form_factor.h"
#include "scene/scene.h"
#include "support/direct_truth.h"
#include "support/scene_builder.h"

namespace penumbra {
namespace {

using Loop = std::vector<Vec3>;

/// A floor (polygon 0, z = 0, facing up), one light (polygon 1, facing down)
/// and the occluders (2, 3, ...), all mapped by x -> x * scale + offset.
struct LitScene {
  Scene scene;
  int light = 1;
  std::vector<int> occluders;
  double scale = 1;
  Vec3 offset;
  Vec3 map(const Vec3& x) const { return x * scale + offset; }
  const ScenePolygon& light_polygon() const { return scene.polygons[std::size_t(light)]; }
};

/// Square light of side `side` centred at (cx, cy, z), normal -z.
Loop square_light(double cx, double cy, double z, double side) {
  const double h = side / 2;
  return {{cx - h, cy - h, z}, {cx - h, cy + h, z}, {cx + h, cy + h, z}, {cx + h, cy - h, z}};
}

/// Axis-aligned rectangle [x0, x1] x [y0, y1] at height z.
Loop rect(double x0, double x1, double y0, double y1, double z) {
  return {{x0, y0, z}, {x1, y0, z}, {x1, y1, z}, {x0, y1, z}};
}

LitScene make_setup(const Loop& light, const std::vector<Loop>& occluders, double scale = 1, Vec3 offset = {}) {
  LitScene s;
  s.scale = scale;
  s.offset = offset;
  test::SceneBuilder b;
  const int white = b.material("white", {0.5f, 0.5f, 0.5f});
  const int lamp = b.material("lamp", {0, 0, 0}, {1, 1, 1});
  auto mapped = [&](const Loop& l) {
    Loop m;
    for (const Vec3& v : l) m.push_back(s.map(v));
    return m;
  };
  b.polygon(mapped(rect(-2, 2, -2, 2, 0)), white);
  b.polygon(mapped(light), lamp);
  for (const Loop& o : occluders) b.polygon(mapped(o), white);
  s.scene = b.build();
  // Every polygon after the floor and the light: occluders in one plane that
  // overlap come out of the build as the smaller and the rest of the larger
  // (remove_covered_parts), which hide what the two did.
  for (int p = 2; p < int(s.scene.polygons.size()); ++p) s.occluders.push_back(p);
  return s;
}

VisibleLight visible(const LitScene& s, const Vec3& p, const Vec3& n) {
  return visible_light_factor(s.scene, s.map(p), n, s.light, s.occluders);
}

double plain(const LitScene& s, const Vec3& p, const Vec3& n) {
  const ScenePolygon& L = s.light_polygon();
  return point_front_form_factor(s.map(p), n, L.vertices, L.normal);
}

/// The closed-form factor of a region of the light given by hand.
double region_factor(const LitScene& s, const Vec3& p, const Vec3& n, const Loop& region) {
  return point_front_form_factor(p, n, region, s.light_polygon().normal);
}

// --- brute force ----------------------------------------------------------------

struct Estimate {
  double mean = 0, sigma = 0;
  long hidden = 0, seen = 0;  // light samples hidden / seen from p (any kernel)
};

/// F = 1/pi \int_light cos cos / r^2 V dA, uniform samples over a
/// parallelogram light (vertices 0, 1, 3 span it).
Estimate monte_carlo(const LitScene& s, const Vec3& p, const Vec3& n, int samples, std::uint64_t seed) {
  const ScenePolygon& L = s.light_polygon();
  const Vec3 o = L.vertices[0], e1 = L.vertices[1] - o, e2 = L.vertices[3] - o;
  const double area = length(cross(e1, e2));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u01(0, 1);
  const std::vector<int> skip{0, s.light};  // every polygon but the floor and the light: the occluders
  const test::BruteOcclusion occ(s.scene, skip);
  Estimate est;
  double sum = 0, sum2 = 0;
  for (int i = 0; i < samples; ++i) {
    const Vec3 y = o + e1 * u01(rng) + e2 * u01(rng);
    const bool blocked = occ.blocked(p, y);
    blocked ? ++est.hidden : ++est.seen;
    if (blocked) continue;
    const Vec3 r = y - p;
    const double r2 = length2(r);
    const double cp = std::max(0.0, dot(n, r)), cl = std::max(0.0, -dot(L.normal, r));
    const double f = area * cp * cl / (kPi * r2 * r2);
    sum += f;
    sum2 += f * f;
  }
  est.mean = sum / samples;
  const double var = std::max(0.0, sum2 / samples - est.mean * est.mean);
  est.sigma = std::sqrt(var / samples);
  return est;
}

void expect_matches_monte_carlo(const LitScene& s, const Vec3& p, const Vec3& n, std::uint64_t seed,
                                int samples = 1000000) {
  const VisibleLight v = visible(s, p, n);
  const Estimate mc = monte_carlo(s, p, n, samples, seed);
  EXPECT_NEAR(v.factor, mc.mean, 4 * mc.sigma + 1e-12) << "p = " << p << ", n = " << n;
  if (mc.seen > 0) {
    EXPECT_NE(v.visibility_class, 0) << "p = " << p;
  }
  if (mc.hidden > 0) {
    EXPECT_NE(v.visibility_class, 2) << "p = " << p;
  }
}

const Vec3 kUp{0, 0, 1};

// --- (a) no occluder ------------------------------------------------------------

TEST(Backprojection, NoOccluderIsThePlainFactor) {
  const LitScene s = make_setup(square_light(0, 0, 1, 1), {});
  for (const Vec3 p : {Vec3{0, 0, 0}, Vec3{0.7, -0.3, 0}, Vec3{1.9, 1.9, 0}}) {
    const VisibleLight v = visible(s, p, kUp);
    EXPECT_EQ(v.factor, plain(s, p, kUp));
    EXPECT_EQ(v.visibility_class, 2);
  }
  // Occluders that do not reach over the light change nothing either.
  const LitScene t = make_setup(square_light(0, 0, 1, 1), {rect(1.5, 1.9, -0.2, 0.2, 0.5), rect(-1, 1, -1, 1, 1.5)});
  const VisibleLight v = visible(t, {0.1, 0.1, 0}, kUp);
  EXPECT_EQ(v.factor, plain(t, {0.1, 0.1, 0}, kUp));
  EXPECT_EQ(v.visibility_class, 2);
}

// --- (b) full cover ---------------------------------------------------------------

TEST(Backprojection, CoveringOccluderHidesTheLight) {
  const LitScene s = make_setup(square_light(0, 0, 1, 1), {rect(-2, 2, -2, 2, 0.5)});
  const VisibleLight v = visible(s, {0.1, 0.2, 0}, kUp);
  EXPECT_EQ(v.factor, 0);
  EXPECT_EQ(v.visibility_class, 0);
}

TEST(Backprojection, UnionOfOccludersCoversTheLight) {
  // Neither alone covers the light; together (overlapping, at two heights) they do.
  const LitScene s = make_setup(square_light(0, 0, 1, 1), {rect(-2, 0.05, -2, 2, 0.5), rect(-0.05, 2, -2, 2, 0.4)});
  const VisibleLight v = visible(s, {0.0, 0.1, 0}, kUp);
  EXPECT_EQ(v.factor, 0);
  EXPECT_EQ(v.visibility_class, 0);
  // Two occluders at one height sharing an edge exactly: no crack between them.
  const LitScene t = make_setup(square_light(0, 0, 1, 1), {rect(-2, 0.013, -2, 2, 0.5), rect(0.013, 2, -2, 2, 0.5)});
  const VisibleLight w = visible(t, {0.31, -0.17, 0}, kUp);
  EXPECT_EQ(w.factor, 0);
  EXPECT_EQ(w.visibility_class, 0);
}

// --- (c) half cover, closed form ----------------------------------------------------

TEST(Backprojection, HalfCoverMatchesTheHalfLight) {
  // The occluder's edge x = 0, p and the light's middle line x = 0 are coplanar:
  // exactly the half x > 0 of the light is seen.
  const LitScene s = make_setup(square_light(0, 0, 1, 1), {rect(-2, 0, -2, 2, 0.5)});
  const Loop half = rect(0, 0.5, -0.5, 0.5, 1);
  for (const Vec3 p : {Vec3{0, -0.2, 0}, Vec3{0, 0, 0}, Vec3{0, 0.8, 0.3}})
    for (const Vec3 n : {kUp, normalize(Vec3{0.3, -0.2, 1}), normalize(Vec3{-1, 0, 0.4})}) {
      const VisibleLight v = visible(s, p, n);
      const double truth = region_factor(s, p, n, half);
      EXPECT_NEAR(v.factor, truth, 1e-12 * truth) << "p = " << p << ", n = " << n;
      EXPECT_EQ(v.visibility_class, 1);
    }
}

TEST(Backprojection, NonConvexLight) {
  // An L-shaped light: [-0.5, 0.5] x [-0.5, 0] plus [-0.5, 0] x [0, 0.5], facing down.
  const Loop ell{{-0.5, -0.5, 1}, {-0.5, 0.5, 1}, {0, 0.5, 1}, {0, 0, 1}, {0.5, 0, 1}, {0.5, -0.5, 1}};
  const LitScene s = make_setup(ell, {rect(-2, 0, -2, 2, 0.5)});
  const Vec3 p{0, -0.1, 0};
  const VisibleLight v = visible(s, p, kUp);
  const double truth = region_factor(s, p, kUp, rect(0, 0.5, -0.5, 0, 1));
  EXPECT_NEAR(v.factor, truth, 1e-12 * truth);
  EXPECT_EQ(v.visibility_class, 1);
  // Two occluders: x < 0 at one height, y < -0.25 at another; what is left
  // is [0, 0.5] x [-0.25, 0].
  const LitScene t = make_setup(ell, {rect(-2, 0, -2, 2, 0.5), rect(-2, 2, -2, p.y + (-0.25 - p.y) * 0.7, 0.7)});
  const VisibleLight w = visible(t, p, kUp);
  const double truth2 = region_factor(t, p, kUp, rect(0, 0.5, -0.25, 0, 1));
  EXPECT_NEAR(w.factor, truth2, 1e-12 * truth2);
  EXPECT_EQ(w.visibility_class, 1);
}

// --- (d) random configurations vs Monte Carlo -----------------------------------------

/// A planar simple quad (convex or not) around a random c, tilted up to 60 degrees.
Loop random_quad(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  const Vec3 c{-0.6 + 1.2 * u(rng), -0.6 + 1.2 * u(rng), 0.2 + 0.6 * u(rng)};
  const double tilt = u(rng) * kPi / 3, azimuth = u(rng) * 2 * kPi;
  const Vec3 m{std::sin(tilt) * std::cos(azimuth), std::sin(tilt) * std::sin(azimuth), std::cos(tilt)};
  const Frame f = Frame::from_normal(c, m);
  const double r = 0.1 + 0.2 * u(rng);
  // Angular gaps below pi keep it star-shaped around c, hence simple.
  const double start = u(rng) * 2 * kPi;
  Loop q;
  for (int i = 0; i < 4; ++i) {
    const double a = start + i * kPi / 2 + (u(rng) - 0.5) * kPi / 3;
    const double ri = r * (0.4 + 0.6 * u(rng));
    q.push_back(f.to_world({ri * std::cos(a), ri * std::sin(a)}));
  }
  return q;
}

TEST(Backprojection, RandomConfigurationsMatchMonteCarlo) {
  std::mt19937_64 rng(20260101);
  std::uniform_real_distribution<double> u(0, 1);
  for (int config = 0; config < 12; ++config) {
    std::vector<Loop> occ;
    const int k = 1 + config % 3;
    for (int i = 0; i < k; ++i) occ.push_back(random_quad(rng));
    const double cx = 0.4 * u(rng) - 0.2, cy = 0.4 * u(rng) - 0.2, side = 0.6 + 0.6 * u(rng);
    const LitScene s = make_setup(square_light(cx, cy, 1, side), occ);
    for (int j = 0; j < 3; ++j) {
      const Vec3 p{-1 + 2 * u(rng), -1 + 2 * u(rng), 0};
      const double tilt = u(rng) * kPi / 4, az = u(rng) * 2 * kPi;
      const Vec3 n{std::sin(tilt) * std::cos(az), std::sin(tilt) * std::sin(az), std::cos(tilt)};
      SCOPED_TRACE("config " + std::to_string(config) + " point " + std::to_string(j));
      expect_matches_monte_carlo(s, p, n, std::uint64_t(1000 * config + j));
    }
  }
}

// --- (e) overlapping projections ----------------------------------------------------

TEST(Backprojection, OverlappingOccludersAreNotSubtractedTwice) {
  // Rectangles A', B' on the light's plane (z = 1), overlapping; the occluders
  // are their preimages from p at heights 0.3 and 0.6.
  const Vec3 p{0.05, 0.02, 0};
  const double a[4] = {-0.3, 0.1, -0.3, 0.2}, b[4] = {-0.1, 0.35, -0.1, 0.4};
  auto preimage = [&](const double* r, double h) {
    return rect(p.x + (r[0] - p.x) * h, p.x + (r[1] - p.x) * h, p.y + (r[2] - p.y) * h,
                p.y + (r[3] - p.y) * h, h);
  };
  const LitScene s = make_setup(square_light(0, 0, 1, 1), {preimage(a, 0.3), preimage(b, 0.6)});
  for (const Vec3 n : {kUp, normalize(Vec3{0.5, 0.5, 1})}) {
    const double fl = plain(s, p, n);
    const double fa = region_factor(s, p, n, rect(a[0], a[1], a[2], a[3], 1));
    const double fb = region_factor(s, p, n, rect(b[0], b[1], b[2], b[3], 1));
    const double fab = region_factor(s, p, n, rect(b[0], a[1], b[2], a[3], 1));  // A' n B'
    const double truth = fl - fa - fb + fab;
    const VisibleLight v = visible(s, p, n);
    EXPECT_NEAR(v.factor, truth, 1e-12 * truth);
    EXPECT_GT(fab, 1e-3);  // the overlap matters: subtracting it twice would show
    EXPECT_EQ(v.visibility_class, 1);
  }
  expect_matches_monte_carlo(s, p, kUp, 77);
}

// --- (f) occluders crossing the planes ----------------------------------------------

TEST(Backprojection, OnlyThePartBetweenThePlanesCounts) {
  const Vec3 p{0.1, 0, 0.2};
  // Rises through p's parallel plane z = 0.2; pierces the light plane z = 1.
  const Loop below{{-0.4, -0.3, 0.05}, {0.0, -0.3, 0.05}, {0.0, 0.3, 0.45}, {-0.4, 0.3, 0.45}};
  const Loop above{{0.2, -0.3, 0.8}, {0.45, -0.3, 0.8}, {0.45, 0.3, 1.2}, {0.2, 0.3, 1.2}};
  const LitScene s = make_setup(square_light(0, 0, 1, 1), {below, above});
  // The same occluders cut to the slab by hand.
  Loop below_cut = clip_polygon(below, Plane::through(p, kUp));
  Loop above_cut = clip_polygon(above, Plane::through({0, 0, 1}, -kUp));
  const LitScene cut = make_setup(square_light(0, 0, 1, 1), {below_cut, above_cut});
  for (const Vec3 n : {kUp, normalize(Vec3{-0.4, 0.1, 1})}) {
    const VisibleLight v = visible(s, p, n), w = visible(cut, p, n);
    EXPECT_EQ(v.visibility_class, 1);
    EXPECT_NEAR(v.factor, w.factor, 1e-9 * w.factor);
    expect_matches_monte_carlo(s, p, n, 5);
  }
}

// --- (g) contact and edge-on ----------------------------------------------------------

TEST(Backprojection, OccluderContainingPDoesNotBlock) {
  // A sheet lying on the floor: p inside it, on its edge, at its corner.
  const LitScene s = make_setup(square_light(0, 0, 1, 1), {rect(-0.3, 0.3, -0.3, 0.3, 0)});
  for (const Vec3 p : {Vec3{0, 0, 0}, Vec3{0.3, 0.1, 0}, Vec3{0.3, 0.3, 0}, Vec3{0.1, 0.3, 0}}) {
    const VisibleLight v = visible(s, p, kUp);
    EXPECT_EQ(v.factor, plain(s, p, kUp)) << p;
    EXPECT_EQ(v.visibility_class, 2) << p;
  }
  // A plate tilted by 30 degrees whose edge passes through p (p on a wall x = 0).
  const double c = std::cos(kPi / 6) * 0.3, h = std::sin(kPi / 6) * 0.3;
  const LitScene t = make_setup(square_light(0, 0, 1, 1),
                             {Loop{{0, -0.3, 0.5}, {c, -0.3, 0.5 + h}, {c, 0.3, 0.5 + h}, {0, 0.3, 0.5}}});
  const Vec3 p{0, 0.1, 0.5}, n{1, 0, 0};
  const VisibleLight v = visible(t, p, n);
  EXPECT_EQ(v.factor, plain(t, p, n));
  EXPECT_EQ(v.visibility_class, 2);
  expect_matches_monte_carlo(t, p, n, 9);
}

TEST(Backprojection, TheBackFacesOfAClosedSolidChangeNothingOutsideIt) {
  // A closed box floating above the floor and a closed octahedron: from
  // points outside their bounding boxes the back faces are skipped
  // (closed_surfaces), and the visible light is what it is with them. (For
  // a point outside a closed solid the front faces alone and the back faces
  // alone each cast its whole shadow.)
  test::SceneBuilder b;
  const int m = b.material("m", {0.5f, 0.5f, 0.5f});
  b.box({-0.4, -0.3, 0.3}, {0.1, 0.2, 0.6}, m);
  const Vec3 c{0.5, 0.4, 0.5};
  const Vec3 x{0.2, 0, 0}, y{0, 0.2, 0}, z{0, 0, 0.2};
  for (const Vec3 sx : {x, -x})
    for (const Vec3 sy : {y, -y})
      for (const Vec3 sz : {z, -z}) {
        std::vector<Vec3> t{c + sx, c + sy, c + sz};
        if (dot(cross(sy - sx, sz - sx), sx + sy + sz) < 0) std::swap(t[1], t[2]);
        b.polygon(t, m);
      }
  // And a box without a bottom, hanging: open, its top seen from below hides
  // the light, and must be projected.
  b.box({0.5, -0.9, 0.3}, {0.9, -0.5, 0.6}, m);
  const Scene solids = b.build();
  std::vector<Loop> faces;
  for (const ScenePolygon& p : solids.polygons)
    if (&p - solids.polygons.data() < 14 || p.normal.z > -0.5) faces.push_back(p.vertices);
  LitScene s = make_setup(square_light(0, 0, 1, 1), faces);
  for (std::size_t p = 2; p < s.scene.polygons.size(); ++p)
    ASSERT_EQ(s.scene.closed_bounds[p].empty(), p >= 2 + 6 + 8) << p;
  LitScene all = s;
  all.scene.closed_bounds.assign(all.scene.polygons.size(), Bounds3{});
  int partly = 0;
  for (double u = -1.5; u <= 1.5; u += 0.125)
    for (double v = -1.5; v <= 1.5; v += 0.125) {
      const Vec3 p{u, v, 0};
      const VisibleLight culled = visible(s, p, kUp), whole = visible(all, p, kUp);
      EXPECT_NEAR(culled.factor, whole.factor, 1e-12 + 1e-9 * whole.factor) << p;
      EXPECT_EQ(culled.visibility_class, whole.visibility_class) << p;
      partly += whole.visibility_class == 1;
    }
  EXPECT_GT(partly, 50) << "the solids shadow much of the floor";
  // Against independent truth: under the open box, the octahedron, beside the box.
  expect_matches_monte_carlo(s, {0.625, -0.75, 0}, kUp, 21, 200000);
  expect_matches_monte_carlo(s, {0.75, 0.5, 0}, kUp, 22, 200000);
  expect_matches_monte_carlo(s, {-0.5, 0.25, 0}, kUp, 23, 200000);
}

std::vector<Loop> box_faces(const Vec3& lo, const Vec3& hi) {
  test::SceneBuilder b;
  const int m = b.material("m", {0.5f, 0.5f, 0.5f});
  b.box(lo, hi, m);
  const Scene box = b.build();
  std::vector<Loop> faces;
  for (const auto& f : box.polygons) faces.push_back(f.vertices);
  return faces;
}

TEST(Backprojection, BoxStandingOnTheFloor) {
  const LitScene s = make_setup(square_light(0, 0, 1, 1), box_faces({-0.2, -0.2, 0}, {0.2, 0.2, 0.3}));
  // Under the box, on its bottom face: the bottom does not count, the rest hides all.
  const VisibleLight under = visible(s, {0.05, -0.1, 0}, kUp);
  EXPECT_EQ(under.factor, 0);
  EXPECT_EQ(under.visibility_class, 0);
  // At the foot of the wall x = 0.2: everything of the box projects to x <= 0.2,
  // so the strip x in [0.2, 0.5] of the light is what p sees.
  for (const Vec3 p : {Vec3{0.2, 0, 0}, Vec3{0.2, -0.13, 0}}) {
    const VisibleLight v = visible(s, p, kUp);
    const double truth = region_factor(s, p, kUp, rect(0.2, 0.5, -0.5, 0.5, 1));
    EXPECT_NEAR(v.factor, truth, 1e-12 * truth) << p;
    EXPECT_EQ(v.visibility_class, 1) << p;
  }
  // At the corner (0.2, 0.2): the box hides the quadrant x, y < 0.2 of the light.
  const Vec3 corner{0.2, 0.2, 0};
  const VisibleLight v = visible(s, corner, kUp);
  const double truth = plain(s, corner, kUp) - region_factor(s, corner, kUp, rect(-0.5, 0.2, -0.5, 0.2, 1));
  EXPECT_NEAR(v.factor, truth, 1e-12 * truth);
  EXPECT_EQ(v.visibility_class, 1);
  expect_matches_monte_carlo(s, corner, kUp, 4);
  expect_matches_monte_carlo(s, {0.2, -0.13, 0}, kUp, 3);
}

TEST(Backprojection, DegenerateOccludersAreSkipped) {
  const LitScene s = make_setup(
      square_light(0, 0, 1, 1),
      {Loop{{-0.1, 0, 0.5}, {0, 0, 0.5}, {0.1, 0, 0.5}},                      // collinear: no area
       Loop{{0.1, -0.2, 0.2}, {0.1, 0.2, 0.2}, {0.1, 0.2, 0.8}, {0.1, -0.2, 0.8}},  // edge-on from p
       Loop{{0, 0, 0.5}, {0, 0, 0.5}, {0, 0, 0.5}}});                          // a point
  const Vec3 p{0.1, 0, 0};
  const VisibleLight v = visible(s, p, kUp);
  EXPECT_EQ(v.factor, plain(s, p, kUp));
  EXPECT_EQ(v.visibility_class, 2);
  // p on the light's plane: nothing fits between; p behind the light: no factor.
  const LitScene h = make_setup(square_light(0, 0, 1, 1), {rect(-2, 0, -2, 2, 0.5), rect(-2, 0, -2, 2, 1.5)});
  const VisibleLight on = visible(h, {0.7, 0, 1}, {-1, 0, 0});
  EXPECT_EQ(on.factor, plain(h, {0.7, 0, 1}, {-1, 0, 0}));
  EXPECT_EQ(on.visibility_class, 2);
  const VisibleLight behind = visible(h, {0, 0.1, 2}, -kUp);
  EXPECT_EQ(behind.factor, 0);
  EXPECT_EQ(behind.visibility_class, 1);
  // Repeated vertices: a triangle given as a quad hides what the triangle does.
  const Loop tri{{-0.2, -0.2, 0.5}, {0.2, -0.2, 0.5}, {0.0, 0.2, 0.5}};
  const LitScene t = make_setup(square_light(0, 0, 1, 1), {Loop{tri[0], tri[1], tri[1], tri[2]}});
  const LitScene u = make_setup(square_light(0, 0, 1, 1), {tri});
  EXPECT_NEAR(visible(t, p, kUp).factor, visible(u, p, kUp).factor, 1e-15);
}

TEST(Backprojection, NonConvexOccluderEqualsItsPieces) {
  // An L-shaped occluder and the two rectangles that make it up.
  const Loop ell{{-0.3, -0.3, 0.5}, {0.2, -0.3, 0.5}, {0.2, -0.1, 0.5}, {-0.1, -0.1, 0.5}, {-0.1, 0.25, 0.5},
                 {-0.3, 0.25, 0.5}};
  const LitScene s = make_setup(square_light(0, 0, 1, 1), {ell});
  const LitScene t = make_setup(square_light(0, 0, 1, 1), {rect(-0.3, 0.2, -0.3, -0.1, 0.5), rect(-0.3, -0.1, -0.1, 0.25, 0.5)});
  for (const Vec3 p : {Vec3{0, 0, 0}, Vec3{0.4, -0.3, 0}, Vec3{-0.5, 0.6, 0}}) {
    const VisibleLight v = visible(s, p, kUp), w = visible(t, p, kUp);
    EXPECT_NEAR(v.factor, w.factor, 1e-12 * w.factor) << p;
    EXPECT_EQ(v.visibility_class, w.visibility_class) << p;
  }
  expect_matches_monte_carlo(s, {0.4, -0.3, 0}, kUp, 11);
}

TEST(Backprojection, ExactlyAlignedOccludersOnAGrid) {
  // Every projected edge falls on the 1/8 grid of the light [-0.5, 0.5]^2:
  // edges that coincide with each other and with the light's, corners that
  // touch. Each grid cell is then wholly hidden or wholly seen, and the truth
  // is the sum of the factors of the seen cells.
  std::mt19937_64 rng(8);
  std::uniform_int_distribution<int> coord(-8, 8), count(1, 4), level(0, 1), cell(-8, 8);
  for (int trial = 0; trial < 150; ++trial) {
    const Vec3 p{cell(rng) / 8.0, cell(rng) / 8.0, 0};
    struct Box { double x0, x1, y0, y1; };  // on the light's plane
    std::vector<Box> shadows;
    std::vector<Loop> occ;
    for (int k = count(rng); k > 0; --k) {
      int a = coord(rng), b = coord(rng), c = coord(rng), d = coord(rng);
      if (a == b) ++b;
      if (c == d) ++d;
      const Box box{std::min(a, b) / 8.0, std::max(a, b) / 8.0, std::min(c, d) / 8.0, std::max(c, d) / 8.0};
      shadows.push_back(box);
      const double h = level(rng) ? 0.5 : 0.25;  // preimage from p at height h
      occ.push_back(rect(p.x + (box.x0 - p.x) * h, p.x + (box.x1 - p.x) * h, p.y + (box.y0 - p.y) * h,
                         p.y + (box.y1 - p.y) * h, h));
    }
    const LitScene s = make_setup(square_light(0, 0, 1, 1), occ);
    double truth = 0;
    int seen = 0;
    for (int i = 0; i < 8; ++i)
      for (int j = 0; j < 8; ++j) {
        const double x0 = -0.5 + i / 8.0, y0 = -0.5 + j / 8.0;
        bool hidden = false;
        for (const Box& b : shadows)
          hidden = hidden || (b.x0 <= x0 && x0 + 0.125 <= b.x1 && b.y0 <= y0 && y0 + 0.125 <= b.y1);
        if (hidden) continue;
        ++seen;
        truth += region_factor(s, p, kUp, rect(x0, x0 + 0.125, y0, y0 + 0.125, 1));
      }
    const VisibleLight v = visible(s, p, kUp);
    SCOPED_TRACE("trial " + std::to_string(trial));
    EXPECT_NEAR(v.factor, truth, 1e-12 + 1e-11 * truth) << "p = " << p;
    EXPECT_EQ(v.visibility_class, seen == 0 ? 0 : seen == 64 ? 2 : 1) << "p = " << p;
  }
}

// --- (g2) many pieces over one another ---------------------------------------------------

/// The rectangle [x0, x1] x [y0, y1] at height z as 2 * cells^2 triangles of a grid.
std::vector<Loop> tiled_rect(double x0, double x1, double y0, double y1, double z, int cells) {
  std::vector<Loop> out;
  auto at = [&](int i, int j) { return Vec3{x0 + (x1 - x0) * i / cells, y0 + (y1 - y0) * j / cells, z}; };
  for (int i = 0; i < cells; ++i)
    for (int j = 0; j < cells; ++j) {
      out.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      out.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  return out;
}

TEST(Backprojection, TwoTiledOccludersOverOneAnother) {
  // Two rectangles, each tiled by 800 triangles, at heights 0.5 and 0.25,
  // whose shadows on the light overlap in part: 1,600 pieces sharing edges
  // and lying over one another. What is seen is the light minus the union
  // of the two rectangles' shadows, by hand: light - A' - B' + (A' n B').
  const Vec3 p{0.03, -0.02, 0};
  const double a[4] = {-0.4, 0.2, -0.3, 0.3}, b[4] = {-0.1, 0.45, -0.45, 0.1};
  auto preimage = [&](const double* r, double h) {
    return tiled_rect(p.x + (r[0] - p.x) * h, p.x + (r[1] - p.x) * h, p.y + (r[2] - p.y) * h, p.y + (r[3] - p.y) * h,
                      h, 20);
  };
  std::vector<Loop> occ = preimage(a, 0.5);
  for (Loop& t : preimage(b, 0.25)) occ.push_back(std::move(t));
  const LitScene s = make_setup(square_light(0, 0, 1, 1), occ);
  for (const Vec3 n : {kUp, normalize(Vec3{-0.3, 0.4, 1})}) {
    const double truth = plain(s, p, n) - region_factor(s, p, n, rect(a[0], a[1], a[2], a[3], 1)) -
                         region_factor(s, p, n, rect(b[0], b[1], b[2], b[3], 1)) +
                         region_factor(s, p, n, rect(b[0], a[1], a[2], b[3], 1));
    const VisibleLight v = visible(s, p, n);
    EXPECT_NEAR(v.factor, truth, 1e-10 * truth) << "n = " << n;
    EXPECT_EQ(v.visibility_class, 1);
  }
}

TEST(Backprojection, TessellatedSphereMatchesMonteCarlo) {
  // 528 triangles whose front and back halves project over each other: an
  // umbra under the sphere, penumbra around it, and a point that sees the
  // whole light past the sphere's side.
  const LitScene s = make_setup(square_light(0, 0, 1, 0.6), test::uv_sphere({0, 0, 0.5}, 0.2, 12, 24));
  ASSERT_EQ(s.occluders.size(), 528u);
  EXPECT_EQ(visible(s, {0, 0, 0}, kUp).visibility_class, 0);
  for (const Vec3 p : {Vec3{0.22, 0.1, 0}, Vec3{0.38, -0.25, 0}, Vec3{-0.1, 0.3, 0}})
    expect_matches_monte_carlo(s, p, kUp, 500, 200000);
  const VisibleLight far = visible(s, {1.5, 1.5, 0}, kUp);
  EXPECT_EQ(far.visibility_class, 2);
  EXPECT_EQ(far.factor, plain(s, {1.5, 1.5, 0}, kUp));
}

// --- (h) scale invariance --------------------------------------------------------------

TEST(Backprojection, ScaleAndTranslationInvariant) {
  const std::vector<Loop> occ{rect(-0.1, 0.05, -0.12, 0.03, 0.3), rect(-0.05, 0.2, -0.05, 0.2, 0.6),
                              Loop{{0.1, -0.3, 0.4}, {0.3, -0.3, 0.5}, {0.3, -0.1, 0.55}, {0.1, -0.1, 0.45}}};
  const Vec3 p{0.05, 0.02, 0}, n = normalize(Vec3{0.2, -0.1, 1});
  const LitScene base = make_setup(square_light(0, 0, 1, 1), occ);
  const VisibleLight ref = visible(base, p, n);
  ASSERT_EQ(ref.visibility_class, 1);
  const struct { double scale; Vec3 offset; } cases[] = {
      {1e-4, {}}, {1e4, {}}, {1, {1e5, -1e5, 1e5}}, {1e4, {1e5, 3e5, -2e5}}};
  for (const auto& c : cases) {
    const LitScene s = make_setup(square_light(0, 0, 1, 1), occ, c.scale, c.offset);
    const VisibleLight v = visible(s, p, n);
    EXPECT_NEAR(v.factor, ref.factor, 1e-9 * ref.factor) << "scale " << c.scale << " offset " << c.offset;
    EXPECT_EQ(v.visibility_class, ref.visibility_class);
  }
}

}  // namespace
}  // namespace penumbra
