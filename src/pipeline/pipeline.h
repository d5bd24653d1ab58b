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
#include "geometry/polygon.h"
#include "io/image.h"
#include "meshing/mesher.h"
#include "radiosity/direct.h"
#include "radiosity/solver.h"
#include "render/renderer.h"
#include "scene/camera.h"
#include "scene/scene.h"
#include "visibility/shaft.h"
#include "visibility/visibility.h"

namespace penumbra {

enum class MeshMethod { uniform, discontinuity };

enum class DirectMethod { exact, sampled };

struct MeshCommandOptions {
  MeshMethod mesh = MeshMethod::discontinuity;
  double max_edge = 0;  // <= 0: default_max_edge(scene)
  /// exact: backprojection (visible part of the light, exact polygon
  /// difference) for partial pairs; sampled: stratified shadow rays.
  DirectMethod direct_method = DirectMethod::exact;
  DirectOptions direct;
  SolverOptions solver;
  bool trim_events = true;
  /// --eee: trace the EEE surfaces (two occluder edges and a light edge) as
  /// polylines too. Off by default: on two overlapping occluders they lower
  /// the penumbra error at equal vertex counts nowhere (see the README).
  bool eee_events = false;
  /// Adaptive refinement of the discontinuity mesh on lit receivers
  /// (--adaptive N, default 2; 0 turns it off): up to this many passes insert
  /// the centroid of every triangle whose linear interpolation misses the
  /// exact direct light there by more than adaptive_tolerance of the
  /// receiver's brightest vertex. The traced boundaries put edges where the
  /// light jumps or kinks; these points fill the penumbra between them.
  int adaptive_passes = 2;
  double adaptive_tolerance = 0.005;
  /// --vertices N: a vertex budget over the scene (0: none). The discontinuity
  /// mesh's base takes at most half of it (its edge grows when --max-edge is
  /// not given), then passes of worst-first refinement (by area x error of
  /// the exact direct light, across all receivers) spend the rest; a
  /// uniform mesh takes the edge whose mesh comes closest below N.
  std::size_t vertex_budget = 0;
  /// --mesh-tolerance T: refine until the estimated L1 error of the
  /// interpolated direct light, relative to its mean where it falls, is at
  /// most T (0: none). With a budget too, whichever is met first ends it.
  double mesh_tolerance = 0;
};

/// The direct-light options of a run: options.direct, with the exact
/// backprojection hook when options.direct_method is exact. The hook refers
/// to `scene` and `pairs`.
DirectOptions direct_options(const MeshCommandOptions& options, const Scene& scene, const PairTable& pairs);

/// The solver options of a run on a display mesh of longest edge
/// `max_edge`: options.solver, with the hierarchical elements' size floor,
/// when not given, half of max_edge (indirect light is smooth, and the
/// display vertices gather point-wise anyway).
SolverOptions solver_options(const MeshCommandOptions& options, double max_edge);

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
  std::string direct_method;
  int adaptive_passes_run = 0;
  std::size_t adaptive_points = 0;
  /// Under --vertices or --mesh-tolerance: the final mesh's estimated L1
  /// error of direct light (MeshCommandOptions::mesh_tolerance); -1 otherwise.
  double estimated_error = -1;
  std::size_t vertex_budget = 0;  // as asked (MeshCommandOptions)
  double mesh_tolerance = 0;
  DiscontinuityStats discontinuities;  // zero for the uniform mesher
  /// Per polygon: the constrained interior mesh edges (shadow boundaries).
  std::vector<std::vector<std::array<Vec3, 2>>> boundary_edges;
  std::vector<std::vector<std::uint8_t>> boundary_edge_kinds;
  std::vector<std::string> warnings;
  /// mesh --simplify: its bound, the triangles before, the largest change
  /// relative to the bound's scale (tolerance 0: not simplified).
  struct Simplified {
    double tolerance = 0;
    std::size_t triangles_before = 0;
    double worst = 0;
  } simplified;
};

/// Loads, meshes and solves. Throws InputError / RunError.
LitScene run_mesh_stage(const std::string& scene_path, const MeshCommandOptions& options);
/// The same on a scene already in memory (tests build scenes in code).
LitScene run_mesh_stage(Scene scene, const MeshCommandOptions& options);

