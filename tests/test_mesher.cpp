// The uniform mesher: valid triangulations of each polygon, size and shape
// bounds, and conformity across shared edges (no T-vertices, no cracks).
#include <gtest/gtest.h>

#include <map>
#include <set>

#include <tbb/global_control.h>

#include "meshing/mesher.h"
#include "scene/obj_loader.h"
#include "test_util.h"

namespace penumbra {
namespace {

using test::SceneBuilder;

/// Every triangle lies on its polygon, is counter-clockwise about its normal,
/// and the triangles of a polygon cover exactly its area.
void expect_valid_partition(const Scene& scene, const Mesh& mesh) {
  const double tol = scene.size() * 1e-9;
  std::vector<double> area(scene.polygons.size(), 0.0);
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
    const int p = mesh.triangle_polygon[t];
    const auto& poly = scene.polygons[std::size_t(p)];
    for (int v : mesh.triangles[t]) {
      ASSERT_EQ(mesh.vertex_polygon[std::size_t(v)], p);
      EXPECT_LT(std::abs(poly.plane.signed_distance(mesh.positions[std::size_t(v)])), tol);
    }
    const auto& f = mesh.triangles[t];
    const Vec3 n = cross(mesh.positions[std::size_t(f[1])] - mesh.positions[std::size_t(f[0])],
                         mesh.positions[std::size_t(f[2])] - mesh.positions[std::size_t(f[0])]);
    EXPECT_GT(dot(n, poly.normal), 0) << "triangle " << t << " is flipped or degenerate";
    // The centroid lies inside the polygon.
    const Frame fr = Frame::from_polygon(poly.vertices);
    std::vector<Vec2> loop;
    for (const Vec3& v : poly.vertices) loop.push_back(fr.to_local(v));
    EXPECT_TRUE(point_in_polygon(loop, fr.to_local(mesh.triangle_centroid(t))));
    area[std::size_t(p)] += mesh.triangle_area(t);
  }
  for (std::size_t p = 0; p < area.size(); ++p)
    EXPECT_NEAR(area[p], scene.polygons[p].area, scene.polygons[p].area * 1e-9) << "polygon " << p;
}

/// No T-vertex: no mesh vertex (of any polygon) lies strictly inside a
/// boundary edge of another polygon's triangulation.
std::size_t count_t_vertices(const Scene& scene, const Mesh& mesh) {
  const double tol = scene.size() * 1e-9;
  std::size_t bad = 0;
  for (const auto& e : test::open_edges(mesh)) {
    const Vec3& a = mesh.positions[std::size_t(e[0])];
    const Vec3& b = mesh.positions[std::size_t(e[1])];
    for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
      const Vec3& p = mesh.positions[v];
      if (distance(p, a) <= tol || distance(p, b) <= tol) continue;
      if (segment_distance(a, b, p) <= tol) ++bad;
    }
  }
  return bad;
}

Scene t_junction_scene() {
  // One long quad below two short ones: the long top edge meets the short
  // quads' shared corner at (1, 1, 0), a T-junction in the input.
  SceneBuilder sb;
  const int m = sb.material("white", {0.5f, 0.5f, 0.5f});
  sb.quad({0, 0, 0}, {2, 0, 0}, {2, 1, 0}, {0, 1, 0}, m);
  sb.quad({0, 1, 0}, {1, 1, 0}, {1, 2, 0}, {0, 2, 0}, m);
  sb.quad({1, 1, 0}, {2, 1, 0}, {2, 2, 0}, {1, 2, 0}, m);
  // A perpendicular wall sharing part of the long bottom edge.
  sb.quad({0.5, 0, 0}, {1.7, 0, 0}, {1.7, 0, 1}, {0.5, 0, 1}, m);
  return sb.build();
}

TEST(UniformMesher, TJunctionSceneIsConforming) {
  const Scene scene = t_junction_scene();
  MeshingOptions opt;
  opt.max_edge = 0.3;
  const Mesh mesh = mesh_uniform(scene, opt);
  expect_valid_partition(scene, mesh);
  EXPECT_EQ(count_t_vertices(scene, mesh), 0u);
}

TEST(UniformMesher, RespectsSizeAndAngleBounds) {
  const Scene scene = t_junction_scene();
  MeshingOptions opt;
  opt.max_edge = 0.25;
  const Mesh mesh = mesh_uniform(scene, opt);
  double longest = 0, smallest_angle = 180;
  for (const auto& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) {
      const Vec3& a = mesh.positions[std::size_t(t[std::size_t(k)])];
      const Vec3& b = mesh.positions[std::size_t(t[std::size_t((k + 1) % 3)])];
      const Vec3& c = mesh.positions[std::size_t(t[std::size_t((k + 2) % 3)])];
      longest = std::max(longest, distance(a, b));
      const double ang = std::acos(std::clamp(dot(normalize(b - a), normalize(c - a)), -1.0, 1.0));
      smallest_angle = std::min(smallest_angle, ang * 180 / kPi);
    }
  EXPECT_LE(longest, opt.max_edge * (1 + 1e-9));
  EXPECT_GE(smallest_angle, opt.min_angle_deg - 1e-6);
}

TEST(UniformMesher, CornellBoxIsValidAndConforming) {
  const Scene scene = load_obj(test::source_path("scenes/cornell_box.obj"));
  MeshingOptions opt;
  opt.max_edge = 60;
  MeshingStats stats;
  const Mesh mesh = mesh_uniform(scene, opt, &stats);
  expect_valid_partition(scene, mesh);
  EXPECT_EQ(count_t_vertices(scene, mesh), 0u);
  EXPECT_GT(stats.shared_points, 0u);  // the ceiling's T-junctions around the light
}

TEST(UniformMesher, SharedEdgeVerticesAreBitwiseEqual) {
  // Two polygons meeting at a right angle along x: every vertex of one that
  // lies on the shared edge has an exact twin in the other.
  SceneBuilder sb;
  const int m = sb.material("white", {0.5f, 0.5f, 0.5f});
  sb.quad({0, 0, 0}, {1, 0, 0}, {1, 0, 1}, {0, 0, 1}, m);    // floor (normal -y)
  sb.quad({0, 0, 0}, {0, 1, 0}, {1, 1, 0}, {1, 0, 0}, m);    // wall z=0
  const Scene scene = sb.build();
  MeshingOptions opt;
  opt.max_edge = 0.07;
  const Mesh mesh = mesh_uniform(scene, opt);
  std::set<std::array<double, 3>> on_edge[2];
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
    const Vec3& p = mesh.positions[v];
    if (p.y == 0 && p.z == 0) on_edge[mesh.vertex_polygon[v]].insert({p.x, p.y, p.z});
  }
  EXPECT_GE(on_edge[0].size(), 16u);
  EXPECT_EQ(on_edge[0], on_edge[1]);
}

TEST(UniformMesher, SameMeshAtOneAndTwoThreads) {
  const Scene scene = load_obj(test::source_path("scenes/cornell_box.obj"));
  MeshingOptions opt;
  opt.max_edge = 40;
  Mesh one, two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = mesh_uniform(scene, opt);
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = mesh_uniform(scene, opt);
  }
  EXPECT_EQ(one.positions, two.positions);
  EXPECT_EQ(one.triangles, two.triangles);
}

}  // namespace
}  // namespace penumbra
