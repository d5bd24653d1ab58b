// Reconstruction error of a lit mesh against exact direct light (the
// accuracy-versus-time study's measure; `penumbra error`). At seeded random points
// spread by area over the receivers, the lit mesh's vertex radiosity is
// interpolated linearly over the triangle holding each point and compared
// with B_exact = E + rho * H_direct, H_direct by exact backprojection as the
// mesh stage computes it at vertices. Meaningful for direct-only lit meshes
// (`penumbra mesh --bounces 0`): the reference has no indirect light.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "geometry/mesh.h"
#include "scene/scene.h"

namespace penumbra {

struct EvaluateOptions {
  std::size_t points = 20000;
  std::uint64_t seed = 1;
  /// Sample only the receivers that some light can reach directly (a light
  /// pair not culled): the walls behind the light, which a direct-only mesh
  /// holds at exactly E, then neither dilute the RMS nor the point count.
  bool direct_only = false;
};

/// |B_mesh - B_exact| over a set of points and the three channels; l1, l2 and
/// max are relative to the mean exact B over all points and channels.
struct ErrorFigures {
  std::size_t points = 0;
  double l1 = 0;   // mean |error| / mean B_exact (sum |a - b| / sum |b| when the set is all points)
  double l2 = 0;   // RMS error / mean B_exact
  double max = 0;  // largest |error| / mean B_exact
  double mean_abs = 0, rms = 0, max_abs = 0;  // the same in W/m^2
};

struct Evaluation {
  std::size_t requested = 0;
  std::size_t receivers = 0;  // polygons sampled
  double receiver_area = 0;   // their total area
  double mean_exact = 0;      // mean exact B over all points and channels, W/m^2
  ErrorFigures overall;
  /// Points where some light is partly visible (backprojection class 1: the
  /// visible part of the light differs from both none and all of it by more
  /// than a band of the scene's length tolerance along the light's boundary).
  ErrorFigures penumbra;
  /// Points the lit mesh's triangles miss (float gaps of at most 1e-6 of a
  /// triangle's size are not misses); they are left out of the figures.
  std::size_t unlocated = 0;
  /// Vertices with light beyond E on receivers no light reaches directly:
  /// the lit mesh holds indirect light, which the exact reference has not.
  std::size_t indirect_vertices = 0;
  /// Where the largest error is (the first point to reach it), to look at.
  struct Worst {
    Vec3 position;
    int face = -1;  // OBJ face
    RgbD mesh, exact;
  } worst;
  double seconds = 0;
};

/// Measures `lit` (as read by read_ply: triangle_polygon = OBJ face index)
/// against the exact direct light of `scene`. Throws InputError naming
/// `lit_path` when the lit mesh does not fit the scene (a face index out of
/// range, triangles off their face's plane, a receiver face not covered).
Evaluation evaluate_lit_mesh(const Scene& scene, const Mesh& lit, const std::string& lit_path,
                             const EvaluateOptions& options);

/// The evaluation as JSON, written atomically.
void write_evaluation(const std::string& path, const Evaluation& e, const std::string& scene_path,
                      const std::string& lit_path, const EvaluateOptions& options);

/// One line for stdout.
std::string evaluation_summary(const Evaluation& e);

}  // namespace penumbra
