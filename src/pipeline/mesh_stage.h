// Internal to penumbra_pipeline: the meshing stage of run_mesh_stage, with
// its error-driven refinement and the vertex budget (mesh_stage.cpp).
#pragma once

#include "pipeline/pipeline.h"

namespace penumbra {

/// Meshes lit.scene by options (discontinuity with refinement, or uniform),
/// to --vertices and --mesh-tolerance when given; fills lit.mesh, max_edge,
/// mesh_method, the adaptive and discontinuity figures. Exact direct light
/// computed on the way is left in `cache`. Returns the direct irradiance at
/// the final mesh's vertices when it was computed here (the discontinuity
/// mesh's swaps need it), else nothing.
std::vector<RgbD> build_mesh(const Visibility& vis, const PairTable& pairs, const DirectOptions& dopt,
                             const MeshCommandOptions& options, DirectCache& cache, LitScene& lit);

}  // namespace penumbra
