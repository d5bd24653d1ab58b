#include "radiosity/direct.h"

#include <bit>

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

const RgbD* DirectCache::find(int receiver, const Vec3& p) const {
  const auto it = map_.find({receiver, p});
  return it == map_.end() ? nullptr : &it->second;
}

void DirectCache::insert(int receiver, const Vec3& p, const RgbD& h) { map_.emplace(Key{receiver, p}, h); }

std::size_t DirectCache::Hash::operator()(const Key& k) const {
  return std::size_t(hash_ids(std::bit_cast<std::uint64_t>(k.p.x), std::bit_cast<std::uint64_t>(k.p.y),
                              std::bit_cast<std::uint64_t>(k.p.z) ^ std::uint64_t(k.receiver)));
}

std::vector<RgbD> direct_at_all(const Scene& scene, std::span<const DirectQuery> queries, const Visibility& vis,
                                const PairTable& pairs, const DirectOptions& options, DirectCache* cache,
                                const char* stage) {
  if (!options.partial_factor) cache = nullptr;  // sampled values depend on their seeds
  std::vector<RgbD> h(queries.size());
  std::vector<std::uint8_t> fresh(queries.size(), 0);
  Progress progress(stage, queries.size());
  tbb::parallel_for(std::size_t(0), queries.size(), [&](std::size_t i) {
    const DirectQuery& q = queries[i];
    const RgbD* known = cache ? cache->find(q.receiver, q.p) : nullptr;
    fresh[i] = !known;
    h[i] = known ? *known : direct_at(scene, q.p, q.receiver, vis, pairs, options, q.seed);
    progress.advance();
  });
  progress.done();
  if (cache)  // serial, after the parallel reads
    for (std::size_t i = 0; i < queries.size(); ++i)
      if (fresh[i]) cache->insert(queries[i].receiver, queries[i].p, h[i]);
  return h;
}

std::vector<RgbD> direct_irradiance(const Scene& scene, const Mesh& mesh, const Visibility& vis,
                                    const PairTable& pairs, const DirectOptions& options, DirectCache* cache,
                                    const char* stage) {
  const double side = SceneTolerances::of(scene).side_offset;
  std::vector<DirectQuery> queries(mesh.vertex_count());
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v)  // a D0 vertex copy: a hair inside its own side
    queries[v] = {mesh.positions[v] + mesh.side_of(v) * side, mesh.vertex_polygon[v], v};
  return direct_at_all(scene, queries, vis, pairs, options, cache, stage);
}

}  // namespace penumbra
