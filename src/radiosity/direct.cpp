#include <tbb/parallel_for.h>

#include "geometry/mesh.h"
#include "radiosity/form_factor.h"
#include "radiosity/shaft.h"
#include "radiosity/solver.h"
#include "scene/scene.h"
#include "util/log.h"
#include "util/random.h"
#include "visibility/visibility.h"

namespace penumbra {

std::vector<RgbD> direct_irradiance(const Scene& scene, const Mesh& mesh, const Visibility& vis,
                                    const PairTable& pairs, const DirectOptions& options) {
  std::vector<RgbD> h(mesh.vertex_count());
  Progress progress("direct light", mesh.vertex_count());
  tbb::parallel_for(std::size_t(0), mesh.vertex_count(), [&](std::size_t v) {
    const int receiver = mesh.vertex_polygon[v];
    const Vec3& p = mesh.positions[v];
    const Vec3& n = scene.polygons[std::size_t(receiver)].normal;
    RgbD sum;
    for (int l : scene.lights) {
      const PairClass c = pairs(l, receiver);
      if (c == PairClass::culled || c == PairClass::umbra) continue;
      const ScenePolygon& light = scene.polygons[std::size_t(l)];
      const double f = c == PairClass::unoccluded
                           ? point_front_form_factor(p, n, light.vertices, light.normal)
                           : point_light_factor(p, n, light, vis, options.light_samples,
                                                hash_ids(v, std::uint64_t(l), 0xd1ec7));
      sum += scene.material_of(l).emitted_radiosity() * f;
    }
    h[v] = sum;
    progress.advance();
  });
  progress.done();
  return h;
}

}  // namespace penumbra
