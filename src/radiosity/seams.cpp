#include "radiosity/seams.h"

#include <algorithm>
#include <cstdint>
#include <numeric>
#include <tuple>

#include "geometry/mesh.h"
#include "scene/scene.h"

namespace penumbra {

void average_indirect_across_seams(const Scene& scene, const Mesh& mesh, std::vector<RgbD>& indirect) {
  const std::size_t n = mesh.vertex_count();
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t(0));
  auto key = [&](std::size_t v) {
    const Vec3& p = mesh.positions[v];
    const Vec3 s = mesh.side_of(v);
    return std::make_tuple(p.x, p.y, p.z, s.x, s.y, s.z);
  };
  // Seam copies are bitwise equal (the conforming mesher shares points).
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return key(a) < key(b) || (key(a) == key(b) && a < b);
  });
  std::vector<std::size_t> group;
  for (std::size_t i = 0; i < n;) {
    std::size_t j = i + 1;
    while (j < n && key(order[j]) == key(order[i])) ++j;
    // Within one position and side, copies on parallel polygons facing the
    // same way (coplanar neighbours) form one seam point.
    for (std::size_t a = i; a < j; ++a) {
      const std::size_t va = order[a];
      if (va == SIZE_MAX) continue;
      const Vec3& na = scene.polygons[std::size_t(mesh.vertex_polygon[va])].normal;
      group.assign(1, va);
      for (std::size_t b = a + 1; b < j; ++b) {
        const std::size_t vb = order[b];
        if (vb == SIZE_MAX) continue;
        const Vec3& nb = scene.polygons[std::size_t(mesh.vertex_polygon[vb])].normal;
        if (mesh.vertex_polygon[vb] != mesh.vertex_polygon[va] && dot(na, nb) > 1 - 1e-12) {
          group.push_back(vb);
          order[b] = SIZE_MAX;
        }
      }
      if (group.size() < 2) continue;
      RgbD mean;
      for (std::size_t v : group) mean += indirect[v];
      mean = mean / double(group.size());
      for (std::size_t v : group) indirect[v] = mean;
    }
    i = j;
  }
}

}  // namespace penumbra
