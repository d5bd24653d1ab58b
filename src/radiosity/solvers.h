// Internal to src/radiosity: the solvers behind solve_radiosity (solver.h),
// which is the only way in from outside.
#pragma once

#include "radiosity/solver.h"

namespace penumbra {

/// Progressive shooting or Gauss-Seidel gathering on the display mesh's
/// triangles (dense.cpp).
SolveResult solve_dense(const Scene& scene, Mesh& mesh, const Visibility& vis, const PairTable& pairs,
                        const std::vector<RgbD>& direct_vertex, const SolverOptions& options);

/// Hierarchical radiosity with its own solution elements (hierarchical.cpp).
SolveResult solve_hierarchical(const Scene& scene, Mesh& mesh, const Visibility& vis, const PairTable& pairs,
                               const std::vector<RgbD>& direct_vertex, const SolverOptions& options);

}  // namespace penumbra
