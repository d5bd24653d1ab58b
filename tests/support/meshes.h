// Meshes built in code for the tests and benchmarks of mesh queries.
#pragma once

#include <cmath>
#include <vector>

#include "geometry/mesh.h"

namespace penumbra::test {

/// The unit square at z = 0 meshed like a floor graded toward a contact line
/// at y = 0: `columns` columns, rows at y = 2^-j (j = 0 ... `levels`) and 0,
/// two triangles a cell, so that the cells of a point locator's grid along
/// the line hold most of the triangles.
inline Mesh graded_square(int columns = 256, int levels = 20) {
  Mesh m;
  std::vector<double> ys{0};
  for (int j = levels; j >= 0; --j) ys.push_back(std::ldexp(1.0, -j));
  for (double y : ys)
    for (int i = 0; i <= columns; ++i) m.positions.push_back({double(i) / columns, y, 0});
  const int w = columns + 1;
  for (int r = 0; r + 1 < int(ys.size()); ++r)
    for (int i = 0; i < columns; ++i) {
      const int a = r * w + i, b = a + 1, c = a + w, d = c + 1;
      m.triangles.push_back({a, b, d});
      m.triangles.push_back({a, d, c});
    }
  m.triangle_polygon.assign(m.triangles.size(), 0);
  m.vertex_polygon.assign(m.positions.size(), 0);
  return m;
}

}  // namespace penumbra::test
