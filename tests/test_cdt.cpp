// The per-polygon constrained triangulation: constraints become edges, keep
// their kinds through refinement, and D0 edges split the vertices on them.
#include <gtest/gtest.h>

#include <algorithm>
#include <limits>

#include "meshing/cdt.h"
#include "support/mesh_checks.h"

namespace penumbra {
namespace {

PolygonCdtInput square_with(std::vector<KindedSegment> constraints, double max_edge) {
  PolygonCdtInput in;
  in.boundary = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  in.frame = Frame::from_polygon(in.boundary);
  in.constraints = std::move(constraints);
  in.max_edge = max_edge;
  in.snap_tolerance = 1e-9;
  return in;
}

TEST(Cdt, InteriorConstraintKeepsItsKindThroughRefinement) {
  const auto out = triangulate_constrained(square_with({{{0.2, 0.3, 0}, {0.8, 0.6, 0}, 2}}, 0.1));
  EXPECT_NEAR(test::triangulated_area(out), 1.0, 1e-12);
  double covered = 0;
  for (const auto& e : out.constrained_edges) {
    EXPECT_EQ(e.kind, 2);
    covered += distance(e.a, e.b);
  }
  EXPECT_NEAR(covered, distance(Vec3{0.2, 0.3, 0}, Vec3{0.8, 0.6, 0}), 1e-12);
}

TEST(Cdt, CrossingConstraintsAndBoundaryEnds) {
  const auto out = triangulate_constrained(square_with(
      {{{0, 0.5, 0}, {1, 0.5, 0}, 1}, {{0.5, 0.1, 0}, {0.5, 0.9, 0}, 2}}, 0.2));
  EXPECT_NEAR(test::triangulated_area(out), 1.0, 1e-12);
}

TEST(Cdt, ExtraPointsThatAreNotFiniteOrNotInsideAreLeftOut) {
  // What reaches CGAL must be finite (its predicates abort on NaN) and inside
  // the polygon; the rest of the input still meshes exactly.
  PolygonCdtInput in = square_with({{{0.2, 0.3, 0}, {0.8, 0.6, 0}, 1}}, 0.2);
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  in.interior_points = {{nan, 0.5, 0}, {0.5, inf, 0}, {1.5, 0.5, 0}, {0.5, -1e-12, 0}, {0.5, 1e-12, 0}, {0.3, 0.7, 0}};
  const auto out = triangulate_constrained(in);
  EXPECT_NEAR(test::triangulated_area(out), 1.0, 1e-12);
  bool kept = false;
  for (const Vec3& p : out.positions) {
    ASSERT_TRUE(is_finite(p));
    EXPECT_TRUE(p.x >= 0 && p.x <= 1 && p.y >= 0 && p.y <= 1) << p;
    kept = kept || p == Vec3{0.3, 0.7, 0};
  }
  EXPECT_TRUE(kept) << "the one admissible extra point is a vertex";
}

TEST(Cdt, LatePointsGoInAfterTheRefinementAndSplitConstraintsAtTheirMiddle) {
  // A coarse refined square with a D2 line: late points add exactly one
  // vertex each and nothing around them; one an ulp beside the line's
  // middle splits the line there (two sub-edges, still covering it); one
  // on the border, one outside, one a hair from a vertex and a repeated one
  // add nothing.
  const KindedSegment line{{0.2, 0.3, 0}, {0.8, 0.3, 0}, 2};
  const auto base = triangulate_constrained(square_with({line}, 0.5));
  ASSERT_FALSE(base.constrained_edges.empty());
  const KindedSegment& sub = base.constrained_edges[0];
  PolygonCdtInput in = square_with({line}, 0.5);
  const Vec3 thin{0.5, 0.62, 0}, beside = sub.a + (sub.b - sub.a) * 0.45 + Vec3{0, 1e-12, 0};
  const Vec3 middle = (sub.a + sub.b) * 0.5;
  in.late_points = {thin, {0.52, 0.62, 0}, thin, beside, {0.5, 0, 0}, {2, 2, 0}, sub.a + Vec3{1e-12, 0, 0}};
  const auto out = triangulate_constrained(in);
  EXPECT_NEAR(test::triangulated_area(out), 1.0, 1e-12);
  EXPECT_EQ(out.positions.size(), base.positions.size() + 3) << "two points inside and the line's split";
  const auto has = [&](const Vec3& p, double tol) {
    return std::any_of(out.positions.begin(), out.positions.end(), [&](const Vec3& q) { return distance(p, q) <= tol; });
  };
  EXPECT_TRUE(has(thin, 0));
  EXPECT_FALSE(has(beside, 1e-9)) << "the point beside the line splits it at its middle instead";
  EXPECT_TRUE(has(middle, 1e-15));
  double covered = 0;
  for (const auto& e : out.constrained_edges) {
    EXPECT_EQ(e.kind, 2);
    EXPECT_NEAR(e.a.y, 0.3, 1e-15);
    EXPECT_NEAR(e.b.y, 0.3, 1e-15);
    covered += distance(e.a, e.b);
  }
  EXPECT_EQ(out.constrained_edges.size(), base.constrained_edges.size() + 1);
  EXPECT_NEAR(covered, 0.6, 1e-12);
  EXPECT_EQ(out.boundary_steiner.size(), base.boundary_steiner.size()) << "late points never reach the border";
}

TEST(Cdt, ConstraintEndsWithinTheSnapToleranceBecomeBoundaryPoints) {
  // Ends a hair off two corners and off a boundary point in the middle of
  // the bottom edge: each becomes that point, bitwise; an end farther off
  // stays where it is.
  PolygonCdtInput in = square_with({{{1e-10, 1 - 1e-10, 0}, {0.5 + 3e-10, 2e-10, 0}, 1},
                                    {{1 - 1e-10, 1, 0}, {0.7, 0.5, 0}, 2},
                                    {{0.5, 0.5, 0}, {1 - 1e-6, 1e-6, 0}, 2}},
                                   0);
  in.boundary = {{0, 0, 0}, {0.5, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  const auto out = triangulate_constrained(in);
  EXPECT_NEAR(test::triangulated_area(out), 1.0, 1e-12);
  auto has = [&](const Vec3& v) { return std::find(out.positions.begin(), out.positions.end(), v) != out.positions.end(); };
  for (const Vec3& b : in.boundary) EXPECT_TRUE(has(b)) << b;
  EXPECT_FALSE(has({1e-10, 1 - 1e-10, 0}));
  EXPECT_FALSE(has({0.5 + 3e-10, 2e-10, 0}));
  EXPECT_FALSE(has({1 - 1e-10, 1, 0}));
  EXPECT_TRUE(has({1 - 1e-6, 1e-6, 0})) << "1e-6 is beyond the tolerance";
  EXPECT_EQ(out.positions.size(), 5u + 3u) << "the boundary, (0.7, 0.5), (0.5, 0.5) and the far end";
}

TEST(Cdt, D0EdgeDuplicatesItsVertices) {
  // A D0 line right across the square: every vertex on it has two copies.
  const auto out = triangulate_constrained(square_with({{{0, 0.5, 0}, {1, 0.5, 0}, 0}}, 0.25));
  std::size_t on_line = 0;
  for (std::size_t v = 0; v < out.positions.size(); ++v)
    if (out.positions[v].y == 0.5) {
      ++on_line;
      EXPECT_GT(length(out.side[v]), 0.5) << "copy " << v << " has no side";
    }
  std::size_t distinct = 0;
  for (std::size_t v = 0; v < out.positions.size(); ++v)
    if (out.positions[v].y == 0.5) {
      bool first = true;
      for (std::size_t u = 0; u < v; ++u) first = first && out.positions[u] != out.positions[v];
      distinct += first;
    }
  EXPECT_EQ(on_line, 2 * distinct);
  // No triangle uses copies from both sides: every triangle's vertices on the
  // line have sides pointing towards the triangle's centroid.
  for (const auto& t : out.triangles) {
    const Vec3 c = (out.positions[std::size_t(t[0])] + out.positions[std::size_t(t[1])] +
                    out.positions[std::size_t(t[2])]) / 3.0;
    for (int k : t)
      if (out.positions[std::size_t(k)].y == 0.5) {
        EXPECT_GT(dot(out.side[std::size_t(k)], c - out.positions[std::size_t(k)]), 0);
      }
  }
}

}  // namespace
}  // namespace penumbra
