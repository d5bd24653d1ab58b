#include "geometry/mesh.h"

namespace penumbra {

double Mesh::triangle_area(std::size_t t) const {
  const auto& f = triangles[t];
  return 0.5 * length(cross(positions[f[1]] - positions[f[0]], positions[f[2]] - positions[f[0]]));
}

Vec3 Mesh::triangle_centroid(std::size_t t) const {
  const auto& f = triangles[t];
  return (positions[f[0]] + positions[f[1]] + positions[f[2]]) / 3.0;
}

Vec3 Mesh::triangle_normal(std::size_t t) const {
  const auto& f = triangles[t];
  return normalize(cross(positions[f[1]] - positions[f[0]], positions[f[2]] - positions[f[0]]));
}

void Mesh::append(const Mesh& other) {
  const int base = int(positions.size());
  positions.insert(positions.end(), other.positions.begin(), other.positions.end());
  vertex_polygon.insert(vertex_polygon.end(), other.vertex_polygon.begin(), other.vertex_polygon.end());
  radiosity.insert(radiosity.end(), other.radiosity.begin(), other.radiosity.end());
  if (!other.vertex_side.empty() || !vertex_side.empty()) {
    vertex_side.resize(std::size_t(base));
    for (std::size_t v = 0; v < other.vertex_count(); ++v) vertex_side.push_back(other.side_of(v));
  }
  for (const auto& t : other.triangles) triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
  triangle_polygon.insert(triangle_polygon.end(), other.triangle_polygon.begin(),
                          other.triangle_polygon.end());
}

}  // namespace penumbra
