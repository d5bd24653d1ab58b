// MeshLocator against brute force: the triangle it names holds the point
// (its barycentric coordinates rebuild it), also where a mesh graded toward
// a line crowds its grid's cells, and points off the mesh are refused
// beyond the tolerance and get a near triangle without one.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "geometry/mesh.h"
#include "geometry/mesh_locator.h"
#include "support/meshes.h"
#include "util/random.h"

namespace penumbra {
namespace {

/// A jittered n x n grid of the unit square at height z = 0, two triangles a cell.
Mesh jittered_grid(int n, std::uint64_t seed) {
  Mesh m;
  Rng rng(seed);
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const bool inner = i > 0 && i < n && j > 0 && j < n;
      const double jx = inner ? (rng.uniform() - 0.5) * 0.4 : 0, jy = inner ? (rng.uniform() - 0.5) * 0.4 : 0;
      m.positions.push_back({(i + jx) / n, (j + jy) / n, 0});
      m.vertex_polygon.push_back(0);
    }
  auto id = [&](int i, int j) { return j * (n + 1) + i; };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      m.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
      m.triangle_polygon.push_back(0);
      m.triangle_polygon.push_back(0);
    }
  return m;
}

TEST(MeshLocator, LocatedTriangleHoldsThePoint) {
  const Mesh m = jittered_grid(12, 3);
  std::vector<int> all(m.triangle_count());
  for (std::size_t t = 0; t < all.size(); ++t) all[t] = int(t);
  const Frame frame = Frame::from_normal({0, 0, 0}, {0, 0, 1});
  const MeshLocator locator(m, frame, all);
  Rng rng(11);
  for (int k = 0; k < 2000; ++k) {
    const Vec3 p{rng.uniform(), rng.uniform(), 0};
    const MeshLocator::Hit h = locator.locate(p, 1e-12);
    ASSERT_GE(h.triangle, 0) << p;
    Vec3 rebuilt;
    for (int c = 0; c < 3; ++c) {
      EXPECT_GE(h.l[c], -1e-9) << p;
      rebuilt = rebuilt + m.positions[std::size_t(m.triangles[std::size_t(h.triangle)][std::size_t(c)])] * h.l[c];
    }
    EXPECT_LT(distance(rebuilt, p), 1e-12) << p;
    EXPECT_LE(h.outside, 1e-12);
  }
}

TEST(MeshLocator, CrowdedCellsOfAGradedMeshStillFindTheTriangle) {
  // Rows at 2^-j down to 1e-6 beside y = 0: the top grid's cells along the
  // line hold hundreds of triangles, so they get finer grids of their own.
  // Points at every scale beside the line must land in a triangle holding
  // them, as a scan of all the triangles finds, with no tolerance given (as
  // the solver asks: the nearest triangle of the finest cell, no fallback
  // to a wider search).
  const Mesh m = test::graded_square();
  std::vector<int> all(m.triangle_count());
  for (std::size_t t = 0; t < all.size(); ++t) all[t] = int(t);
  const MeshLocator locator(m, Frame::from_normal({0, 0, 0}, {0, 0, 1}), all);
  auto holds = [&](int t, const Vec3& p) {
    const auto& f = m.triangles[std::size_t(t)];
    const Vec3 &a = m.positions[std::size_t(f[0])], &b = m.positions[std::size_t(f[1])], &c = m.positions[std::size_t(f[2])];
    const double s = 1e-12;
    return cross(Vec2{b.x - a.x, b.y - a.y}, Vec2{p.x - a.x, p.y - a.y}) >= -s &&
           cross(Vec2{c.x - b.x, c.y - b.y}, Vec2{p.x - b.x, p.y - b.y}) >= -s &&
           cross(Vec2{a.x - c.x, a.y - c.y}, Vec2{p.x - c.x, p.y - c.y}) >= -s;
  };
  Rng rng(13);
  for (int k = 0; k < 4000; ++k) {
    const Vec3 p{rng.uniform(), std::ldexp(rng.uniform(), -int(rng.uniform() * 21)), 0};
    const MeshLocator::Hit h = locator.locate(p, HUGE_VAL);
    ASSERT_GE(h.triangle, 0) << p;
    EXPECT_TRUE(holds(h.triangle, p)) << p << " in triangle " << h.triangle;
    int scanned = -1;
    for (std::size_t t = 0; t < m.triangle_count() && scanned < 0; ++t)
      if (holds(int(t), p)) scanned = int(t);
    EXPECT_GE(scanned, 0) << p;
  }
}

TEST(MeshLocator, PointsOffTheMeshAreRefusedOrGetTheNearest) {
  const Mesh m = jittered_grid(4, 5);
  std::vector<int> all(m.triangle_count());
  for (std::size_t t = 0; t < all.size(); ++t) all[t] = int(t);
  const MeshLocator locator(m, Frame::from_normal({0, 0, 0}, {0, 0, 1}), all);
  EXPECT_LT(locator.locate({1.5, 0.5, 0}, 0.1).triangle, 0) << "0.5 outside, tolerance 0.1";
  const MeshLocator::Hit near = locator.locate({1.05, 0.5, 0}, HUGE_VAL);
  ASSERT_GE(near.triangle, 0);
  // `outside` is the largest distance beyond a triangle's edge lines: above
  // 0 off the mesh, at most the Euclidean distance 0.05 to the mesh.
  EXPECT_GT(near.outside, 0.0);
  EXPECT_LE(near.outside, 0.05 + 1e-12);
}

}  // namespace
}  // namespace penumbra
