// The exact-direct-light hook, kept out of backprojection.cpp so that the
// CGAL translation unit does not depend on the pair table.
#include "meshing/backprojection.h"
#include "visibility/shaft.h"

namespace penumbra {

DirectOptions exact_direct_options(const Scene& scene, const PairTable& pairs, DirectOptions base) {
  base.partial_factor = [&scene, &pairs](const Vec3& p, const Vec3& n, int light, int receiver) {
    return visible_light_factor(scene, p, n, light, pairs.occluders_seen_from(light, receiver, p));
  };
  return base;
}

}  // namespace penumbra
