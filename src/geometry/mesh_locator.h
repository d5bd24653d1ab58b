// Point location on a planar piece of a mesh: which triangle holds a point,
// and where in it. The one locator of the project: the error command finds
// the lit-mesh triangle under each sample point with it, and hierarchical
// radiosity reads the display mesh's direct light through it.
#pragma once

#include <span>
#include <utility>
#include <vector>

#include "geometry/mesh.h"
#include "geometry/polygon.h"
#include "geometry/vec.h"

namespace penumbra {

/// Some of a mesh's triangles (those of one plane) in a 2D frame of that
/// plane, binned into a uniform grid of about two triangles per cell (each
/// triangle in every cell its bounding box meets), so that a point is
/// located among a few. Degenerate triangles hold no point and are left out.
class MeshLocator {
 public:
  struct Hit {
    int triangle = -1;        // mesh triangle; -1: none
    double l[3] = {0, 0, 0};  // barycentric coordinates (negative outside)
    double outside = 0;       // distance outside the triangle's edges (<= 0 inside)
  };

  MeshLocator(const Mesh& mesh, const Frame& frame, std::span<const int> triangles);

  /// The triangle holding `p` (projected into the frame), or, for a point
  /// outside them all, the nearest one of its cell's; when even that is
  /// farther than `tol` every triangle is tried, and when none is within
  /// `tol` the hit is empty. tol = HUGE_VAL: always the nearest of the cell.
  Hit locate(const Vec3& p, double tol) const;

  bool empty() const { return tris_.empty(); }

 private:
  struct Tri {
    Vec2 q[3];
    double area2 = 0;  // twice the area; q is counter-clockwise
    int id = 0;
  };
  void add(const Mesh& mesh, int t);
  static double outside(const Tri& t, const Vec2& x);
  void build_grid();
  std::pair<int, int> cell_ij(const Vec2& x) const;
  std::span<const std::size_t> cell_items(const Vec2& x) const;

  Frame frame_;
  std::vector<Tri> tris_;
  Vec2 lo_{HUGE_VAL, HUGE_VAL}, hi_{-HUGE_VAL, -HUGE_VAL};
  int n_ = 1;
  std::vector<std::size_t> start_, items_;
};

}  // namespace penumbra
