// Meshing every polygon to a size bound, conforming across shared edges;
// with no constraints this is the uniform mesher.
#include <algorithm>
#include <new>
#include <set>

#include <tbb/parallel_for.h>

#include "meshing/polygon_mesher.h"
#include "scene/scene.h"
#include "util/error.h"
#include "util/log.h"

namespace penumbra {

double default_max_edge(const Scene& scene) { return scene.size() / 24.0; }

double conforming_tolerance(const Scene& scene) { return SceneTolerances::of(scene).coincident; }

double feature_tolerance(const Scene& scene) {
  return std::max(conforming_tolerance(scene), 1e-5 * scene.size());
}

namespace {

/// Polygons expected to hold more vertices than this (their extra points,
/// constraint ends and boundary points, and their area at the size bound)
/// are meshed once the others stop gaining boundary points (mesh_polygons).
constexpr double kDeferredAbove = 20000;

bool large_polygon(const Scene& scene, const ConformingBoundary& cb, int p,
                   const std::vector<KindedSegment>& constraints, const MeshingOptions& opt) {
  // A vertex per 0.43 e^2: twice the density of an equilateral mesh of edge
  // e (a vertex per 0.87 e^2), as refinement to the bound makes (the vertex
  // budget in cdt.cpp counts the same way).
  const double e = opt.max_edge;
  const double by_area = e > 0 ? scene.polygons[std::size_t(p)].area / (0.43 * e * e) : 0;
  const auto count = [p](const std::vector<std::vector<Vec3>>& points) {
    return std::size_t(p) < points.size() ? double(points[std::size_t(p)].size()) : 0.0;
  };
  const double extra = count(opt.extra_points) + count(opt.late_points);
  return by_area + extra + 2.0 * double(constraints.size()) + double(cb.boundary(p).size()) > kDeferredAbove;
}

/// `previous`: the polygon's earlier mesh when it is only to take new boundary
/// points (its vertices are kept, nothing is refined), else null.
PolygonCdtOutput mesh_one(const Scene& scene, const ConformingBoundary& cb, int p,
                          const std::vector<KindedSegment>& constraints, const MeshingOptions& opt,
                          const PolygonCdtOutput* previous) {
  PolygonCdtInput in;
  in.frame = Frame::from_polygon(cb.corners(p));
  in.boundary = cb.boundary(p);
  in.constraints = constraints;
  in.max_edge = previous ? 0.0 : opt.max_edge;
  if (previous) {
    // Keep the earlier mesh: its constrained sub-edges (so the points that
    // split a constraint stay exactly its ends) and its other vertices.
    in.constraints = previous->constrained_edges;
    in.interior_points = previous->free_vertices;
  }
  else {
    if (std::size_t(p) < opt.extra_points.size()) in.interior_points = opt.extra_points[std::size_t(p)];
    if (std::size_t(p) < opt.late_points.size()) in.late_points = opt.late_points[std::size_t(p)];
  }
  in.min_angle_deg = opt.min_angle_deg;
  in.snap_tolerance = conforming_tolerance(scene);
  try {
    return triangulate_constrained(in);
  } catch (const std::bad_alloc&) {
    throw;  // not this polygon's fault: the CLI says what to do
  } catch (const std::exception& e) {
    const auto& poly = scene.polygons[std::size_t(p)];
    throw RunError(fmt::format("meshing failed on polygon {} (OBJ face {}, line {}): {}; "
                               "reproduce with --threads 1",
                               p, poly.obj_face, poly.line, e.what()));
  }
}

Mesh assemble(const std::vector<PolygonCdtOutput>& parts) {
  Mesh mesh;
  bool sides = false;
  for (const auto& part : parts)
    for (const Vec3& s : part.side) sides = sides || s != Vec3{};
  for (std::size_t p = 0; p < parts.size(); ++p) {
    const auto& part = parts[p];
    const int base = int(mesh.positions.size());
    mesh.positions.insert(mesh.positions.end(), part.positions.begin(), part.positions.end());
    mesh.vertex_polygon.insert(mesh.vertex_polygon.end(), part.positions.size(), int(p));
    if (sides) mesh.vertex_side.insert(mesh.vertex_side.end(), part.side.begin(), part.side.end());
    for (const auto& t : part.triangles) {
      mesh.triangles.push_back({base + t[0], base + t[1], base + t[2]});
      mesh.triangle_polygon.push_back(int(p));
    }
  }
  return mesh;
}

/// Shares the Steiner points that the polygons just meshed (`done`) put on
/// their boundaries, and returns the meshed polygons across those edges,
/// which must take them (a deferred polygon not meshed yet takes them all
/// when it is). Serial and in polygon order, so the result is the same at
/// any thread count. A polygon's own Steiner points are already in its
/// mesh, at exactly the coordinates recorded: only the polygons across the
/// edge need them (redoing the polygon itself tripled the rounds of the
/// largest one, a floor under a thousand boxes).
std::vector<int> gaining_points(ConformingBoundary& cb, const std::vector<PolygonCdtOutput>& parts,
                                const std::vector<int>& done) {
  std::set<int> again;
  for (int p : done)
    for (const Vec3& s : parts[std::size_t(p)].boundary_steiner)
      for (int q : cb.add_point(s))
        if (q != p) again.insert(q);
  std::vector<int> out;
  for (int q : again)
    if (!parts[std::size_t(q)].triangles.empty()) out.push_back(q);
  return out;
}

void warn_truncated(const Scene& scene, const std::vector<PolygonCdtOutput>& parts) {
  for (std::size_t p = 0; p < parts.size(); ++p)
    if (parts[p].refinement_truncated)
      log_warning("polygon {} (OBJ face {}, line {}): refinement stopped at its vertex budget; "
                  "tiny features make some triangles exceed the size or angle bound",
                  p, scene.polygons[p].obj_face, scene.polygons[p].line);
}

}  // namespace

Mesh mesh_polygons(const Scene& scene, ConformingBoundary& cb,
                   const std::vector<std::vector<KindedSegment>>& constraints,
                   const MeshingOptions& opt, MeshingStats* stats,
                   std::vector<std::vector<KindedSegment>>* edges) {
  Timer timer;
  const std::size_t n = scene.polygons.size();
  const std::vector<KindedSegment> none;
  const auto constraints_of = [&](int p) -> const std::vector<KindedSegment>& {
    return std::size_t(p) < constraints.size() ? constraints[std::size_t(p)] : none;
  };
  std::vector<PolygonCdtOutput> parts(n);
  // The largest polygons wait until the others stop gaining boundary
  // points: then they are meshed once, with every point their neighbours
  // put on shared edges, and the neighbours only take the points they put
  // back, unrefined. Meshed with the others, a floor under 3,000 boxes was
  // refined again in each round its walls gained points (two or three
  // times an adaptive pass, 0.7-1.2 s each, on one core).
  std::vector<int> todo, deferred;
  for (std::size_t p = 0; p < n; ++p)
    (large_polygon(scene, cb, int(p), constraints_of(int(p)), opt) ? deferred : todo).push_back(int(p));
  int rounds = 0, last_refining = opt.refining_rounds;
  Progress progress(opt.stage, n);
  while (!todo.empty() || !deferred.empty()) {
    const bool refine = ++rounds <= opt.refining_rounds;
    if (todo.empty()) {
      todo.swap(deferred);
      last_refining = std::max(last_refining, rounds);
    }
    if (rounds > last_refining + 2)  // a round without refinement adds no point
      throw RunError(fmt::format("meshing did not conform ({} polygons still gaining boundary points, "
                                 "first {})", todo.size(), todo.front()));
    tbb::parallel_for(std::size_t(0), todo.size(), [&](std::size_t k) {
      const std::size_t p = std::size_t(todo[k]);
      // A polygon not meshed yet (a deferred one) is meshed from nothing,
      // refined, whatever the round: it has no earlier mesh to take points
      // into.
      const bool first = parts[p].triangles.empty(), from_nothing = refine || first;
      const PolygonCdtOutput previous = from_nothing ? PolygonCdtOutput{} : std::move(parts[p]);
      parts[p] = mesh_one(scene, cb, todo[k], constraints_of(todo[k]), opt, from_nothing ? nullptr : &previous);
      if (first) progress.advance();
    });
    todo = gaining_points(cb, parts, todo);
  }
  progress.done();
  warn_truncated(scene, parts);
  if (edges) {
    edges->assign(n, {});
    for (std::size_t p = 0; p < n; ++p) (*edges)[p] = parts[p].constrained_edges;
  }
  if (stats) {
    stats->polygons = n;
    stats->shared_points = cb.shared_point_count();
    stats->conforming_rounds = rounds;
    stats->seconds = timer.seconds();
    for (std::size_t p = 0; p < n; ++p) stats->boundary_points += cb.boundary(int(p)).size();
  }
  return assemble(parts);
}

Mesh mesh_uniform(const Scene& scene, const MeshingOptions& options, MeshingStats* stats) {
  MeshingOptions opt = options;
  if (!(opt.max_edge > 0)) opt.max_edge = default_max_edge(scene);
  ConformingBoundary cb(scene, conforming_tolerance(scene));
  cb.subdivide(opt.max_edge);
  return mesh_polygons(scene, cb, {}, opt, stats);
}

}  // namespace penumbra
