// Exact point-to-polygon form factors (Lambert's contour formula) and the
// area-to-area factors integrated from them, against closed forms (Howell's
// catalog of configuration factors), closure, reciprocity, brute-force Monte
// Carlo and the singular limits the solver relies on.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <memory>
#include <utility>
#include <vector>

#include "geometry/polygon.h"
#include "geometry/vec.h"
#include "radiosity/area_form_factor.h"
#include "radiosity/form_factor.h"
#include "scene/scene.h"
#include "support/scene_builder.h"
#include "util/random.h"
#include "visibility/visibility.h"

namespace penumbra {
namespace {

using test::random_unit;

using Poly = std::vector<Vec3>;

/// Parallelogram o, o+u, o+u+v, o+v: counter-clockwise seen from u x v.
Poly rect(const Vec3& o, const Vec3& u, const Vec3& v) { return {o, o + u, o + u + v, o + v}; }

Vec3 unit(double x, double y, double z) { return normalize(Vec3{x, y, z}); }

// ---- closed forms ---------------------------------------------------------------

/// Differential area to a parallel a x b rectangle at distance c, the area's
/// normal through one corner (Howell B-3).
double corner_rectangle(double a, double b, double c) {
  const double A = a / c, B = b / c;
  const double sa = std::sqrt(1 + A * A), sb = std::sqrt(1 + B * B);
  return (A / sa * std::atan(B / sa) + B / sb * std::atan(A / sb)) / (2 * kPi);
}

/// Directly opposed parallel a x b rectangles at distance c (Howell C-11).
double parallel_rectangles(double a, double b, double c) {
  const double X = a / c, Y = b / c;
  const double x1 = 1 + X * X, y1 = 1 + Y * Y;
  return 2 / (kPi * X * Y) *
         (0.5 * std::log(x1 * y1 / (x1 + Y * Y)) + X * std::sqrt(y1) * std::atan(X / std::sqrt(y1)) +
          Y * std::sqrt(x1) * std::atan(Y / std::sqrt(x1)) - X * std::atan(X) - Y * std::atan(Y));
}

/// Perpendicular rectangles with a common edge of length l: from the one of
/// width w to the one of height h (Howell C-14).
double perpendicular_rectangles(double w, double h, double l) {
  const double W = w / l, H = h / l, W2 = W * W, H2 = H * H, S = W2 + H2;
  const double log_arg = std::log((1 + W2) * (1 + H2) / (1 + S)) +
                         W2 * std::log(W2 * (1 + S) / ((1 + W2) * S)) +
                         H2 * std::log(H2 * (1 + S) / ((1 + H2) * S));
  return (W * std::atan(1 / W) + H * std::atan(1 / H) - std::sqrt(S) * std::atan(1 / std::sqrt(S)) +
          0.25 * log_arg) /
         (kPi * W);
}

/// Coaxial parallel disks of radii r1 (from) and r2 at distance h (Howell C-41).
double coaxial_disks(double r1, double r2, double h) {
  const double R1 = r1 / h, R2 = r2 / h, S = 1 + (1 + R2 * R2) / (R1 * R1);
  return 0.5 * (S - std::sqrt(S * S - 4 * (r2 / r1) * (r2 / r1)));
}

// ---- brute-force Monte Carlo ------------------------------------------------------

/// Fraction of cosine-distributed rays from (p, n) that hit the polygon (either
/// side): an unbiased estimate of the two-sided form factor.
double monte_carlo(const Vec3& p, const Vec3& n, const Poly& poly, int samples, std::uint64_t seed) {
  const Frame receiver = Frame::from_normal(p, normalize(n));
  const Frame plane = Frame::from_polygon(poly);
  std::vector<Vec2> poly2;
  for (const Vec3& v : poly) poly2.push_back(plane.to_local(v));
  Rng rng(seed);
  int hits = 0;
  for (int i = 0; i < samples; ++i) {
    const double r2 = rng.uniform(), phi = 2 * kPi * rng.uniform(), r = std::sqrt(r2);
    const Vec3 dir =
        receiver.u * (r * std::cos(phi)) + receiver.v * (r * std::sin(phi)) + receiver.n * std::sqrt(1 - r2);
    const double denom = dot(plane.n, dir);
    if (denom == 0) continue;
    const double t = dot(plane.n, plane.origin - p) / denom;
    if (t <= 0) continue;
    if (point_in_polygon(poly2, plane.to_local(p + dir * t))) ++hits;
  }
  return double(hits) / samples;
}

void expect_mc_agrees(const Vec3& p, const Vec3& n, const Poly& poly, std::uint64_t seed) {
  constexpr int kSamples = 1000000;
  const double exact = point_polygon_form_factor(p, n, poly);
  const double mc = monte_carlo(p, n, poly, kSamples, seed);
  // Binomial standard deviation of the hit fraction, at the exact value.
  const double sigma = std::sqrt(std::max(exact * (1 - exact), 1e-12) / kSamples);
  EXPECT_NEAR(mc, exact, 4 * sigma) << "p " << p << " n " << n;
}

// ---- random configurations ----------------------------------------------------------

/// A convex polygon with 3..6 vertices on an ellipse, centred at c with unit
/// normal m (counter-clockwise about m).
Poly random_convex(Rng& rng, const Vec3& c, const Vec3& m) {
  const Frame f = Frame::from_normal(c, m);
  const int k = 3 + int(rng.uniform() * 4);
  const double ra = 0.3 + 1.2 * rng.uniform(), rb = 0.3 + 1.2 * rng.uniform();
  const double start = 2 * kPi * rng.uniform();
  Poly poly;
  for (int i = 0; i < k; ++i) {
    // Evenly spread angles, jittered by less than half a step: still sorted.
    const double a = start + 2 * kPi * (i + 0.4 * (rng.uniform() - 0.5)) / k;
    poly.push_back(f.to_world({ra * std::cos(a), rb * std::sin(a)}));
  }
  return poly;
}

struct Config {
  Vec3 p, n;
  Poly poly;
};

Config random_config(Rng& rng) {
  Config c;
  c.p = {rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5};
  c.n = random_unit(rng);
  // Centre in front of the receiver, 0.5..2.5 away, so most polygons are seen;
  // many straddle the receiver's horizon.
  Vec3 dir = random_unit(rng);
  if (dot(dir, c.n) < 0) dir = -dir;
  c.poly = random_convex(rng, c.p + dir * (0.5 + 2 * rng.uniform()), random_unit(rng));
  return c;
}

// ---- closed forms ---------------------------------------------------------------

TEST(PointFormFactor, CornerOfParallelRectangle) {
  const Vec3 p{0, 0, 0}, n{0, 0, 1};
  const Poly sq = rect({0, 0, 1}, {1, 0, 0}, {0, 1, 0});
  const double f = point_polygon_form_factor(p, n, sq);
  EXPECT_NEAR(f, 0.1385316, 1e-6 * 0.1385316);
  EXPECT_NEAR(f, corner_rectangle(1, 1, 1), 1e-13);
  // Other proportions, and the rectangle's orientation does not matter.
  for (const auto& [a, b, c] : {std::array{2.0, 0.5, 1.0}, {0.1, 3.0, 0.7}, {5.0, 5.0, 0.01}}) {
    Poly r = rect({0, 0, c}, {a, 0, 0}, {0, b, 0});
    EXPECT_NEAR(point_polygon_form_factor(p, n, r), corner_rectangle(a, b, c), 1e-13);
    std::reverse(r.begin(), r.end());
    EXPECT_NEAR(point_polygon_form_factor(p, n, r), corner_rectangle(a, b, c), 1e-13);
  }
}

/// area_form_factor(from, to) with the adaptive rule at each Gauss order:
/// `report(order, r)` prints (and may check) each result, which must be
/// within 1e-6 of `closed`.
template <class Report>
void expect_area_factor_converges(const Poly& from, const Poly& to, double closed, std::initializer_list<int> orders,
                                  Report report) {
  for (int order : orders) {
    AreaQuadrature q;
    q.order = order;
    const AreaFormFactor r = area_form_factor(from, to, q);
    report(order, r);
    EXPECT_NEAR(r.factor, closed, 1e-6 * closed);
  }
}

TEST(AreaFormFactor, ParallelUnitSquares) {
  const Poly from = rect({0, 0, 0}, {1, 0, 0}, {0, 1, 0});
  const Poly to = rect({0, 0, 1}, {0, 1, 0}, {1, 0, 0});  // facing down
  const double closed = parallel_rectangles(1, 1, 1);
  EXPECT_NEAR(closed, 0.1998249, 1e-7);
  expect_area_factor_converges(from, to, closed, {2, 4, 6}, [&](int order, const AreaFormFactor& r) {
    std::printf("  parallel squares, order %d: F = %.12f, error %.2e (estimate %.2e), %d triangles\n", order,
                r.factor, std::abs(r.factor - closed) / closed, r.error, r.triangles);
    EXPECT_NEAR(r.factor, 0.1998249, 1e-6 * 0.1998249);
  });
}

TEST(AreaFormFactor, PerpendicularSquaresSharingAnEdge) {
  // The point factor from the floor tends to 1/2 at the shared edge with a
  // derivative like log(distance): fixed Gauss rules converge slowly and the
  // adaptive refinement grades towards the edge.
  const Poly floor = rect({0, 0, 0}, {1, 0, 0}, {0, 1, 0});
  const Poly wall = rect({0, 0, 0}, {0, 0, 1}, {1, 0, 0});  // y = 0, facing +y
  const double closed = perpendicular_rectangles(1, 1, 1);
  EXPECT_NEAR(closed, 0.2000438, 1e-7);
  expect_area_factor_converges(floor, wall, closed, {3, 4, 6}, [&](int order, const AreaFormFactor& r) {
    std::printf(
        "  perpendicular squares, order %d: F = %.12f, error %.2e (estimate %.2e), "
        "%d triangles, %lld point factors\n",
        order, r.factor, std::abs(r.factor - closed) / closed, r.error, r.triangles, r.evaluations);
  });
  // A fixed rule on the two base triangles, for comparison: far from 1e-6.
  AreaQuadrature fixed;
  fixed.order = 6;
  fixed.max_triangles = 0;
  const double coarse = area_form_factor(floor, wall, fixed).factor;
  std::printf("  perpendicular squares, order 6 without subdivision: error %.2e\n",
              std::abs(coarse - closed) / closed);
  EXPECT_GT(std::abs(coarse - closed), 1e-6 * closed);
}

TEST(AreaFormFactor, CoaxialDisks) {
  // F_{1->2} = 1/A_1 int_0^r1 F(rho) 2 pi rho d rho: by symmetry the point factor
  // on disk 1 depends on the radius only, so a 1D Gauss rule over the radius
  // replaces the area quadrature (F(rho) is analytic on [0, r1]: disk 2 is at
  // distance h, so 24 points are exact to rounding; checked against 32). Disk 2
  // is a regular N-gon with the disk's area (circumradius r sqrt(2 pi / (N
  // sin(2 pi / N)))): its boundary deviates from the circle by harmonics of
  // order N, whose effect decays much faster than the 1/N^2 of an inscribed
  // N-gon. The polygon error is shown by N against 2N.
  const double r1 = 1, r2 = 1, h = 1;
  auto disk_factor = [&](int sides, int points) {
    const double R = r2 * std::sqrt(2 * kPi / (sides * std::sin(2 * kPi / sides)));
    Poly disk;
    for (int i = 0; i < sides; ++i) {
      const double a = 2 * kPi * i / sides;
      disk.push_back({R * std::cos(a), -R * std::sin(a), h});  // clockwise from +z: faces down
    }
    const GaussRule g = gauss_legendre_01(points);
    double f = 0;
    for (std::size_t i = 0; i < g.nodes.size(); ++i) {
      const double rho = r1 * g.nodes[i];
      f += g.weights[i] * 2 * g.nodes[i] * point_polygon_form_factor({rho, 0, 0}, {0, 0, 1}, disk);
    }
    return f;
  };
  const double closed = coaxial_disks(r1, r2, h);
  EXPECT_NEAR(closed, 0.3819660, 1e-7);
  const double f1 = disk_factor(1024, 24), f2 = disk_factor(2048, 24), f2b = disk_factor(2048, 32);
  std::printf("  disks: N=1024 %.12f, N=2048 %.12f, closed %.12f; |N - 2N| %.2e, |2N - closed| %.2e\n", f1,
              f2, closed, std::abs(f1 - f2), std::abs(f2 - closed));
  EXPECT_NEAR(f2, f2b, 1e-13);         // the radial rule has converged
  EXPECT_LT(std::abs(f1 - f2), 1e-7);  // the polygon approximation has converged
  EXPECT_NEAR(f2, closed, 1e-6 * closed);
  EXPECT_NEAR(f2, 0.3819660, 1e-6 * 0.3819660);
}

// ---- closure ----------------------------------------------------------------------

/// The unit cube's faces, facing inwards.
std::vector<Poly> cube_faces() {
  return {rect({0, 0, 0}, {1, 0, 0}, {0, 1, 0}), rect({0, 0, 1}, {0, 1, 0}, {1, 0, 0}),
          rect({0, 0, 0}, {0, 1, 0}, {0, 0, 1}), rect({1, 0, 0}, {0, 0, 1}, {0, 1, 0}),
          rect({0, 0, 0}, {0, 0, 1}, {1, 0, 0}), rect({0, 1, 0}, {1, 0, 0}, {0, 0, 1})};
}

TEST(PointFormFactor, CubeClosure) {
  // From any point of a face of a closed cube, seen with that face's normal,
  // the other five faces cover the hemisphere. Points: interior, near an edge
  // (1e-9), near a corner, on an edge, at a corner; every face as receiver,
  // faces facing inwards and (reversed) outwards, which the two-sided factor
  // must not notice.
  const std::vector<Poly> inward = cube_faces();
  const double params[] = {0, 1e-9, 0.3, 0.5, 1 - 1e-9, 1};
  for (bool reversed : {false, true}) {
    std::vector<Poly> faces = inward;
    if (reversed)
      for (Poly& f : faces) std::reverse(f.begin(), f.end());
    for (std::size_t r = 0; r < faces.size(); ++r) {
      const Poly& rf = inward[r];
      const Vec3 n = normalize(newell_normal(rf));
      for (double s : params)
        for (double t : params) {
          const Vec3 p = rf[0] + (rf[1] - rf[0]) * s + (rf[3] - rf[0]) * t;
          double sum = 0;
          for (std::size_t k = 0; k < faces.size(); ++k) {
            if (k == r) continue;
            const double f = point_polygon_form_factor(p, n, faces[k]);
            ASSERT_TRUE(std::isfinite(f));
            sum += f;
          }
          EXPECT_NEAR(sum, 1.0, 1e-12)
              << "face " << r << " s " << s << " t " << t << (reversed ? " outward" : " inward");
        }
    }
  }
}

// ---- singular limits ----------------------------------------------------------------

// The light of the brief: the square x, z in [0, 1] of the plane y = 0, facing +y.
const Poly kLight = rect({0, 0, 0}, {0, 0, 1}, {1, 0, 0});
const Vec3 kLightNormal{0, 1, 0};

TEST(PointFormFactor, WallSharingTheLightsEdge) {
  ASSERT_NEAR(dot(normalize(newell_normal(kLight)), kLightNormal), 1.0, 1e-15);
  // The wall x = 0 (normal +x) meets the light along its edge x = 0. At the
  // edge's midpoint the light covers half the wall's hemisphere, split by a
  // plane through the normal: 1/2.
  const Vec3 p{0, 0, 0.5}, n{1, 0, 0};
  EXPECT_NEAR(point_polygon_form_factor(p, n, kLight), 0.5, 1e-12);
  EXPECT_NEAR(point_front_form_factor(p, n, kLight, kLightNormal), 0.5, 1e-12);
  // Either orientation of the light (front factor with the flipped normal too:
  // p is on the plane, so not behind it).
  Poly flipped(kLight.rbegin(), kLight.rend());
  EXPECT_NEAR(point_polygon_form_factor(p, n, flipped), 0.5, 1e-12);
  EXPECT_NEAR(point_front_form_factor(p, n, flipped, -kLightNormal), 0.5, 1e-12);
  // Continuous from off the edge on either side of the light, and along it.
  for (double y : {1e-12, -1e-12, 1e-9, -1e-9})
    EXPECT_NEAR(point_polygon_form_factor({0, y, 0.5}, n, kLight), 0.5, 1e-8) << y;
  for (double z : {0.01, 0.25, 0.75, 0.99})
    EXPECT_NEAR(point_polygon_form_factor({0, 0, z}, n, kLight), 0.5, 1e-12) << z;
  // Just in front of the light (or behind it: two-sided) approaches 1/2 too.
  EXPECT_NEAR(point_polygon_form_factor({0, 1e-10, 0.5}, n, kLight), 0.5, 1e-8);
  // A wall leaning over the light (normal tilted towards its front): the light
  // fills the wedge between the wall and the light's plane, beyond the horizon
  // plane. With the wall's tangent at 45 degrees to the light the wedge is
  // the 45 degrees next to the horizon: (1 - cos 45°) / 2.
  const Vec3 lean = unit(1, 1, 0);
  EXPECT_NEAR(point_polygon_form_factor(p, lean, kLight), (1 - std::sqrt(0.5)) / 2, 1e-12);
  EXPECT_NEAR(point_polygon_form_factor(p + unit(-1, 1, 0) * 1e-9, lean, kLight), (1 - std::sqrt(0.5)) / 2,
              1e-7);
}

TEST(PointFormFactor, AtTheLightsVertex) {
  // The wall x = 0 at the light's corner (0, 0, 0). The value is the limit
  // from the diagonal into the wall's corner (approach_direction): the light
  // covers 135 of the 360 degrees around the wall's normal, 3/8. Any approach
  // from inside the wall's quadrant gives a value between 1/4 and 1/2 (the
  // corner is a discontinuity); the diagonal is the one that makes a box's
  // corner sum to 1 (CubeClosure).
  const Vec3 n{1, 0, 0};
  const double f = point_polygon_form_factor({0, 0, 0}, n, kLight);
  EXPECT_TRUE(std::isfinite(f));
  EXPECT_NEAR(f, 0.375, 1e-12);
  EXPECT_NEAR(point_polygon_form_factor(unit(0, 1, 1) * 1e-9, n, kLight), 0.375, 1e-8);
  EXPECT_NEAR(point_front_form_factor({0, 0, 0}, n, kLight, kLightNormal), 0.375, 1e-12);
  // The other corner on the wall, (0, 0, 1): by symmetry the same.
  EXPECT_NEAR(point_polygon_form_factor({0, 0, 1}, n, kLight), 0.375, 1e-12);
  // A receiver facing the light's front at a vertex (normal +y, p on the light's
  // plane): the light lies in the receiver's plane, factor 0.
  EXPECT_EQ(point_polygon_form_factor({0, 0, 0}, kLightNormal, kLight), 0.0);
  // A receiver whose normal lies along an edge through the vertex.
  const double g = point_polygon_form_factor({0, 0, 0}, {0, 0, 1}, kLight);
  EXPECT_NEAR(g, 0.375, 1e-12);  // the mirror image of the first case
}

TEST(PointFormFactor, InTheLightsPlane) {
  // Outside the light, on its plane: seen edge-on, 0 for any receiver normal.
  for (const Vec3& n : {unit(1, 0.3, 0), unit(-1, 0.2, 0.1), unit(0, 0, 1), unit(0.3, -1, 0.2)}) {
    EXPECT_NEAR(point_polygon_form_factor({-1, 0, 0.5}, n, kLight), 0.0, 1e-15) << n;
    EXPECT_NEAR(point_polygon_form_factor({2, 0, 0.5}, n, kLight), 0.0, 1e-15) << n;
    EXPECT_NEAR(point_polygon_form_factor({0.5, 0, 3}, n, kLight), 0.0, 1e-15) << n;
  }
  // Inside it, receiver tilted by t from the light's normal: the clip cuts the
  // light through p and the value is the limit from the front side, where the
  // light fills the half-space behind it: (1 - cos t) / 2.
  for (double t : {0.0, 0.3, 1.0, kPi / 2, 2.0}) {
    const Vec3 n{std::sin(t), std::cos(t), 0};
    const double expect = (1 - std::cos(t)) / 2;
    EXPECT_NEAR(point_polygon_form_factor({0.5, 0, 0.5}, n, kLight), expect, 1e-12) << t;
    EXPECT_NEAR(point_polygon_form_factor({0.5, 1e-7, 0.5}, n, kLight), expect, 1e-6) << t;
  }
}

TEST(PointFormFactor, BehindTheLight) {
  const Vec3 p{0.5, -1, 0.5}, n{0, 1, 0};  // facing the light's back
  const double two_sided = point_polygon_form_factor(p, n, kLight);
  EXPECT_GT(two_sided, 0.1);
  EXPECT_NEAR(two_sided, point_polygon_form_factor({0.5, 1, 0.5}, {0, -1, 0}, kLight), 1e-15);
  EXPECT_EQ(point_front_form_factor(p, n, kLight, kLightNormal), 0.0);
  // Just behind the plane, beyond rounding: behind.
  EXPECT_EQ(point_front_form_factor({0.5, -1e-9, 0.5}, n, kLight, kLightNormal), 0.0);
  // In front: the same as the two-sided factor.
  EXPECT_EQ(point_front_form_factor({0.5, 1, 0.5}, {0, -1, 0}, kLight, kLightNormal),
            point_polygon_form_factor({0.5, 1, 0.5}, {0, -1, 0}, kLight));
}

TEST(PointFormFactor, StraddlingTheHorizon) {
  // A square in x = 1 crossing the receiver's plane z = 0: only the clipped
  // part counts. Unclipped, the formula would count the part behind negatively.
  const Poly sq = rect({1, -1, -1}, {0, 2, 0}, {0, 0, 2});
  expect_mc_agrees({0, 0, 0}, {0, 0, 1}, sq, 1);
  expect_mc_agrees({0, 0, 0}, unit(0.3, 0, 1), sq, 2);
  expect_mc_agrees({0, 0, 0}, unit(-0.5, 0.4, 1), sq, 3);
  expect_mc_agrees({0.2, 0.1, 0.3}, unit(0.7, 0.2, -0.3), sq, 4);
  // Half the square (z >= 0) gives the same value as the straddling one.
  const Poly half = rect({1, -1, 0}, {0, 2, 0}, {0, 0, 1});
  EXPECT_NEAR(point_polygon_form_factor({0, 0, 0}, {0, 0, 1}, sq),
              point_polygon_form_factor({0, 0, 0}, {0, 0, 1}, half), 1e-15);
}

TEST(PointFormFactor, RandomConfigurationsAgreeWithMonteCarlo) {
  Rng rng(2024);
  for (int i = 0; i < 6; ++i) {
    const Config c = random_config(rng);
    expect_mc_agrees(c.p, c.n, c.poly, 100 + std::uint64_t(i));
  }
}

TEST(PointFormFactor, SingularLimitsAreOneSidedLimits) {
  // On the polygon's plane the value must be the limit along the documented
  // direction: tangent to the receiver, to the polygon's front side (plus the
  // in-plane edge at a vertex). Checked against the regular formula at a point
  // 1e-9 along it, for random polygons and points on edges, at vertices and
  // inside (where the clip puts an edge through p).
  Rng rng(77);
  int checked = 0;
  for (int i = 0; i < 300; ++i) {
    const Vec3 m = random_unit(rng);
    const Poly poly = random_convex(rng, {0, 0, 0}, m);
    const std::size_t k = poly.size(), e = std::size_t(rng.uniform() * double(k)) % k;
    Vec3 p;
    switch (i % 3) {
      case 0:
        p = lerp(poly[e], poly[(e + 1) % k], 0.2 + 0.6 * rng.uniform());
        break;
      case 1:
        p = poly[e];
        break;
      default:
        p = lerp(poly[e], polygon_centroid(poly), 0.3 + 0.6 * rng.uniform());
        break;
    }
    const Vec3 n = random_unit(rng);
    const Vec3 mt = m - n * dot(m, n);
    if (length(mt) < 0.05) continue;  // nearly coplanar: the limit is steep in d
    // When p is a vertex of the clipped polygon (p at a vertex, or on an edge
    // that crosses the receiver's plane at p) and an edge from it runs in the
    // receiver's plane (typically the clip's own edge), that edge's direction
    // is added to d.
    Vec3 d = normalize(mt);
    const Poly front = clip_polygon(poly, Plane::through(p, n), 1e-13);
    for (std::size_t j = 0; j < front.size(); ++j) {
      if (distance(front[j], p) > 1e-13) continue;
      for (const Vec3& w : {front[(j + 1) % front.size()], front[(j + front.size() - 1) % front.size()]})
        if (distance(w, p) > 1e-13 && std::abs(dot(w - p, n)) <= 1e-13) {
          d = normalize(d + normalize(w - p));
          break;
        }
      break;
    }
    const double f0 = point_polygon_form_factor(p, n, poly);
    const double f1 = point_polygon_form_factor(p + d * 1e-9, n, poly);
    ASSERT_TRUE(std::isfinite(f0));
    EXPECT_NEAR(f0, f1, 1e-6) << "case " << i % 3 << " p " << p << " n " << n;
    ++checked;
  }
  EXPECT_GT(checked, 200);
}

TEST(PointFormFactor, NeverNaN) {
  // Degenerate and near-degenerate input of every kind: finite, in [0, 1].
  Rng rng(5);
  auto check = [](const Vec3& p, const Vec3& n, const Poly& poly) {
    const double f = point_polygon_form_factor(p, n, poly);
    ASSERT_TRUE(std::isfinite(f)) << p << " " << n;
    ASSERT_GE(f, 0.0);
    ASSERT_LE(f, 1.0);
    const double g = point_front_form_factor(p, n, poly, normalize(newell_normal(poly)));
    ASSERT_TRUE(std::isfinite(g));
    ASSERT_LE(g, f + 1e-15);  // same value or 0 (m normalised twice: an ulp apart)
  };
  for (int i = 0; i < 2000; ++i) {
    const Vec3 m = random_unit(rng);
    const Poly poly = random_convex(rng, {0, 0, 0}, m);
    const std::size_t k = poly.size(), e = std::size_t(rng.uniform() * double(k)) % k;
    const Vec3 a = poly[e], b = poly[(e + 1) % k];
    const Vec3 edge = normalize(b - a);
    const Vec3 candidates_p[] = {a,
                                 lerp(a, b, 0.5),
                                 lerp(a, b, 1e-13),
                                 a + (b - a) * 2.0,
                                 polygon_centroid(poly),
                                 a + m * 1e-15,
                                 lerp(a, b, 0.5) - m * 1e-300};
    const Vec3 candidates_n[] = {m,
                                 -m,
                                 edge,
                                 -edge,
                                 normalize(cross(m, edge)),
                                 random_unit(rng),
                                 normalize(m + edge * 1e-15),
                                 Vec3{0, 0, 0}};
    for (const Vec3& p : candidates_p)
      for (const Vec3& n : candidates_n) check(p, n, poly);
  }
  // Polygons with repeated vertices, zero area, too few vertices, non-finite input.
  check({0, 0, 0}, {0, 0, 1}, {{0, 0, 1}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {1, 1, 1}});
  check({0, 0, 0}, {0, 0, 1}, {{0, 0, 1}, {1, 0, 1}, {2, 0, 1}});
  EXPECT_EQ(point_polygon_form_factor({0, 0, 0}, {0, 0, 1}, Poly{{0, 0, 1}, {1, 0, 1}}), 0.0);
  EXPECT_EQ(point_polygon_form_factor({0, 0, NAN}, {0, 0, 1}, kLight), 0.0);
  EXPECT_EQ(point_polygon_form_factor({0, 2, 0}, {0, -1, 0}, Poly{{0, 0, 0}, {INFINITY, 0, 0}, {0, 0, 1}}),
            0.0);
}

// ---- invariances ---------------------------------------------------------------------

TEST(PointFormFactor, ScaleAndTranslationInvariance) {
  // The factor is dimensionless: scaling a configuration by s and moving it by
  // 1e5 s changes it only by rounding (the translation costs 1e5 ulps of the
  // geometry, ~2e-11), at every scale from 1e-6 to 1e6, for generic points and
  // for the on-edge limit.
  Rng rng(99);
  std::vector<Config> configs;
  for (int i = 0; i < 8; ++i) configs.push_back(random_config(rng));
  configs.push_back({{0, 0, 0.5}, {1, 0, 0}, kLight});  // on the light's edge
  configs.push_back({{0, 0, 0}, {0, 0, 1}, rect({1, -1, -1}, {0, 2, 0}, {0, 0, 2})});
  const Vec3 shift{0.31, -0.72, 0.55};
  for (const Config& c : configs) {
    const double f = point_polygon_form_factor(c.p, c.n, c.poly);
    ASSERT_GT(f, 0.0);
    for (double s : {1e-6, 1e-3, 1.0, 1e3, 1e6}) {
      const Vec3 t = shift * (1e5 * s);
      Poly q;
      for (const Vec3& v : c.poly) q.push_back(v * s + t);
      const double g = point_polygon_form_factor(c.p * s + t, c.n, q);
      EXPECT_NEAR(g, f, 1e-9 * f) << "scale " << s << " p " << c.p;
    }
  }
}

TEST(AreaFormFactor, Reciprocity) {
  // A1 F12 = A2 F21 for two quads each wholly in front of the other (then the
  // one-sided kernels agree). Generic tilted quads, and two rectangles of
  // different sizes sharing an edge at 90 degrees (singular integrand).
  const Poly q1 = {{0, 0, 0}, {1.2, 0.1, 0}, {1.0, 0.9, 0}, {-0.1, 0.8, 0}};
  const Frame f2 = Frame::from_normal({0.6, 0.4, 1.1}, unit(-0.3, 0.2, -1));
  const Poly q2 = {f2.to_world({-0.5, -0.4}), f2.to_world({0.6, -0.3}), f2.to_world({0.4, 0.5}),
                   f2.to_world({-0.45, 0.35})};
  for (const Vec3& v : q2) ASSERT_GT(v.z, 0);
  for (const Vec3& v : q1) ASSERT_GT(dot(v - f2.origin, f2.n), 0);
  const Poly floor = rect({0, 0, 0}, {2, 0, 0}, {0, 1, 0});
  const Poly wall = rect({0, 0, 0}, {0, 0, 0.7}, {2, 0, 0});
  for (const auto& [a, b] : {std::pair{q1, q2}, std::pair{floor, wall}}) {
    const double fab = polygon_to_polygon_form_factor(a, b, 4);
    const double fba = polygon_to_polygon_form_factor(b, a, 4);
    const double lhs = polygon_area(a) * fab, rhs = polygon_area(b) * fba;
    std::printf("  reciprocity: A1 F12 = %.12f, A2 F21 = %.12f, relative %.2e\n", lhs, rhs,
                std::abs(lhs - rhs) / lhs);
    EXPECT_NEAR(lhs, rhs, 1e-6 * lhs);
  }
  // The sharing pair also against its closed form.
  EXPECT_NEAR(polygon_to_polygon_form_factor(floor, wall, 4), perpendicular_rectangles(1, 0.7, 2),
              1e-6 * perpendicular_rectangles(1, 0.7, 2));
}

TEST(GaussLegendre, IntegratesPolynomialsExactly) {
  for (int n : {1, 2, 5, 12, 40}) {
    const GaussRule g = gauss_legendre_01(n);
    ASSERT_EQ(g.nodes.size(), std::size_t(n));
    for (int deg = 0; deg <= 2 * n - 1; ++deg) {
      double s = 0;
      for (int i = 0; i < n; ++i) s += g.weights[std::size_t(i)] * std::pow(g.nodes[std::size_t(i)], deg);
      EXPECT_NEAR(s, 1.0 / (deg + 1), 1e-14) << n << " " << deg;
    }
  }
}

// ---- visibility-weighted factor to a light ------------------------------------------

/// A light and optional occluders in one BVH, as the solver builds it.
struct LightScene {
  ScenePolygon light;
  std::unique_ptr<Visibility> vis;

