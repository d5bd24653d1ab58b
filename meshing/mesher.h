// Public interface of the meshing library: plain data in, a Mesh out. No CGAL
// types cross this header (CGAL lives in meshing/*.cpp only).
#pragma once

#include <string>
#include <vector>

#include "geometry/mesh.h"
#include "geometry/vec.h"

namespace penumbra {

struct Scene;

struct MeshingOptions {
  /// Longest element edge, in scene units. <= 0: chosen from the scene size.
  double max_edge = 0;
  /// Smallest angle the Delaunay refinement aims for (degrees). CGAL's
  /// refinement is guaranteed to terminate below 20.7 degrees.
  double min_angle_deg = 20.0;
  /// Rounds of cross-polygon conforming (points the refinement adds on a
  /// shared edge are added to the neighbour and both are meshed again).
  int max_conforming_rounds = 16;
};

/// The max_edge used when none is given: 1/24 of the scene's size.
double default_max_edge(const Scene& scene);

/// Meshing statistics for the report and --stats.
struct MeshingStats {
  std::size_t polygons = 0;
  std::size_t boundary_points = 0;  // points on polygon boundaries after conforming
  std::size_t shared_points = 0;    // of those, points lying on another polygon's edge
  int conforming_rounds = 0;
  double seconds = 0;
};

/// Uniform mesh: every polygon into well-shaped triangles with edges of at
/// most max_edge, conforming across edges shared (wholly or partly) by
/// neighbouring polygons: a vertex on such an edge exists, at bitwise the
/// same position, in every polygon whose boundary passes through it, so there
/// are no T-vertices and no cracks.
Mesh mesh_uniform(const Scene& scene, const MeshingOptions& options, MeshingStats* stats = nullptr);

}  // namespace penumbra