/// OBJ face index of each scene polygon, for the PLY `polygon` property.
std::vector<int> polygon_obj_faces(const Scene& scene);

enum class LitMeshFormat { ply, glb, gltf };
/// The lit-mesh format `path` names by its extension (.ply, .glb, .gltf, in
/// any case). Throws InputError naming the path for any other.
LitMeshFormat lit_mesh_format(const std::string& path);

/// How the lit mesh is written besides its format.
struct LitMeshOutput {
  double exposure = 0;  // <= 0: lit_mesh_exposure
  std::string unit;     // glTF: the scene's unit (m, cm, mm, km, in, ft); empty: guessed, with a warning
  std::string up;       // glTF: the scene's up axis, y or z; empty: guessed (a warning when z)
  std::optional<CameraSpec> camera;  // glTF: written as its camera when given
};

/// The automatic exposure of a lit mesh: auto_exposure of its vertices'
/// radiance B / pi (the rule `render` applies to an image's pixels).
double lit_mesh_exposure(const Mesh& mesh);

/// Writes the lit mesh atomically as PLY or glTF, by the extension of `path`.
void write_lit_mesh(const std::string& path, const LitScene& lit, const LitMeshOutput& out);

/// Reads a lit mesh written by write_lit_mesh (PLY or glTF, by extension).
Mesh read_lit_mesh(const std::string& path);

/// Dyn, Levin & Rippa's data-dependent swaps (flips.cpp): interior edges of
/// each polygon swapped where that lowers the jump of the normal derivative
/// of the interpolated `light` (one value per vertex), in each polygon's
/// frame; edges on `constraints` (per polygon, within `tol`) and borders
/// stay. Vertices are unchanged. Returns the number of swaps.
std::size_t swap_edges_for_light(Mesh& mesh, const std::vector<double>& light, const std::vector<Frame>& frames,
                                 const std::vector<std::vector<KindedSegment>>& constraints, double tol);

/// The lit mesh decimated (mesh --simplify TOL): fewer triangles, each
/// polygon's border and its D0 and D1 lines kept, and the interpolated
/// radiosity at every vertex removed within TOL of its solved value (plus 1 %
/// of the mean, so that the dark keeps no more than the light needs).
struct SimplifyResult {
  Mesh mesh;
  std::size_t triangles_before = 0, triangles_after = 0;
  double worst = 0;  // the largest change at a removed vertex, relative as the bound
};
SimplifyResult simplify_lit_mesh(const LitScene& lit, double tolerance);

/// Renders a lit mesh (from run_mesh_stage or read_ply) with `camera`; the
/// second form with its BVH built once (the frames of a walkthrough).
Image render_lit_mesh(const Mesh& mesh, const CameraSpec& camera, int spp, double* seconds = nullptr);
Image render_lit_mesh(const Mesh& mesh, const Visibility& mesh_bvh, const CameraSpec& camera, int spp);

/// render --wireframe: the mesh's element edges (grey), and, for a lit
/// scene, its shadow boundaries on top (discontinuity_colour), colours as
/// fractions of an image's bright end.
std::vector<WireEdge> wire_edges(const Mesh& mesh, const LitScene* lit);
/// Draws `edges` over an image rendered from `spec` of the mesh `bvh` holds,
/// hidden where a surface is in front, their colours scaled to the image's
/// bright end (the 99th percentile that sets its exposure).
void overlay_wireframe(Image& image, const Visibility& bvh, const CameraSpec& spec, std::span<const WireEdge> edges);

/// The frames to render: every camera of every file in `explicit_paths` (a
/// file holds one camera or a JSON list of them), in order; with none,
/// SCENE.camera.json's. width/height overridden when > 0. Throws InputError
/// when there is no camera at all.
std::vector<CameraSpec> resolve_cameras(const std::string& scene_path, const std::vector<std::string>& explicit_paths,
                                        int width, int height);

/// `explicit_path`'s camera, else SCENE.camera.json's, else none.
std::optional<CameraSpec> find_camera(const std::string& scene_path, const std::string& explicit_path);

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
/// Draws one polygon's mesh and shadow boundaries (coloured by kind) as SVG.
void write_receiver_svg(const std::string& path, const LitScene& lit, int polygon);

/// Writes the report JSON (keys: README.md, section 'File formats') atomically.
void write_report(const std::string& path, const ReportInput& input);

}  // namespace penumbra
