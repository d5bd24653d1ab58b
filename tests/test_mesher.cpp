// The uniform mesher: valid triangulations of each polygon, size and shape
// bounds, and conformity across shared edges (no T-vertices, no cracks).
#include <gtest/gtest.h>

#include <map>
#include <set>

#include <tbb/global_control.h>

#include "meshing/mesher.h"
#include "scene/obj_loader.h"
#include "support/mesh_checks.h"
#include "support/run.h"
#include "support/scene_builder.h"

namespace penumbra {
namespace {

using test::SceneBuilder;

/// Every triangle lies on its polygon, is counter-clockwise about its normal,
/// and the triangles of a polygon cover exactly its area (positions within
/// 1e-9 of the scene's size, areas within 1e-9 relative).
void expect_valid_partition(const Scene& scene, const Mesh& mesh) {
  test::expect_valid_partition(scene, mesh, "uniform mesh", {scene.size() * 1e-9, 1e-9});
}

/// No T-vertex: no mesh vertex (of any polygon) lies strictly inside a
/// boundary edge of another polygon's triangulation.
std::size_t count_t_vertices(const Scene& scene, const Mesh& mesh) {
  return test::count_t_vertices(scene, mesh, scene.size() * 1e-9, nullptr, test::TVertexScope::every_vertex);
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

/// Meshes the scene uniformly at `max_edge` and checks that the mesh is a
/// valid partition without T-vertices, with points shared across edges and
/// no edge above the bound.
void expect_conforming_mesh(const Scene& scene, double max_edge,
                            int refining_rounds = MeshingOptions{}.refining_rounds) {
  MeshingOptions opt;
  opt.max_edge = max_edge;
  opt.refining_rounds = refining_rounds;
  MeshingStats stats;
  const Mesh mesh = mesh_uniform(scene, opt, &stats);
  expect_valid_partition(scene, mesh);
  EXPECT_EQ(count_t_vertices(scene, mesh), 0u);
  EXPECT_GT(stats.shared_points, 0u);
  double longest = 0;  // the size bound holds everywhere: later points only shorten edges
  for (const auto& t : mesh.triangles)
    for (std::size_t k = 0; k < 3; ++k)
      longest = std::max(longest, distance(mesh.positions[std::size_t(t[k])], mesh.positions[std::size_t(t[(k + 1) % 3])]));
  EXPECT_LE(longest, max_edge * (1 + 1e-9));
}

TEST(UniformMesher, TJunctionSceneIsConforming) { expect_conforming_mesh(t_junction_scene(), 0.3); }

TEST(UniformMesher, ALargePolygonMeshedAfterItsNeighboursStillConforms) {
  // At this edge the long quad expects some 24,000 vertices, past the size
  // from which a polygon waits until the others stop gaining boundary
  // points (its neighbours, half its area, do not wait): it then takes
  // their points on the shared edges once, they take its own, and the mesh
  // must still be a conforming partition.
  expect_conforming_mesh(t_junction_scene(), 0.014);
  // Also when only the first round refines: the deferred polygon, meshed
  // after it, is still meshed (and refined to the bound) from nothing.
  expect_conforming_mesh(t_junction_scene(), 0.014, 1);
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
  // Points are shared at the ceiling's T-junctions around the light.
  expect_conforming_mesh(load_obj(test::source_path("scenes/cornell_box.obj")), 60);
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
