// Shared helpers for the test suites: scenes built in code, temp folders,
// running the penumbra executable.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <array>
#include <map>

#include "geometry/mesh.h"
#include "scene/scene.h"

#ifndef PENUMBRA_SOURCE_DIR
#define PENUMBRA_SOURCE_DIR "."
#endif
#ifndef PENUMBRA_EXE
#define PENUMBRA_EXE "penumbra"
#endif

namespace penumbra::test {

inline std::string source_path(const std::string& rel) { return std::string(PENUMBRA_SOURCE_DIR) + "/" + rel; }

/// A fresh, empty folder under the system temp dir, removed at destruction.
class TempDir {
 public:
  TempDir() {
    static std::mt19937_64 rng(std::random_device{}());
    path_ = std::filesystem::temp_directory_path() / ("penumbra-test-" + std::to_string(rng()));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(file(name), std::ios::binary) << text;
    return file(name);
  }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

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

/// Edges of a triangulation used by one triangle only (by vertex index, so a
/// D0 edge, whose two sides have their own vertex copies, is one on each side).
inline std::vector<std::array<int, 2>> open_edges(const Mesh& mesh) {
  std::map<std::pair<int, int>, int> count;
  for (const auto& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) {
      const int a = t[std::size_t(k)], b = t[std::size_t((k + 1) % 3)];
      ++count[{std::min(a, b), std::max(a, b)}];
    }
  std::vector<std::array<int, 2>> out;
  for (const auto& [e, c] : count)
    if (c == 1) out.push_back({e.first, e.second});
  return out;
}

struct RunResult {
  int exit_code = -1;
  std::string out, err;
};

/// Runs the penumbra executable with `args` (shell-quoted by the caller).
inline RunResult run_penumbra(const std::string& args, const TempDir& dir) {
  const std::string out = dir.file("stdout.txt"), err = dir.file("stderr.txt");
  const std::string cmd = std::string("'") + PENUMBRA_EXE + "' " + args + " >'" + out + "' 2>'" + err + "'";
  const int status = std::system(cmd.c_str());
  RunResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  auto slurp = [](const std::string& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

}  // namespace penumbra::test
