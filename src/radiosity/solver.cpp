#include "radiosity/solver.h"

#include "radiosity/solvers.h"
#include "util/error.h"

namespace penumbra {

SolveResult solve_radiosity(const Scene& scene, Mesh& mesh, const Visibility& vis, const PairTable& pairs,
                            const std::vector<RgbD>& direct_vertex, const SolverOptions& options) {
  switch (options.method) {
    case SolverMethod::hierarchical: return solve_hierarchical(scene, mesh, vis, pairs, direct_vertex, options);
    case SolverMethod::shooting:
    case SolverMethod::gathering: return solve_dense(scene, mesh, vis, pairs, direct_vertex, options);
  }
  throw RunError("unknown solver method");
}

}  // namespace penumbra
