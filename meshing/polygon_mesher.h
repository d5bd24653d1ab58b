// Meshing every polygon with its constraints, conforming across shared
// edges. Meshing-internal (the uniform and discontinuity meshers share it).
#pragma once

#include <vector>

#include "geometry/mesh.h"
#include "meshing/cdt.h"
#include "meshing/conforming.h"
#include "meshing/mesher.h"

namespace penumbra {

struct Scene;

/// Tolerance for "this point lies on that edge" when conforming: the
/// scene's `coincident` tolerance (OBJ files write 6-7 significant digits).
double conforming_tolerance(const Scene& scene);

/// Smallest shadow feature the discontinuity mesher resolves: trace ends
/// closer than this are welded and shorter edges collapsed. 1e-5 of the
/// scene is far below a pixel of any view of it, yet far above the rounding
/// of traces computed in double (and of their trimming by bisection).
double feature_tolerance(const Scene& scene);

/// Meshes each polygon p with constraints[p] (may be empty), refining to
/// options.max_edge; points the refinement puts on a boundary go to every
/// polygon sharing that edge, which is meshed again, until all agree.
/// `edges` (when given) receives each polygon's constrained interior edges.
Mesh mesh_polygons(const Scene& scene, ConformingBoundary& cb,
                   const std::vector<std::vector<KindedSegment>>& constraints,
                   const MeshingOptions& options, MeshingStats* stats,
                   std::vector<std::vector<KindedSegment>>* edges = nullptr);

}  // namespace penumbra
