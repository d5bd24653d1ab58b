// The reference: an unbiased path tracer for diffuse scenes on the same
// polygons (next-event estimation on the lights, cosine-weighted bounces,
// Russian roulette), seeded per pixel so it is deterministic. Independent
// truth for the full radiosity solution.
#pragma once

#include <cstdint>

#include "io/image.h"
#include "render/camera.h"

namespace penumbra {

struct Scene;

struct PathTracerOptions {
  int spp = 256;
  int max_depth = 64;       // hard cap; Russian roulette ends paths long before
  int roulette_depth = 3;   // bounces before Russian roulette starts
  std::uint64_t seed = 7;
};

Image path_trace(const Scene& scene, const Visibility& scene_bvh, const PinholeCamera& camera,
                 const PathTracerOptions& options);

}  // namespace penumbra
