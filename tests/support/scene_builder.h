// Scenes built in code: polygons from vertex lists, boxes, horizontal quads,
// tessellated spheres, moved or scaled copies, random unit vectors.
#pragma once

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "scene/scene.h"
#include "util/random.h"

namespace penumbra::test {

/// Builds a scene from polygons given as vertex lists; `materials` by index.
class SceneBuilder {
 public:
  int material(const std::string& name, Rgb kd, Rgb ke = {}) {
    scene_.materials.push_back({name, kd, ke});
    return int(scene_.materials.size()) - 1;
  }
  SceneBuilder& polygon(std::vector<Vec3> v, int material) {
    ScenePolygon p;
    p.vertices = std::move(v);
    p.material = material;
    p.obj_face = int(scene_.polygons.size());
    p.update_geometry();
    scene_.polygons.push_back(std::move(p));
    return *this;
  }
  /// Axis-aligned quad given by its four corners in order.
  SceneBuilder& quad(Vec3 a, Vec3 b, Vec3 c, Vec3 d, int material) { return polygon({a, b, c, d}, material); }
  /// A closed axis-aligned box with outward normals (or inward when `inward`).
  SceneBuilder& box(Vec3 lo, Vec3 hi, int material, bool inward = false, bool bottom = true) {
    const Vec3 p[8] = {{lo.x, lo.y, lo.z}, {hi.x, lo.y, lo.z}, {hi.x, hi.y, lo.z}, {lo.x, hi.y, lo.z},
                       {lo.x, lo.y, hi.z}, {hi.x, lo.y, hi.z}, {hi.x, hi.y, hi.z}, {lo.x, hi.y, hi.z}};
    const int f[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4}, {2, 3, 7, 6}, {1, 2, 6, 5}, {0, 4, 7, 3}};
    for (int k = 0; k < 6; ++k) {
      if (!bottom && k == 2) continue;  // face y = lo.y
      std::vector<Vec3> v{p[f[k][0]], p[f[k][1]], p[f[k][2]], p[f[k][3]]};
      if (inward) std::reverse(v.begin(), v.end());
      polygon(v, material);
    }
    return *this;
  }
  Scene build() {
    scene_.path = "<test scene>";
    scene_.obj_face_count = int(scene_.polygons.size());
    scene_.finalize();
    return scene_;
  }

 private:
  Scene scene_;
};

/// Horizontal quad [x0, x1] x [z0, z1] at height y, facing up or down.
inline std::vector<Vec3> horizontal(double x0, double x1, double z0, double z1, double y, bool up) {
  std::vector<Vec3> v{{x0, y, z0}, {x0, y, z1}, {x1, y, z1}, {x1, y, z0}};  // normal +y
  if (!up) std::reverse(v.begin(), v.end());
  return v;
}

/// Every vertex mapped by x -> x * scale + offset (normals, areas and bounds
/// recomputed).
inline Scene transformed(Scene s, double scale, const Vec3& offset) {
  for (auto& p : s.polygons) {
    for (Vec3& v : p.vertices) v = v * scale + offset;
    p.update_geometry();
  }
  s.finalize();
  return s;
}

/// A closed UV sphere (centre c, radius r, z the polar axis) as outward
/// triangles: rings x segments quads, the polar ones as single triangles.
/// The seam and the poles share their points exactly, as a file's indices
/// would make them (so the surface is closed, closed_surfaces).
inline std::vector<std::vector<Vec3>> uv_sphere(const Vec3& c, double r, int rings, int segments) {
  auto at = [&](int i, int j) {
    if (i == 0 || i == rings) return c + Vec3{0, 0, i == 0 ? r : -r};
    const double th = kPi * i / rings, ph = 2 * kPi * (j % segments) / segments;
    return c + Vec3{std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th)} * r;
  };
  std::vector<std::vector<Vec3>> out;
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      if (i > 0) out.push_back({at(i, j), at(i + 1, j), at(i, j + 1)});
      if (i + 1 < rings) out.push_back({at(i, j + 1), at(i + 1, j), at(i + 1, j + 1)});
    }
  return out;
}

/// A uniformly distributed unit vector (Archimedes: z uniform in [-1, 1]).
inline Vec3 random_unit(Rng& rng) {
  const double z = 2 * rng.uniform() - 1, phi = 2 * kPi * rng.uniform();
  const double r = std::sqrt(1 - z * z);
  return {r * std::cos(phi), r * std::sin(phi), z};
}

}  // namespace penumbra::test
