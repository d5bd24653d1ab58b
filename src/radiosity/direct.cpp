#include "radiosity/direct.h"

#include <tbb/parallel_for.h>

#include "geometry/mesh.h"
#include "radiosity/form_factor.h"
#include "visibility/shaft.h"
#include "scene/scene.h"
#include "util/log.h"
#include "util/random.h"
#include "visibility/visibility.h"

namespace penumbra {

RgbD direct_at(const Scene& scene, const Vec3& p, int receiver, const Visibility& vis,
               const PairTable& pairs, const DirectOptions& options, std::uint64_t seed, bool* penumbra) {
  const Vec3& n = scene.polygons[std::size_t(receiver)].normal;
  RgbD sum;
  for (int l : scene.lights) {
    const PairClass c = pairs(l, receiver);
    if (c == PairClass::culled) continue;
    const ScenePolygon& light = scene.polygons[std::size_t(l)];
    double f;
    if (c == PairClass::unoccluded)
      f = point_front_form_factor(p, n, light.vertices, light.normal);
    else if (options.partial_factor) {
      const VisibleLight visible = options.partial_factor(p, n, l, receiver);
      f = visible.factor;
      if (penumbra && visible.visibility_class == 1) *penumbra = true;
    } else
      f = point_light_factor(p, n, light, vis, options.light_samples, hash_ids(seed, std::uint64_t(l), 0xd1ec7));
    sum += scene.material_of(l).emitted_radiosity() * f;
  }
  return sum;
}

std::vector<RgbD> direct_irradiance(const Scene& scene, const Mesh& mesh, const Visibility& vis,
                                    const PairTable& pairs, const DirectOptions& options) {
  std::vector<RgbD> h(mesh.vertex_count());
  const double side = SceneTolerances::of(scene).side_offset;
  Progress progress("direct light", mesh.vertex_count());
  tbb::parallel_for(std::size_t(0), mesh.vertex_count(), [&](std::size_t v) {
    const int receiver = mesh.vertex_polygon[v];
    // A vertex copy on a D0 edge is evaluated a hair inside its own side.
    const Vec3 p = mesh.positions[v] + mesh.side_of(v) * side;
    h[v] = direct_at(scene, p, receiver, vis, pairs, options, v);
    progress.advance();
  });
  progress.done();
  return h;
}

}  // namespace penumbra
