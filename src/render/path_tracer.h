// The reference: an unbiased path tracer for diffuse scenes on the same
// polygons (next-event estimation on the lights, cosine-weighted bounces,
// Russian roulette), seeded per pixel so it is deterministic. Independent
// truth for the full radiosity solution.
#pragma once

#include <cstdint>
#include <memory>

#include "io/image.h"
#include "render/camera.h"
#include "util/random.h"

namespace penumbra {

struct Scene;

struct PathTracerOptions {
  int spp = 256;
  int max_depth = 64;       // hard cap; Russian roulette ends paths long before
  int roulette_depth = 3;   // bounces before Russian roulette starts
  std::uint64_t seed = 7;
};

/// The path tracer itself: the radiance arriving along one ray, from one
/// path (an unbiased estimate). Tests use it for the radiance leaving a
/// surface point (B / pi), by a ray aimed at the point.
class PathTracer {
 public:
  PathTracer(const Scene& scene, const Visibility& scene_bvh, const PathTracerOptions& options);
  ~PathTracer();
  PathTracer(const PathTracer&) = delete;
  PathTracer& operator=(const PathTracer&) = delete;
  RgbD radiance(const Ray& ray, Rng& rng) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

Image path_trace(const Scene& scene, const Visibility& scene_bvh, const PinholeCamera& camera,
                 const PathTracerOptions& options);

}  // namespace penumbra
