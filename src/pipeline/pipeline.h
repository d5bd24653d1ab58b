// The stages strung together: scene -> mesh -> direct light -> solve -> lit
// mesh -> image. The CLI is a thin layer over these; tests and benchmarks
// call them directly.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "geometry/mesh.h"
#include "io/image.h"
#include "radiosity/shaft.h"
#include "radiosity/solver.h"
#include "scene/camera.h"
#include "scene/scene.h"
#include "visibility/visibility.h"

namespace penumbra {

enum class MeshMethod { uniform, discontinuity };

struct MeshCommandOptions {
  MeshMethod mesh = MeshMethod::uniform;
  double max_edge = 0;  // <= 0: default_max_edge(scene)
  DirectOptions direct;
  SolverOptions solver;
};

struct Timings {
  double load = 0, mesh = 0, direct = 0, solve = 0, render = 0, total = 0;
};

/// Everything `penumbra mesh` produces, and what the report says of it.
struct LitScene {
  Scene scene;
  Mesh mesh;  // with per-vertex radiosity
  SolveResult solve;
  PairTable::Counts pairs;
  Timings timings;
  std::uint64_t rays = 0;  // shadow rays of direct light and solve
  double max_edge = 0;
  std::string mesh_method;
  std::vector<std::string> warnings;
};

/// Loads, meshes and solves. Throws InputError / RunError.
LitScene run_mesh_stage(const std::string& scene_path, const MeshCommandOptions& options);
/// The same on a scene already in memory (tests build scenes in code).
LitScene run_mesh_stage(Scene scene, const MeshCommandOptions& options);

/// OBJ face index of each scene polygon, for the PLY `polygon` property.
std::vector<int> polygon_obj_faces(const Scene& scene);

/// Renders a lit mesh (from run_mesh_stage or read_ply) with `camera`.
Image render_lit_mesh(const Mesh& mesh, const CameraSpec& camera, int spp, double* seconds = nullptr);

/// The camera for a scene or lit mesh: `explicit_path`, else SCENE.camera.json
/// beside it; width/height overridden when > 0. Throws InputError when none.
CameraSpec resolve_camera(const std::string& scene_path, const std::string& explicit_path,
                          int width, int height);

struct ReportInput {
  const LitScene* lit = nullptr;  // null for a render of a PLY
  Timings timings;
  std::size_t polygons = 0, vertices = 0, elements = 0;
  std::string command, scene_path;
  int threads = 0;
};
/// Writes the report JSON of DESIGN.md §6 atomically.
void write_report(const std::string& path, const ReportInput& input);

}  // namespace penumbra
