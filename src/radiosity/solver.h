// Direct light at the mesh vertices and the radiosity solve on its elements.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "geometry/color.h"

namespace penumbra {

struct Scene;
struct Mesh;
class Visibility;
class PairTable;

struct Vec3;

struct DirectOptions {
  /// Stratified shadow rays per (vertex, light) when the pair may be occluded.
  int light_samples = 64;
  /// When set, the factor for a partial (light, receiver) pair at point p with
  /// normal n, used instead of ray sampling (exact backprojection).
  std::function<double(const Vec3& p, const Vec3& n, int light, int receiver)> partial_factor;
};

/// Irradiance H (W/m^2) from every light at a point p on `receiver` (p is
/// evaluated as it is: pass a point inside the polygon or on its side of a
/// D0 edge). `seed` drives the sampled mode only.
RgbD direct_at(const Scene& scene, const Vec3& p, int receiver, const Visibility& vis,
               const PairTable& pairs, const DirectOptions& options, std::uint64_t seed);

/// Irradiance H (W/m^2) at every mesh vertex from every light: exact analytic
/// factor for unoccluded pairs, visibility-weighted by stratified rays for
/// partial ones, nothing for culled ones.
std::vector<RgbD> direct_irradiance(const Scene& scene, const Mesh& mesh, const Visibility& vis,
                                    const PairTable& pairs, const DirectOptions& options);

enum class SolverMethod { shooting, gathering, hierarchical };

struct SolverOptions {
  SolverMethod method = SolverMethod::hierarchical;
  /// Stop when unshot (shooting) or the last sweep's change (gathering), as
  /// power, falls below this fraction of the emitted power.
  double tolerance = 1e-3;
  /// >= 0: exactly this many indirect bounces (Jacobi sweeps); -1: converge.
  int bounces = -1;
  /// Shadow rays per element pair that may be occluded.
  int visibility_samples = 4;
  /// Largest form-factor matrix kept in memory; beyond it factors are
  /// recomputed per shot.
  std::size_t max_matrix_bytes = std::size_t(1) << 30;
  /// Add the ambient term of Cohen et al. 1988 for the unshot remainder.
  bool ambient = true;
  /// Hierarchical radiosity: a link is refined while the power it carries
  /// exceeds this fraction of all power reflected from direct light.
  double link_epsilon = 5e-6;
  /// Hierarchical radiosity: elements stop splitting below this edge length
  /// (scene units; <= 0: a 64th of the scene's size).
  double min_element_edge = 0;
  /// Hierarchical radiosity: refine-and-solve rounds (HSA91's BF refinement
  /// uses the latest radiosities).
  int refine_rounds = 2;
};

struct SolveResult {
  std::string method;
  int iterations = 0;
  double residual = 0;     // unshot or last-change power / emitted power
  RgbD emitted;            // W (power), per channel
  RgbD absorbed;           // W
  RgbD escaped;            // W: power leaving surfaces that lands on none
  std::uint64_t rays = 0;  // shadow rays cast by the solve
  std::size_t elements = 0;
  bool matrix_stored = false;
  std::size_t links = 0;  // hierarchical: links of the final hierarchy
  std::size_t nodes = 0;  // hierarchical: elements of every level
};

/// Solves for radiosity on the mesh's triangles (constant elements, point
/// collocation at centroids with exact point-to-triangle factors), direct
/// light taken from `direct_vertex` (H at vertices) and never re-shot. Writes
/// per-vertex B = E + rho (H_direct + H_indirect) into mesh.radiosity, the
/// indirect part interpolated from the elements around each vertex.
SolveResult solve_radiosity(const Scene& scene, Mesh& mesh, const Visibility& vis,
                            const PairTable& pairs, const std::vector<RgbD>& direct_vertex,
                            const SolverOptions& options);

/// Hierarchical radiosity (Hanrahan, Salzman & Aupperle 1991) for the
/// indirect light: a bisection tree over each polygon's triangles, links
/// refined by the power they carry (BF refinement) with visibility from
/// shadow rays, Jacobi gathering with push-pull. The display vertices of
/// `mesh` (which need not match the hierarchy) gather from the links of the
/// element they lie in and its ancestors with exact point factors, so corners
/// and contact regions get the point-wise indirect light, not an element
/// average. Direct light stays exact at the vertices (`direct_vertex`); what
/// each element reflects is the integral of its linear interpolation over
/// the display mesh, whose edges follow the shadow boundaries.
SolveResult solve_hierarchical(const Scene& scene, Mesh& mesh, const Visibility& vis,
                               const PairTable& pairs, const std::vector<RgbD>& direct_vertex,
                               const SolverOptions& options);

}  // namespace penumbra
