// Constrained Delaunay triangulation and refinement of one polygon in its own
// plane. Meshing-internal; plain types only (CGAL stays in cdt.cpp).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "geometry/polygon.h"
#include "geometry/vec.h"
#include "meshing/discontinuity.h"

namespace penumbra {

struct PolygonCdtInput {
  Frame frame;                  // the polygon's plane
  std::vector<Vec3> boundary;   // closed loop, counter-clockwise about frame.n
  std::vector<KindedSegment> constraints;  // pairwise non-crossing
  std::vector<Vec3> interior_points;  // extra vertices to insert as they are
  /// Vertices inserted after the refinement, which leaves the thin triangles
  /// they make as they are (anisotropic refinement, long along the light's
  /// level lines); one within the snap tolerance of an interior constrained
  /// edge splits that edge at its midpoint instead.
  std::vector<Vec3> late_points;
  double max_edge = 0;          // size bound of the refinement; <= 0: no refinement
  double min_angle_deg = 20;
  /// Constraint ends closer than this to a boundary point are snapped onto it,
  /// so a shadow boundary meets the polygon's edge at the exact shared point.
  double snap_tolerance = 0;
};

struct PolygonCdtOutput {
  std::vector<Vec3> positions;                 // boundary points keep their exact 3D value
  std::vector<Vec3> side;                      // per vertex: unit direction into its side of
                                               // a D0 edge (zero when not duplicated)
  std::vector<std::array<int, 3>> triangles;   // counter-clockwise about frame.n
  std::vector<Vec3> boundary_steiner;          // points the refinement added on the boundary
  std::vector<Vec3> free_vertices;             // vertices on neither the boundary nor a constraint
  std::vector<KindedSegment> constrained_edges;  // interior constrained edges after refinement
  bool refinement_truncated = false;           // the vertex budget stopped the refinement
};

/// Triangulates the polygon with its boundary and constraints as constrained
/// edges, then refines it (Ruppert/Chew via CGAL's Delaunay_mesher_2) to the
/// size and angle bounds; each constrained sub-edge keeps its constraint's
/// kind, and vertices on D0 edges are duplicated per side.
PolygonCdtOutput triangulate_constrained(const PolygonCdtInput& input);

}  // namespace penumbra
