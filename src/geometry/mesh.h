// The mesh that flows from meshing through the solver to output and render:
// plain arrays, triangles only. Every vertex belongs to one scene polygon, so
// vertices on an edge shared by two polygons are duplicated (their positions
// are bitwise equal when the mesh is conforming) and can carry different values.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "geometry/color.h"
#include "geometry/vec.h"

namespace penumbra {

struct Mesh {
  std::vector<Vec3> positions;
  std::vector<int> vertex_polygon;           // scene polygon of each vertex
  std::vector<std::array<int, 3>> triangles; // counter-clockwise seen from the front
  std::vector<int> triangle_polygon;         // scene polygon of each triangle
  std::vector<Rgb> radiosity;                // per vertex, B in W/m^2 (empty until solved)
  /// Per vertex (may be empty): for a vertex duplicated on a D0 edge, the
  /// unit direction into the side its copy belongs to; zero elsewhere. Light
  /// is evaluated a hair along it, so each copy gets its own side's value.
  std::vector<Vec3> vertex_side;

  std::size_t vertex_count() const { return positions.size(); }
  std::size_t triangle_count() const { return triangles.size(); }
  double triangle_area(std::size_t t) const;
  Vec3 triangle_centroid(std::size_t t) const;
  Vec3 triangle_normal(std::size_t t) const;  // unit
  Vec3 side_of(std::size_t v) const { return v < vertex_side.size() ? vertex_side[v] : Vec3{}; }
  /// Appends `other`, offsetting its indices.
  void append(const Mesh& other);
};

}  // namespace penumbra
