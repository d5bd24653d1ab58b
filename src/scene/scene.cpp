#include "scene/scene.h"

#include <limits>

namespace penumbra {

void ScenePolygon::update_geometry() {
  const Vec3 nn = newell_normal(vertices);
  area = 0.5 * length(nn);
  normal = normalize(nn);
  centroid = polygon_centroid(vertices);
  plane = Plane::through(centroid, normal);
  bounds = {};
  for (const Vec3& p : vertices) bounds.extend(p);
}

void Scene::finalize(std::vector<std::string>* warnings) {
  bounds = {};
  for (const ScenePolygon& p : polygons) bounds.extend(p.bounds);
  // For every scene, however built; the tolerances it uses come from the
  // bounds.
  remove_covered_parts(*this, warnings);
  lights.clear();
  for (std::size_t i = 0; i < polygons.size(); ++i)
    if (material_of(int(i)).emissive()) lights.push_back(int(i));
}

SceneTolerances SceneTolerances::of(const Scene& scene) {
  // Coordinates carry a relative rounding error of one ulp each; geometry
  // derived from them (normals, plane offsets) a few ulps of the largest
  // coordinate. 2^-30 of the scene (about 1e-9) is far above that and far
  // below any feature a scene means to have.
  const double eps = std::numeric_limits<double>::epsilon();
  const double magnitude = std::max(scene.bounds.max_abs(), scene.size());
  SceneTolerances t;
  t.length = std::max(scene.size() * 0x1p-30, 64 * eps * magnitude);
  // Planarity: 1e-6 of the scene's size; OBJ files are written with 6
  // significant digits at best, so anything flatter is planar within what the
  // file can say.
  t.planarity = std::max(scene.size() * 1e-6, t.length);
  t.coincident = std::max(t.length, scene.size() * 1e-7);
  t.side_offset = 1e-7 * scene.size();
  return t;
}

}  // namespace penumbra
