#include "scene/scene.h"

#include <bit>
#include <cstdint>
#include <limits>
#include <numeric>
#include <unordered_map>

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
  closed_bounds = closed_surfaces(*this);
}

namespace {

/// Ids for vertex positions, equal ids for bitwise equal positions (either
/// zero counting as the same).
class PositionIds {
 public:
  std::uint32_t operator()(const Vec3& v) {
    // + 0.0 makes -0 into +0: "-0.000000" and "0.000000" are one point.
    const Key k{std::bit_cast<std::uint64_t>(v.x + 0.0), std::bit_cast<std::uint64_t>(v.y + 0.0),
                std::bit_cast<std::uint64_t>(v.z + 0.0)};
    return ids_.try_emplace(k, std::uint32_t(ids_.size())).first->second;
  }

 private:
  struct Key {
    std::uint64_t x, y, z;
    bool operator==(const Key&) const = default;
  };
  struct Hash {
    std::size_t operator()(const Key& k) const { return k.x * 0x9e3779b97f4a7c15ull ^ k.y * 0xc2b2ae3d27d4eb4full ^ k.z; }
  };
  std::unordered_map<Key, std::uint32_t, Hash> ids_;
};

std::uint64_t edge_key(std::uint32_t a, std::uint32_t b) { return std::uint64_t(a) << 32 | b; }

/// Union-find over polygons, with path halving.
std::size_t root(std::vector<std::size_t>& parent, std::size_t i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}

}  // namespace

std::vector<Bounds3> closed_surfaces(const Scene& scene) {
  const std::size_t n = scene.polygons.size();
  PositionIds ids;
  std::vector<std::vector<std::uint32_t>> loops(n);
  std::unordered_map<std::uint64_t, std::int64_t> owner;  // directed edge -> its polygon, -1 when run twice
  for (std::size_t p = 0; p < n; ++p) {
    for (const Vec3& v : scene.polygons[p].vertices) loops[p].push_back(ids(v));
    for (std::size_t k = 0, m = loops[p].size(); k < m; ++k) {
      const auto [it, fresh] = owner.try_emplace(edge_key(loops[p][k], loops[p][(k + 1) % m]), std::int64_t(p));
      if (!fresh) it->second = -1;
    }
  }
  std::vector<std::size_t> parent(n);
  std::iota(parent.begin(), parent.end(), std::size_t(0));
  std::vector<bool> open(n, false);
  for (std::size_t p = 0; p < n; ++p)
    for (std::size_t k = 0, m = loops[p].size(); k < m; ++k) {
      const std::uint32_t a = loops[p][k], b = loops[p][(k + 1) % m];
      const auto twin = owner.find(edge_key(b, a));
      if (a == b || owner.at(edge_key(a, b)) < 0 || twin == owner.end() || twin->second < 0) {
        open[p] = true;
        continue;
      }
      parent[root(parent, p)] = root(parent, std::size_t(twin->second));
    }
  std::vector<Bounds3> bounds(n);
  for (std::size_t p = 0; p < n; ++p) {
    const std::size_t r = root(parent, p);
    open[r] = open[r] || open[p];
    bounds[r].extend(scene.polygons[p].bounds);
  }
  std::vector<Bounds3> closed(n);
  for (std::size_t p = 0; p < n; ++p)
    if (!open[root(parent, p)]) closed[p] = bounds[root(parent, p)];
  return closed;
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