  explicit LightScene(const Poly& light_vertices, const std::vector<Poly>& occluders = {}) {
    light.vertices = light_vertices;
    light.update_geometry();
    std::vector<Vec3> positions;
    std::vector<std::array<int, 3>> triangles;
    std::vector<int> ids;
    int id = 0;
    for (const Poly* poly : all(occluders)) {
      const int base = int(positions.size());
      positions.insert(positions.end(), poly->begin(), poly->end());
      for (const auto& t : triangulate_polygon(*poly)) {
        triangles.push_back({base + t[0], base + t[1], base + t[2]});
        ids.push_back(id);
      }
      ++id;
    }
    vis = std::make_unique<Visibility>(positions, triangles, ids);
  }

 private:
  std::vector<const Poly*> all(const std::vector<Poly>& occluders) const {
    std::vector<const Poly*> out{&light.vertices};
    for (const Poly& o : occluders) out.push_back(&o);
    return out;
  }
};

// A 1 x 1 light at y = 2 facing down onto a receiver at the origin facing up.
const Poly kCeilingLight = rect({-0.5, 2, -0.5}, {1, 0, 0}, {0, 0, 1});
const Vec3 kFloorPoint{0, 0, 0}, kUp{0, 1, 0};

TEST(PointLightFactor, UnoccludedEqualsTheExactFactor) {
  const LightScene s(kCeilingLight);
  ASSERT_NEAR(dot(s.light.normal, Vec3{0, -1, 0}), 1.0, 1e-15);
  const double exact = point_front_form_factor(kFloorPoint, kUp, s.light.vertices, s.light.normal);
  ASSERT_GT(exact, 0.0);
  for (int samples : {1, 7, 64, 1000})
    EXPECT_EQ(point_light_factor(kFloorPoint, kUp, s.light, *s.vis, samples, 42), exact) << samples;
  EXPECT_EQ(point_light_factor(kFloorPoint, kUp, s.light, *s.vis, 0, 42), exact);
  // Behind the light: 0 without casting a ray.
  const std::uint64_t rays = s.vis->rays_cast();
  EXPECT_EQ(point_light_factor({0, 3, 0}, kUp, s.light, *s.vis, 64, 1), 0.0);
  EXPECT_EQ(s.vis->rays_cast(), rays);
  // A wall meeting the light's edge (every sample on the light's plane has
  // zero kernel): still the exact one-sided limit, not 0.
  const Poly wall_light = rect({0, 0, 0}, {0, 0, 1}, {1, 0, 0});
  const LightScene w(wall_light);
  EXPECT_NEAR(point_light_factor({0, 0, 0.5}, {1, 0, 0}, w.light, *w.vis, 64, 3), 0.5, 1e-12);
}

TEST(PointLightFactor, FullyOccluded) {
  const LightScene s(kCeilingLight, {rect({-5, 1, -5}, {0, 0, 10}, {10, 0, 0})});
  for (int samples : {1, 16, 256})
    EXPECT_EQ(point_light_factor(kFloorPoint, kUp, s.light, *s.vis, samples, 9), 0.0) << samples;
}

TEST(PointLightFactor, HalfOccluded) {
  // An occluder plane covering x < 0 halfway up: by the mirror symmetry
  // x -> -x of the light and the kernel, exactly half of the kernel-weighted
  // light is visible, so the answer is F_exact / 2. Error of the estimate:
  // only the strata the shadow line x = 0 cuts are random (each is seen or
  // not depending on its jitter; a stratum inside or outside the shadow is
  // exactly counted). On a triangle's nx x ny grid, mapped by the square-to-
  // triangle map, a line cuts at most about 2 (nx + ny) of nx * ny strata, each
  // carrying ~1/S of the weight, so with S samples the error has standard
  // deviation about (1/2) sqrt(4 sqrt(S/2)) / S: 0.0046 of the exact factor for
  // S = 1024 (plus O(1/S) from the kernel varying over the jittered strata).
  // The bound 0.025 is > 5 of those deviations; the mean over 32 seeds must be
  // within 0.025 / sqrt(32) ~ 0.0045.
  const LightScene s(kCeilingLight, {rect({-5, 1, -5}, {0, 0, 10}, {5, 0, 0})});
  const double exact = point_front_form_factor(kFloorPoint, kUp, s.light.vertices, s.light.normal);
  constexpr int kSamples = 1024, kSeeds = 32;
  double mean = 0, worst = 0;
  for (int seed = 0; seed < kSeeds; ++seed) {
    const double f =
        point_light_factor(kFloorPoint, kUp, s.light, *s.vis, kSamples, hash_ids(std::uint64_t(seed)));
    const double fraction = f / exact;
    EXPECT_NEAR(fraction, 0.5, 0.025) << seed;
    worst = std::max(worst, std::abs(fraction - 0.5));
    mean += fraction / kSeeds;
  }
  std::printf("  half occluder: mean visible fraction %.5f, worst %.5f off 1/2 (%d samples)\n", mean, worst,
              kSamples);
  EXPECT_NEAR(mean, 0.5, 0.025 / std::sqrt(double(kSeeds)));
  // Deterministic in the seed.
  EXPECT_EQ(point_light_factor(kFloorPoint, kUp, s.light, *s.vis, kSamples, 5),
            point_light_factor(kFloorPoint, kUp, s.light, *s.vis, kSamples, 5));
}

// ---- quadrature factor of a far triangle ---------------------------------------------

/// A receiver at the origin with normal n and a random triangle of size R = 1
/// (every corner within 1 of its centroid) at distance k in a random
/// direction, with its normal m, wholly in front of the receiver and facing
/// it; false for a draw that is not (or is a needle with no area to speak of).
struct FarDraw {
  Vec3 n, m;
  std::array<Vec3, 3> tri;
};
bool draw_far_triangle(Rng& rng, double k, FarDraw& out) {
  out.n = random_unit(rng);
  Vec3 dir = random_unit(rng);
  if (dot(dir, out.n) < 0) dir = -dir;
  const Vec3 c = dir * k;
  for (Vec3& v : out.tri) v = c + random_unit(rng) * std::sqrt(rng.uniform());
  out.m = cross(out.tri[1] - out.tri[0], out.tri[2] - out.tri[0]);
  if (length(out.m) < 0.05) return false;
  out.m = normalize(out.m);
  if (dot(out.m, c) > 0) {
    std::swap(out.tri[1], out.tri[2]);
    out.m = -out.m;
  }
  for (const Vec3& v : out.tri)
    if (!(dot(out.n, v) > 0 && dot(out.m, v) < 0)) return false;
  return true;
}

/// The worst relative error of far_triangle_form_factor against the exact
/// factor over draw_far_triangle's triangles at distance k R.
double worst_far_error(double k, std::uint64_t seed) {
  Rng rng(seed);
  double worst = 0;
  FarDraw d;
  for (int trial = 0; trial < 4000; ++trial) {
    if (!draw_far_triangle(rng, k, d)) continue;
    const double exact = point_front_form_factor({0, 0, 0}, d.n, d.tri, d.m);
    const double quad = far_triangle_form_factor({0, 0, 0}, d.n, d.tri, d.m);
    worst = std::max(worst, std::abs(quad - exact) / exact);
  }
  return worst;
}

TEST(FarTriangleFormFactor, ErrorFallsWithDistanceAsTheRuleSays) {
  // Degree 5: the error falls as (R/d)^6, 64 times per doubling in the limit.
  const double at2 = worst_far_error(2, 12), at4 = worst_far_error(4, 12), at8 = worst_far_error(8, 12);
  std::printf("far factor, worst relative error at 2, 4, 8 R: %.2e, %.2e, %.2e\n", at2, at4, at8);
  EXPECT_LT(at4, 1.5e-4);
  // Hierarchical radiosity's elements take the rule beyond 8 radii
  // (kRadonRadii), where a closed room must still close to about 1e-6.
  EXPECT_LT(at8, 2e-6);
  EXPECT_GT(at4 / at8, 16.0);
  EXPECT_GT(at2 / at4, 8.0);
}

// ---- the factor's first moment over a triangle ------------------------------------

/// The moment by brute force: the kernel at the centroids of the 4^6 midpoint
/// triangles of `tri` (a rule independent of Radon's, of error O(h^2)).
Vec3 brute_moment(const Vec3& n, const std::array<Vec3, 3>& tri, const Vec3& m) {
  std::vector<std::array<Vec3, 3>> parts{tri};
  for (int level = 0; level < 6; ++level) {
    std::vector<std::array<Vec3, 3>> next;
    for (const auto& t : parts) {
      const Vec3 a = (t[0] + t[1]) * 0.5, b = (t[1] + t[2]) * 0.5, d = (t[2] + t[0]) * 0.5;
      next.insert(next.end(), {{t[0], a, d}, {a, t[1], b}, {d, b, t[2]}, {a, b, d}});
    }
    parts = std::move(next);
  }
  const Vec3 c = (tri[0] + tri[1] + tri[2]) / 3.0;
  Vec3 sum;
  for (const auto& t : parts) {
    const Vec3 y = (t[0] + t[1] + t[2]) / 3.0;
    const double r2 = dot(y, y);
    const double k = std::max(0.0, dot(n, y)) * std::max(0.0, -dot(m, y)) / (r2 * r2);
    sum += (y - c) * (k * 0.5 * length(cross(t[1] - t[0], t[2] - t[0])) / kPi);
  }
  return sum;
}

/// The worst error of triangle_factor_moment against brute_moment, relative
/// to F R (the moment's scale), over draw_far_triangle's triangles at k R.
double worst_moment_error(double k, std::uint64_t seed) {
  Rng rng(seed);
  double worst = 0;
  FarDraw d;
  for (int trial = 0, used = 0; trial < 2000 && used < 150; ++trial) {
    if (!draw_far_triangle(rng, k, d)) continue;
    ++used;
    const FactorMoment fm = triangle_factor_moment({0, 0, 0}, d.n, d.tri, d.m);
    EXPECT_EQ(fm.factor, far_triangle_form_factor({0, 0, 0}, d.n, d.tri, d.m)) << "the same rule";
    const double exact = point_front_form_factor({0, 0, 0}, d.n, d.tri, d.m);
    worst = std::max(worst, length(fm.moment - brute_moment(d.n, d.tri, d.m)) / exact);
  }
  return worst;
}

TEST(TriangleFactorMoment, MatchesBruteForceWhereTheSolverUsesIt) {
  // The solver takes moments from 2 to 8 radii. The brute force's own
  // error is near 1e-4 of F R (midpoints 1/64 of the triangle apart), which
  // bounds what this can show beyond 4 radii; at 2 the rule's own error
  // shows (a correction term's: 1e-3 of it is nothing to the image).
  const double at2 = worst_moment_error(2, 21), at4 = worst_moment_error(4, 22), at8 = worst_moment_error(8, 23);
  std::printf("[ figures  ] moment, worst error / (F R) at 2, 4, 8 R: %.2e, %.2e, %.2e\n", at2, at4, at8);
  EXPECT_LT(at2, 2e-3);
  EXPECT_LT(at4, 2e-4);
  EXPECT_LT(at8, 1e-4);
}

}  // namespace
}  // namespace penumbra
