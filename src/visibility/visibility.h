// Ray queries against triangles: the only interface to Embree. The Embree
// scene (float) is built from double geometry; every query offsets its ends
// by a bound that covers the float conversion and Embree's own error.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "geometry/vec.h"

namespace penumbra {

struct Scene;
struct Mesh;

struct Ray {
  Vec3 origin;
  Vec3 direction;  // need not be unit; t is in units of |direction|
  double tnear = 0;
  double tfar = HUGE_VAL;
};

struct Hit {
  bool hit = false;
  double t = HUGE_VAL;
  int triangle = -1;  // index into the triangle list the BVH was built from
  int id = -1;        // the caller's id of that triangle (polygon, mesh triangle, ...)
  double u = 0, v = 0;  // barycentrics: p = (1-u-v) p0 + u p1 + v p2
  Vec3 geometric_normal;  // unit, of the triangle as given (front side = CCW)
};

struct Segment {
  Vec3 a, b;
};

class Visibility {
 public:
  /// BVH over triangles (index triples into `positions`); `ids[k]` is returned in Hit::id.
  Visibility(std::span<const Vec3> positions, std::span<const std::array<int, 3>> triangles,
             std::span<const int> ids);
  ~Visibility();
  Visibility(const Visibility&) = delete;
  Visibility& operator=(const Visibility&) = delete;

  /// True when something blocks the open segment between a and b. Both ends are
  /// moved inwards by the error bound, so surfaces that a or b lie on do not count.
  bool occluded(const Vec3& a, const Vec3& b) const;
  /// Many segments at once, in parallel; out[k] = 1 when segment k is blocked.
  void occluded(std::span<const Segment> segments, std::span<std::uint8_t> out) const;
  /// Many segments at once in the calling thread, traced as Embree's packets
  /// (a stream, reordered for coherence): the same answers as one at a time,
  /// for the few dozen to few thousand queries of one estimate.
  void occluded_here(std::span<const Segment> segments, std::span<std::uint8_t> out) const;
  Hit intersect(const Ray& ray) const;

  /// Absolute distance below which a ray end is treated as on a surface:
  /// float rounding of the BVH's coordinates plus Embree's intersection error.
  double epsilon() const { return epsilon_; }
  std::uint64_t rays_cast() const;
  std::size_t triangle_count() const { return triangle_count_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  double epsilon_ = 0;
  Vec3 origin_;  // the centre of the geometry's bounds: Embree's float copy is relative to it
  std::size_t triangle_count_ = 0;
  /// Per-thread ray counters on their own cache lines: one shared atomic
  /// costs more than the ray itself when two threads hammer it.
  struct alignas(64) Counter {
    std::atomic<std::uint64_t> n{0};
  };
  static constexpr std::size_t kCounters = 64;
  mutable std::array<Counter, kCounters> rays_{};
  void count_rays(std::size_t n) const;
};

/// BVH over a scene's polygons (each triangulated); Hit::id is the polygon index.
std::unique_ptr<Visibility> build_scene_visibility(const Scene& scene);
/// BVH over a mesh's triangles; Hit::id is the triangle index.
std::unique_ptr<Visibility> build_mesh_visibility(const Mesh& mesh);

}  // namespace penumbra
