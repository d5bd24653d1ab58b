// Conforming boundaries across polygons (no CGAL): the points on every polygon
// edge, shared bitwise by every polygon whose boundary passes through them.
#pragma once

#include <cstdint>
#include <unordered_map>
#include <vector>

#include "geometry/vec.h"

namespace penumbra {

struct Scene;

/// Welds the scene's polygon vertices and keeps, for each polygon edge, the
/// set of points lying on it: its ends, vertices of other polygons (T-junctions)
/// and points added later (refinement Steiner points, shadow-boundary ends).
/// boundary() then subdivides each edge between consecutive points in a
/// canonical order, so coincident edges of two polygons get identical points.
class ConformingBoundary {
 public:
  /// `tolerance`: a point closer than this to an edge lies on it.
  ConformingBoundary(const Scene& scene, double tolerance);

  /// Registers x on every polygon edge it lies on; returns the polygons whose
  /// boundary gained a point (empty when x was already known or is on no edge).
  std::vector<int> add_point(const Vec3& x);

  /// Splits every edge between consecutive break points so no piece is longer
  /// than max_edge, and keeps the new points as break points. Call once,
  /// after the T-junctions are known and before any add_point: later points
  /// then split one piece each and never move the others, so the conforming
  /// rounds of the mesher converge.
  void subdivide(double max_edge);

  /// The closed boundary loop of a polygon (welded corners and all break
  /// points), in the polygon's vertex order.
  std::vector<Vec3> boundary(int polygon) const;

  /// The welded corner positions of a polygon.
  const std::vector<Vec3>& corners(int polygon) const { return corners_[std::size_t(polygon)]; }

  /// Number of break points that come from another polygon or a later
  /// addition (not from subdivision), counted once per edge they lie on.
  std::size_t shared_point_count() const { return added_points_; }

 private:
  struct Edge {
    int polygon;
    Vec3 a, b;
    std::vector<Vec3> points;  // interior break points, unordered
  };
  using CellKey = std::uint64_t;
  CellKey cell_of(const Vec3& p) const;
  void index_edge(std::size_t e);
  bool on_edge(const Edge& e, const Vec3& x) const;
  Vec3 weld(const Vec3& p);

  double tol_;
  std::size_t added_points_ = 0;
  double cell_;
  Vec3 origin_;
  std::vector<std::vector<Vec3>> corners_;
  std::vector<std::vector<std::size_t>> polygon_edges_;
  std::vector<Edge> edges_;
  std::unordered_map<CellKey, std::vector<std::size_t>> edge_cells_;  // cell -> edges through it
  std::unordered_map<CellKey, std::vector<Vec3>> weld_cells_;         // cell -> welded points
};

}  // namespace penumbra
