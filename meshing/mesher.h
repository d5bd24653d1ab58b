// Public interface of the meshing library: plain data in, a Mesh out. No CGAL
// types cross this header (CGAL lives in meshing/*.cpp only).
#pragma once

#include <string>
#include <vector>

#include "geometry/mesh.h"
#include "geometry/vec.h"
#include "meshing/discontinuity.h"

namespace penumbra {

struct Scene;
class Visibility;
class PairTable;

struct MeshingOptions {
  /// Longest element edge, in scene units. <= 0: chosen from the scene size.
  double max_edge = 0;
  /// Smallest angle the Delaunay refinement aims for (degrees). CGAL's
  /// refinement is guaranteed to terminate below 20.7 degrees.
  double min_angle_deg = 20.0;
  /// Rounds of cross-polygon conforming in which polygons are refined again
  /// (points the refinement adds on a shared edge go to the neighbour and
  /// both are meshed again). After them, a polygon that gains boundary points
  /// is re-triangulated with its earlier vertices kept and no refinement, so
  /// the process always ends, conforming.
  int refining_rounds = 3;
  /// Extra vertices per polygon (adaptive refinement puts them where the
  /// interpolation error is large); kept as they are. May be empty.
  std::vector<std::vector<Vec3>> extra_points;
  /// Vertices per polygon inserted after the size and angle refinement, with
  /// none around them: error-driven refinement that may stretch elements
  /// along the light. Near an interior constrained edge a point splits it at
  /// its middle. May be empty.
  std::vector<std::vector<Vec3>> late_points;
  /// Discontinuity meshes: rows of vertices graded toward every contact line
  /// (an occluder standing on the receiver), at max_edge / 2^k for k = 1 ..
  /// contact_grading, on both polygons. 0: none.
  int contact_grading = 3;
  /// Where the light is to be interreflected: then every concave junction
  /// of two polygons (a room's corners, not only the contacts of lights'
  /// occluders) is graded too, and contact_fine_rows rows more, at
  /// max_edge / 2^k for k = contact_grading + 1 ..., spaced along the line
  /// as the last of those (thin elements along it, inserted as late
  /// points). The indirect light's profile across such a line is what they
  /// resolve; direct light alone does not vary so there.
  bool interreflection = false;
  /// The finer rows' count (with interreflection and contact_grading > 0).
  int contact_fine_rows = 2;
  /// The name under which triangulation reports its progress.
  std::string stage = "triangulate";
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

namespace penumbra {

struct DiscontinuityStats {
  std::size_t traced[3] = {0, 0, 0};            // traced segments by kind (D0, D1, D2)
  std::size_t arrangement_edges[3] = {0, 0, 0};  // after intersection and splitting
  std::size_t arrangement_vertices = 0, arrangement_faces = 0;
  std::size_t pairs_traced = 0;
  /// Partial pairs with two or more occluders: where EEE events can occur.
  std::size_t eee_candidate_pairs = 0;
  std::size_t eee = 0;  // traced EEE segments (also counted in traced[2])
  double events_s = 0, arrangement_s = 0, triangulation_s = 0;
};

/// The shadow boundaries of a scene, traced and arranged once: meshing them
/// again (adaptive refinement adds points between passes) reuses them.
struct DiscontinuityBoundaries {
  std::vector<std::vector<TracedSegment>> traces;       // per receiver polygon
  std::vector<std::vector<KindedSegment>> constraints;  // per polygon: the arranged edges
  std::vector<Vec3> boundary_points;  // where constraints meet polygon boundaries
  DiscontinuityStats stats;           // events and arrangement (triangulation_s stays 0)
};

/// Traces the VE/EV critical surfaces and contact edges of every partial
/// (light, receiver) pair onto the receiver and cuts them, per receiver, into
/// an exact arrangement.
DiscontinuityBoundaries trace_boundaries(const Scene& scene, const Visibility& vis, const PairTable& pairs,
                                         const EventOptions& events = {});

struct DiscontinuityMesh {
  Mesh mesh;
  std::vector<std::vector<TracedSegment>> traces;  // per receiver polygon
  std::vector<std::vector<KindedSegment>> edges;   // per polygon: constrained interior mesh edges
  DiscontinuityStats stats;
  MeshingStats meshing;
};

/// Meshes the boundaries as constrained edges of a refined Delaunay
/// triangulation per polygon, with options.extra_points, conforming across
/// shared edges, vertices on D0 edges duplicated per side.
DiscontinuityMesh mesh_boundaries(const Scene& scene, const DiscontinuityBoundaries& boundaries,
                                  const MeshingOptions& options);

/// Discontinuity mesh: for every partial (light, receiver) pair the VE/EV
/// critical surfaces and contact edges are traced onto the receiver, cut into
/// an exact arrangement per receiver, and become constrained edges of a
/// refined Delaunay triangulation, conforming across shared edges, with
/// vertices on D0 edges duplicated per side.
DiscontinuityMesh mesh_discontinuity(const Scene& scene, const Visibility& vis, const PairTable& pairs,
                                     const MeshingOptions& options, const EventOptions& events = {});

}  // namespace penumbra
