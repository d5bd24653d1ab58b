// The radiosity solve: indirect light on top of the exact direct light.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "geometry/color.h"

namespace penumbra {

struct Scene;
struct Mesh;
class Visibility;
class PairTable;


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
  std::size_t cluster_links = 0;  // hierarchical: of those, links from clusters
  std::size_t clusters = 0;       // hierarchical: nodes of the volume hierarchy
  std::size_t nodes = 0;  // hierarchical: elements of every level
  /// hierarchical: display vertices whose indirect light was interpolated
  /// within their solution element instead of gathered at each
  std::size_t interpolated_vertices = 0;
};

/// The one entry point of the solve: the indirect light on top of the exact
/// direct light at the vertices (`direct_vertex`, H in W/m^2, never shot
/// again), by options.method; writes per-vertex B = E + rho (H_direct +
/// H_indirect) into mesh.radiosity.
///  - hierarchical (default): hierarchical radiosity (Hanrahan, Salzman &
///    Aupperle 1991) on bisection trees over each polygon, its own solution
///    elements, the display vertices gathering point-wise from its links;
///  - shooting: progressive refinement with the ambient term (Cohen, Chen,
///    Wallace & Greenberg 1988) on the display mesh's triangles as constant
///    elements, point collocation at their centroids, a dense factor matrix;
///  - gathering: Gauss-Seidel (Cohen & Greenberg 1985) on the same matrix.
/// options.bounces >= 0 runs exactly that many bounces (Jacobi) whatever the
/// method. Throws RunError for a non-finite result.
SolveResult solve_radiosity(const Scene& scene, Mesh& mesh, const Visibility& vis, const PairTable& pairs,
                            const std::vector<RgbD>& direct_vertex, const SolverOptions& options);

}  // namespace penumbra
