// The uniform mesher: every polygon refined to a size bound, conforming
// across shared edges.
#include <algorithm>
#include <set>

#include <tbb/parallel_for.h>

#include "meshing/cdt.h"
#include "meshing/conforming.h"
#include "meshing/mesher.h"
#include "scene/scene.h"
#include "util/error.h"
#include "util/log.h"

namespace penumbra {

double default_max_edge(const Scene& scene) { return scene.size() / 24.0; }

namespace {

/// Tolerance for "this point lies on that edge" when conforming: OBJ
/// exporters write 6-7 significant digits, so points meant to coincide can
/// differ by ~1e-7 of the scene; the scene's own length tolerance is the floor.
double conforming_tolerance(const Scene& scene) {
  return std::max(SceneTolerances::of(scene).length, scene.size() * 1e-7);
}

PolygonCdtOutput mesh_one(const Scene& scene, const ConformingBoundary& cb, int p,
                          const MeshingOptions& opt) {
  PolygonCdtInput in;
  const auto& corners = cb.corners(p);
  in.frame = Frame::from_polygon(corners);
  in.boundary = cb.boundary(p);
  in.max_edge = opt.max_edge;
  in.min_angle_deg = opt.min_angle_deg;
  try {
    return triangulate_constrained(in);
  } catch (const std::exception& e) {
    throw RunError(fmt::format("meshing failed on polygon {} (OBJ face {}, line {}): {}; "
                               "reproduce with --threads 1",
                               p, scene.polygons[std::size_t(p)].obj_face,
                               scene.polygons[std::size_t(p)].line, e.what()));
  }
}

}  // namespace

Mesh mesh_uniform(const Scene& scene, const MeshingOptions& options, MeshingStats* stats) {
  Timer timer;
  MeshingOptions opt = options;
  if (!(opt.max_edge > 0)) opt.max_edge = default_max_edge(scene);
  const std::size_t n = scene.polygons.size();
  ConformingBoundary cb(scene, conforming_tolerance(scene));
  cb.subdivide(opt.max_edge);

  std::vector<PolygonCdtOutput> parts(n);
  std::vector<int> todo(n);
  for (std::size_t p = 0; p < n; ++p) todo[p] = int(p);
  int rounds = 0;
  Progress progress("mesh (uniform)", n);
  while (!todo.empty()) {
    if (++rounds > opt.max_conforming_rounds)
      throw RunError(fmt::format("meshing did not conform after {} rounds ({} polygons still gaining "
                                 "boundary points, first {})",
                                 opt.max_conforming_rounds, todo.size(), todo.front()));
    tbb::parallel_for(std::size_t(0), todo.size(), [&](std::size_t k) {
      parts[std::size_t(todo[k])] = mesh_one(scene, cb, todo[k], opt);
      if (rounds == 1) progress.advance();
    });
    // Points the refinement put on a boundary go to every polygon sharing
    // that edge; those polygons are meshed again with the point as input.
    // Serial and in polygon order, so the result is the same at any thread count.
    std::set<int> again;
    for (int p : todo)
      for (const Vec3& s : parts[std::size_t(p)].boundary_steiner)
        for (int q : cb.add_point(s)) again.insert(q);
    todo.assign(again.begin(), again.end());
  }
  progress.done();

  Mesh mesh;
  for (std::size_t p = 0; p < n; ++p) {
    const auto& part = parts[p];
    const int base = int(mesh.positions.size());
    mesh.positions.insert(mesh.positions.end(), part.positions.begin(), part.positions.end());
    mesh.vertex_polygon.insert(mesh.vertex_polygon.end(), part.positions.size(), int(p));
    for (const auto& t : part.triangles) {
      mesh.triangles.push_back({base + t[0], base + t[1], base + t[2]});
      mesh.triangle_polygon.push_back(int(p));
    }
  }
  if (stats) {
    stats->polygons = n;
    stats->shared_points = cb.shared_point_count();
    stats->conforming_rounds = rounds;
    stats->seconds = timer.seconds();
    for (std::size_t p = 0; p < n; ++p) stats->boundary_points += cb.boundary(int(p)).size();
  }
  return mesh;
}

}  // namespace penumbra
