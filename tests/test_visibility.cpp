// The Embree layer against an O(n) brute-force loop in double precision.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include <tbb/global_control.h>

#include "util/random.h"
#include "visibility/estimate.h"
#include "visibility/visibility.h"

namespace penumbra {
namespace {

struct Soup {
  std::vector<Vec3> positions;
  std::vector<std::array<int, 3>> triangles;
  std::vector<int> ids;
};

Soup random_soup(int n, double scale, Vec3 offset, std::uint64_t seed) {
  Rng rng(seed);
  Soup s;
  for (int t = 0; t < n; ++t) {
    const Vec3 c = offset + Vec3{rng.uniform(), rng.uniform(), rng.uniform()} * scale;
    for (int k = 0; k < 3; ++k)
      s.positions.push_back(c + Vec3{rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5} *
                                    (0.2 * scale));
    s.triangles.push_back({3 * t, 3 * t + 1, 3 * t + 2});
    s.ids.push_back(1000 + t);
  }
  return s;
}

/// Möller–Trumbore in double. Returns t in (0, 1) along a->b or -1; `margin`
/// reports how far the crossing is from the triangle's edges and the ends of
/// the segment (in barycentric / parametric units) so ambiguous cases can be skipped.
double brute_hit(const Soup& s, std::size_t tri, const Vec3& a, const Vec3& d, double& margin) {
  const Vec3& p0 = s.positions[std::size_t(s.triangles[tri][0])];
  const Vec3 e1 = s.positions[std::size_t(s.triangles[tri][1])] - p0;
  const Vec3 e2 = s.positions[std::size_t(s.triangles[tri][2])] - p0;
  const Vec3 pv = cross(d, e2);
  const double det = dot(e1, pv);
  margin = 1;
  if (std::abs(det) < 1e-300) return -1;
  const Vec3 tv = a - p0;
  const double u = dot(tv, pv) / det;
  const Vec3 qv = cross(tv, e1);
  const double v = dot(d, qv) / det;
  const double t = dot(e2, qv) / det;
  margin = std::min({std::abs(u), std::abs(v), std::abs(1 - u - v), std::abs(t), std::abs(1 - t)});
  return (u >= 0 && v >= 0 && u + v <= 1 && t > 0 && t < 1) ? t : -1;
}

class VisibilityBruteForce : public ::testing::TestWithParam<double> {};

TEST_P(VisibilityBruteForce, OccludedAndIntersectAgree) {
  const double scale = GetParam();
  const Vec3 offset{scale * 3, -scale * 2, scale};
  const Soup s = random_soup(300, scale, offset, 42);
  const Visibility vis(s.positions, s.triangles, s.ids);
  Rng rng(7);
  int checked = 0;
  std::vector<Segment> batch;
  std::vector<std::uint8_t> truth;
  for (int k = 0; k < 2000; ++k) {
    const Vec3 a = offset + Vec3{rng.uniform(), rng.uniform(), rng.uniform()} * (1.2 * scale);
    const Vec3 b = offset + Vec3{rng.uniform(), rng.uniform(), rng.uniform()} * (1.2 * scale);
    double nearest = 2, min_margin = 1;
    int nearest_tri = -1;
    for (std::size_t t = 0; t < s.triangles.size(); ++t) {
      double m;
      const double h = brute_hit(s, t, a, b - a, m);
      min_margin = std::min(min_margin, m);
      if (h > 0 && h < nearest) { nearest = h; nearest_tri = int(t); }
    }
    // Float BVH vs double truth: skip crossings within 1e-4 of an edge or end.
    if (min_margin < 1e-4) continue;
    ++checked;
    batch.push_back({a, b});
    truth.push_back(nearest_tri >= 0);
    ASSERT_EQ(vis.occluded(a, b), nearest_tri >= 0) << a << " -> " << b;
    Ray r{a, b - a, 0, 1};
    const Hit h = vis.intersect(r);
    ASSERT_EQ(h.hit, nearest_tri >= 0);
    if (h.hit) {
      EXPECT_EQ(h.triangle, nearest_tri);
      EXPECT_EQ(h.id, 1000 + nearest_tri);
      EXPECT_NEAR(h.t, nearest, 1e-4);
    }
  }
  EXPECT_GT(checked, 1500);
  // The same queries traced together as packets, in this thread.
  std::vector<std::uint8_t> together(batch.size(), 7);
  vis.occluded_here(batch, together);
  EXPECT_EQ(together, truth);
}

INSTANTIATE_TEST_SUITE_P(Magnitudes, VisibilityBruteForce, ::testing::Values(1e-3, 1.0, 1e3, 1e5),
                         [](const auto& info) {
                           const int e = int(std::lround(std::log10(info.param)));
                           return "scale_1e" + (e < 0 ? "m" + std::to_string(-e) : std::to_string(e));
                         });

TEST(Visibility, EndsOnSurfacesDoNotCountAsBlockers) {
  // Two facing unit squares; segments between points on them are free.
  const std::vector<Vec3> p{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                            {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  const std::vector<std::array<int, 3>> t{{0, 1, 2}, {0, 2, 3}, {4, 6, 5}, {4, 7, 6}};
  const std::vector<int> ids{0, 0, 1, 1};
  const Visibility vis(p, t, ids);
  Rng rng(3);
  for (int k = 0; k < 1000; ++k) {
    const Vec3 a{rng.uniform(), rng.uniform(), 0}, b{rng.uniform(), rng.uniform(), 1};
    ASSERT_FALSE(vis.occluded(a, b));
  }
  // Points on the shared diagonal of the two triangles: no crack, no self-hit.
  EXPECT_FALSE(vis.occluded({0.5, 0.5, 0}, {0.5, 0.5, 1}));
  // A segment through the bottom square from below is blocked.
  EXPECT_TRUE(vis.occluded({0.5, 0.5, -1}, {0.5, 0.5, 0.5}));
}

TEST(Visibility, BatchedQueriesMatchAtOneAndTwoThreads) {
  const Soup s = random_soup(500, 1.0, {}, 11);
  const Visibility vis(s.positions, s.triangles, s.ids);
  Rng rng(5);
  std::vector<Segment> segs(20000);
  for (auto& g : segs) {
    g.a = {rng.uniform(), rng.uniform(), rng.uniform()};
    g.b = {rng.uniform(), rng.uniform(), rng.uniform()};
  }
  std::vector<std::uint8_t> one(segs.size()), two(segs.size()), serial(segs.size());
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    vis.occluded(segs, one);
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    vis.occluded(segs, two);
  }
  for (std::size_t i = 0; i < segs.size(); ++i) serial[i] = vis.occluded(segs[i].a, segs[i].b);
  EXPECT_EQ(one, two);
  EXPECT_EQ(one, serial);
  EXPECT_GE(vis.rays_cast(), 3 * segs.size());
}

/// Two facing unit squares one apart (z = 0 up, z = 1 down), centred on x = 0.
Vec3 on_square(Rng& r, double z) { return {r.uniform() - 0.5, r.uniform() - 0.5, z}; }

TEST(VisibilityBatch, KernelWeightedFractionsKeepTheirOwnRays) {
  // An opaque half-plane x < 0 at z = 0.5: a ray is blocked where it crosses
  // there, at (xa + xb) / 2 < 0. The kernel is symmetric under x -> -x, so the
  // weighted visibility of the squares is 1/2 exactly; the estimate with 4,096
  // rays is within 4 standard deviations (0.5 / sqrt(4096) each) of it.
  const std::vector<Vec3> wall{{-10, -10, 0.5}, {0, -10, 0.5}, {0, 10, 0.5}, {-10, 10, 0.5}};
  const std::vector<std::array<int, 3>> tris{{0, 1, 2}, {0, 2, 3}};
  const Visibility vis(wall, tris, std::vector<int>{0, 0});
  const Vec3 up{0, 0, 1}, down{0, 0, -1};
  VisibilityBatch batch;
  Rng rng(3);
  const int half = batch.add([](Rng& r) { return on_square(r, 0); }, up, [](Rng& r) { return on_square(r, 1); }, down,
                             4096, rng);
  // Squares both right of the wall see each other fully; squares facing away
  // from each other have no ray to cast (visibility 1 by convention).
  const int open = batch.add([](Rng& r) { return on_square(r, 0) + Vec3{2, 0, 0}; }, up,
                             [](Rng& r) { return on_square(r, 1) + Vec3{2, 0, 0}; }, down, 64, rng);
  const int away = batch.add([](Rng& r) { return on_square(r, 0); }, down, [](Rng& r) { return on_square(r, 1); }, up,
                             64, rng);
  const int hidden = batch.add([](Rng& r) { return on_square(r, 0) - Vec3{3, 0, 0}; }, up,
                               [](Rng& r) { return on_square(r, 1) - Vec3{3, 0, 0}; }, down, 64, rng);
  const std::uint64_t before = vis.rays_cast();
  batch.trace(vis);
  EXPECT_EQ(vis.rays_cast() - before, 4096u + 64u + 64u);
  EXPECT_NEAR(batch.visibility(half), 0.5, 4 * 0.5 / 64);
  EXPECT_EQ(batch.visibility(open), 1.0);
  EXPECT_EQ(batch.visibility(away), 1.0);
  EXPECT_EQ(batch.visibility(hidden), 0.0);
}

}  // namespace
}  // namespace penumbra
