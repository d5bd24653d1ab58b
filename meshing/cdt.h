// Constrained Delaunay triangulation and refinement of one polygon in its own
// plane. Meshing-internal; plain types only (CGAL stays in cdt.cpp).
#pragma once

#include <array>
#include <vector>

#include "geometry/polygon.h"
#include "geometry/vec.h"

namespace penumbra {

struct PolygonCdtInput {
  Frame frame;                  // the polygon's plane
  std::vector<Vec3> boundary;   // closed loop, counter-clockwise about frame.n
  std::vector<std::array<Vec3, 2>> constraints;  // interior segments (non-crossing)
  double max_edge = 0;          // size bound of the refinement; <= 0: no refinement
  double min_angle_deg = 20;
};

struct PolygonCdtOutput {
  std::vector<Vec3> positions;                 // boundary points keep their exact 3D value
  std::vector<std::array<int, 3>> triangles;   // counter-clockwise about frame.n
  std::vector<Vec3> boundary_steiner;          // points the refinement added on the boundary
};

/// Triangulates the polygon with its boundary and constraints as constrained
/// edges, then refines it (Ruppert/Chew via CGAL's Delaunay_mesher_2) to the
/// size and angle bounds. Throws RunError if the result is not valid.
PolygonCdtOutput triangulate_constrained(const PolygonCdtInput& input);

}  // namespace penumbra
