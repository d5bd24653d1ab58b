// Direct light: the irradiance each light gives a point, exact for pairs
// nothing can block (Lambert's contour formula), and for pairs something may
// block either exact (a visible-part-of-the-light hook, which the meshing
// module provides by backprojection) or estimated by stratified shadow rays.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <unordered_map>
#include <vector>

#include "geometry/color.h"
#include "geometry/vec.h"

namespace penumbra {

struct Scene;
struct Mesh;
class Visibility;
class PairTable;

/// The factor from a point to the part of a light it sees, and how much of
/// the light that is.
struct VisibleLight {
  /// Form factor from (p, n) to the visible region (front side only).
  double factor = 0;
  /// 0: the light is fully hidden, 1: partly visible, 2: fully visible.
  int visibility_class = 2;
};

struct DirectOptions {
  /// Stratified shadow rays per (vertex, light) when the pair may be occluded.
  int light_samples = 64;
  /// When set, the visible part of the light for a partial (light, receiver)
  /// pair at point p with normal n, used instead of ray sampling
  /// (exact_direct_options in meshing/backprojection.h sets it).
  std::function<VisibleLight(const Vec3& p, const Vec3& n, int light, int receiver)> partial_factor;
};

/// Irradiance H (W/m^2) from every light at a point p on `receiver` (p is
/// evaluated as it is: pass a point inside the polygon or on its side of a
/// D0 edge). `seed` drives the sampled mode only. `penumbra`, when given, is
/// set where the partial_factor hook reports some light partly visible.
RgbD direct_at(const Scene& scene, const Vec3& p, int receiver, const Visibility& vis,
               const PairTable& pairs, const DirectOptions& options, std::uint64_t seed,
               bool* penumbra = nullptr);

/// Exact direct irradiance already computed, by (receiver, point, bit for
/// bit): the adaptive passes evaluate the light at triangle centroids that
/// become vertices of the next pass, and most vertices survive a pass where
/// they are. Used only for exact direct light (the hook set), whose value is
/// a function of the point alone.
class DirectCache {
 public:
  const RgbD* find(int receiver, const Vec3& p) const;
  void insert(int receiver, const Vec3& p, const RgbD& h);
  std::size_t size() const { return map_.size(); }

 private:
  struct Key {
    int receiver;
    Vec3 p;
    bool operator==(const Key& o) const { return receiver == o.receiver && p.x == o.p.x && p.y == o.p.y && p.z == o.p.z; }
  };
  struct Hash {
    std::size_t operator()(const Key& k) const;
  };
  std::unordered_map<Key, RgbD, Hash> map_;
};

/// One point at which to evaluate direct light.
struct DirectQuery {
  Vec3 p;
  int receiver = -1;
  std::uint64_t seed = 0;  // sampled mode only
};

/// direct_at for every query, in parallel, with progress under `stage`;
/// results found in `cache` (when given and the light is exact) are reused
/// and new ones added.
std::vector<RgbD> direct_at_all(const Scene& scene, std::span<const DirectQuery> queries, const Visibility& vis,
                                const PairTable& pairs, const DirectOptions& options, DirectCache* cache,
                                const char* stage);

/// Irradiance H (W/m^2) at every mesh vertex from every light: exact analytic
/// factor for unoccluded pairs, the hook or stratified rays for partial
/// ones, nothing for culled ones. Vertex copies on D0 edges are evaluated
/// the scene's side offset inside their own side.
std::vector<RgbD> direct_irradiance(const Scene& scene, const Mesh& mesh, const Visibility& vis,
                                    const PairTable& pairs, const DirectOptions& options,
                                    DirectCache* cache = nullptr, const char* stage = "direct light");

}  // namespace penumbra
