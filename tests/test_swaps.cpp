// Data-dependent swaps (swap_edges_for_light, src/pipeline/flips.cpp; Dyn,
// Levin & Rippa 1990) against the function itself: a ridge sampled on a grid
// whose diagonals cross it is interpolated with less error once the edges
// turn along it, the triangles still cover the square once, counter-clockwise,
// and a constrained edge stays where it is.
#include <gtest/gtest.h>

#include <cmath>

#include "pipeline/pipeline.h"
#include "util/random.h"

namespace penumbra {
namespace {

double ridge(double x, double y) { return std::tanh(8 * (x + y - 1)); }

/// The unit square as an n x n grid, each cell cut along its (1, 1)
/// diagonal: across the ridge's level lines x + y = const.
Mesh grid(int n) {
  Mesh m;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) m.positions.push_back({double(i) / n, double(j) / n, 0});
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i;
      m.triangles.push_back({a, a + 1, a + n + 2});
      m.triangles.push_back({a, a + n + 2, a + n + 1});
    }
  m.vertex_polygon.assign(m.positions.size(), 0);
  m.triangle_polygon.assign(m.triangles.size(), 0);
  return m;
}

/// Mean |interpolated - ridge| at seeded random points, and the total
/// signed area (each triangle's must be positive).
double mean_error(const Mesh& m, double* area) {
  Rng rng(7);
  double err = 0;
  int n = 0;
  *area = 0;
  for (const auto& t : m.triangles) {
    const Vec3 &a = m.positions[std::size_t(t[0])], &b = m.positions[std::size_t(t[1])], &c = m.positions[std::size_t(t[2])];
    const double twice = cross(b - a, c - a).z;
    EXPECT_GT(twice, 0) << "a triangle turned over";
    *area += twice / 2;
    for (int k = 0; k < 20; ++k) {
      double u = rng.uniform(), v = rng.uniform();
      if (u + v > 1) u = 1 - u, v = 1 - v;
      const Vec3 p = a + (b - a) * u + (c - a) * v;
      const double interp = (1 - u - v) * ridge(a.x, a.y) + u * ridge(b.x, b.y) + v * ridge(c.x, c.y);
      err += std::abs(interp - ridge(p.x, p.y)) * twice;
      n += 1;
    }
  }
  return err / n;
}

TEST(Swaps, EdgesTurnAlongTheLightAndTheErrorFalls) {
  Mesh m = grid(12);
  std::vector<double> light;
  for (const Vec3& p : m.positions) light.push_back(ridge(p.x, p.y));
  const std::vector<Frame> frames = {Frame::from_normal({0, 0, 0}, {0, 0, 1})};
  double area_before = 0, area_after = 0;
  const double before = mean_error(m, &area_before);
  // One diagonal across the ridge is a traced boundary: it must stay.
  const std::vector<std::vector<KindedSegment>> constraints = {{{{5.0 / 12, 5.0 / 12, 0}, {6.0 / 12, 6.0 / 12, 0}, 2}}};
  const std::size_t swaps = swap_edges_for_light(m, light, frames, constraints, 1e-9);
  const double after = mean_error(m, &area_after);
  EXPECT_GT(swaps, 50u);
  EXPECT_NEAR(area_after, area_before, 1e-12) << "the triangles no longer cover the square once";
  EXPECT_LT(after, before / 1.5) << "error " << before << " -> " << after;
  const int a = 5 * 13 + 5, b = 6 * 13 + 6;  // the constrained diagonal's vertices
  bool kept = false;
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) kept = kept || (std::min(t[std::size_t(k)], t[std::size_t((k + 1) % 3)]) == a &&
                                                std::max(t[std::size_t(k)], t[std::size_t((k + 1) % 3)]) == b);
  EXPECT_TRUE(kept) << "a constrained edge was swapped";
  std::printf("[ figures  ] ridge on a 12 x 12 grid: %zu swaps, mean error %.3g -> %.3g\n", swaps, before, after);
}

}  // namespace
}  // namespace penumbra
