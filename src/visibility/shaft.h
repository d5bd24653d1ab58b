// Which polygon pairs need shadow work: back-face culling and shaft culling
// (Haines & Wallace 1991, "Shaft culling for efficient ray-cast radiosity").
#pragma once

#include <cstdint>
#include <vector>

#include "geometry/box_tree.h"
#include "geometry/polygon.h"

namespace penumbra {

struct Scene;

enum class PairClass : std::uint8_t {
  culled,      // back-facing or out of reach: no energy is exchanged
  unoccluded,  // nothing can block it: exact factor, no shadow rays
  partial,     // some polygon lies in the shaft: shadow work needed
};

/// The convex hull of two polygons as a set of planes, each keeping the hull
/// on its non-negative side; plus the hull's bounding box.
struct Shaft {
  std::vector<Plane> planes;
  Bounds3 box;
  /// True when the box `b` lies wholly outside one plane, touching it at
  /// most (within tol): it cannot meet the shaft's interior.
  bool excludes(const Bounds3& b, double tol) const;
  /// True when every vertex of the polygon is outside one plane or on it
  /// (within tol). A polygon that only touches the shaft's boundary, like a
  /// wall meeting the floor at their shared edge, blocks no ray inside it.
  bool excludes(std::span<const Vec3> poly, double tol) const;
};

Shaft make_shaft(std::span<const Vec3> a, std::span<const Vec3> b, double tol);

/// Culled when the receiver lies wholly behind the source's plane or the
/// source wholly behind the receiver's plane (both emit and receive on the
/// front side only), within `tol`.
bool pair_faces_away(const Scene& scene, int source, int receiver, double tol);

/// The scene's polygons' bounding boxes in a BoxTree (item = polygon index).
BoxTree polygon_box_tree(const Scene& scene);

/// Classifies one (source, receiver) polygon pair. Fills `occluders` (when
/// given) with the polygons that may block it, in increasing order; the
/// candidates come from `polygons` (polygon_box_tree of the scene), so the
/// cost grows with the polygons near the shaft, not with the scene.
PairClass classify_pair(const Scene& scene, const BoxTree& polygons, int source, int receiver,
                        std::vector<int>* occluders = nullptr);
/// The same with a tree built for the call (for one-off questions).
PairClass classify_pair(const Scene& scene, int source, int receiver, std::vector<int>* occluders = nullptr);

/// Classes of every polygon pair, computed once; source-major.
class PairTable {
 public:
  /// Computes all pairs when the scene has at most `max_polygons` polygons;
  /// beyond that, pairs not involving a light are classified lazily as
  /// "partial" when they do not face away (rays are then always cast).
  explicit PairTable(const Scene& scene, std::size_t max_polygons = 128);
  PairClass operator()(int source, int receiver) const;
  /// The polygons that may block a partial pair; null when not known (a
  /// non-light source beyond the table's size), in which case anything may
  /// block it. Never null for a light: light rows are always computed.
  const std::vector<int>* occluders(int source, int receiver) const;
  struct Counts {
    /// umbra: partial pairs whose receiver proves wholly hidden after meshing
    /// (counted by the pipeline; classification never yields it).
    std::size_t total = 0, culled = 0, unoccluded = 0, partial = 0, umbra = 0;
  };
  /// Counts over the (light, receiver) pairs, as the report wants them.
  Counts light_pair_counts() const;

  /// Element-level culling inside a pair that may be occluded: every segment
  /// from a point within r_a of `a` (on the receiver) to a point within r_b
  /// of `b` (on the source) stays inside the capsule of radius `radius` =
  /// r_a + r_b around the segment ab, so a polygon whose bounding box, grown
  /// by that radius, misses the segment cannot block any of them. The
  /// candidates are the pair's occluders where known, else every polygon but
  /// the two (found in the polygon tree). source < 0: a source of several
  /// polygons (a cluster), whose own polygons may block too.
  bool capsule_may_block(int source, int receiver, const Vec3& a, const Vec3& b, double radius) const;

  /// The occluders of the partial pair (light, receiver) that may block some
  /// segment from p to the light: those meeting the convex hull of p and the
  /// light (Haines & Wallace's shaft, from a point), in increasing order.
  /// Exact direct light at p needs no others.
  std::vector<int> occluders_seen_from(int light, int receiver, const Vec3& p) const;

  /// Per polygon, whether some pair it takes part in (either way round) may
  /// be occluded; every polygon when the table holds light rows only.
  std::vector<bool> polygons_in_partial_pairs() const;

  /// The polygons' bounding-box tree the table was built with.
  const BoxTree& polygon_tree() const { return tree_; }

 private:
  const Scene* scene_;
  BoxTree tree_;
  std::size_t n_;
  bool full_;
  std::vector<PairClass> table_;  // n*n when full_, else lights x n
  std::vector<std::vector<int>> occluders_;  // same layout, filled for partial pairs
  std::vector<int> light_row_;    // polygon -> row in table_ when !full_, -1 otherwise
};

}  // namespace penumbra
