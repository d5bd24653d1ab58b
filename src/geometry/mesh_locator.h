// Point location on a planar piece of a mesh: which triangle holds a point,
// and where in it. The one locator of the project: the error command finds
// the lit-mesh triangle under each sample point with it, and hierarchical
// radiosity reads the display mesh's direct light through it.
#pragma once

#include <cstdint>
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
/// located among a few. A cell that still holds many (a mesh graded toward
/// a contact line is hundreds of times denser there than elsewhere) has a
/// finer grid of its own, down to three levels. Degenerate triangles hold no
/// point and are left out.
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
    Vec2 e[3];         // unit edge directions, q[k] to q[k + 1]
    double area2 = 0;  // twice the area; q is counter-clockwise
    int id = 0;
  };
  /// A uniform grid over [lo, hi]: the items (indices into tris_) of cell c
  /// are items[start[c], start[c + 1]), and finer[c] is the grid that
  /// refines it (an index into grids_), or -1.
  struct Grid {
    Vec2 lo, hi;
    int n = 1;
    std::vector<std::uint32_t> start, items;
    std::vector<std::int32_t> finer;
    std::pair<int, int> cell_ij(const Vec2& x) const;
    std::size_t cell(const Vec2& x) const;
    std::span<const std::uint32_t> cell_items(std::size_t c) const;
  };
  void add(const Mesh& mesh, int t);
  static double outside(const Tri& t, const Vec2& x);
  Grid make_grid(const Vec2& lo, const Vec2& hi, std::span<const std::uint32_t> items, int n) const;
  void refine(std::size_t g, int depth);
  std::span<const std::uint32_t> finest_items(const Vec2& x) const;

  Frame frame_;
  std::vector<Tri> tris_;
  std::vector<Grid> grids_;  // [0]: the whole plane's
};

}  // namespace penumbra
