// OBJ + MTL loading and validation (DESIGN.md §3).
#pragma once

#include <string>
#include <vector>

#include "scene/scene.h"

namespace penumbra {

struct LoadOptions {
  /// Faces whose deviation from planarity exceeds the scene's planarity
  /// tolerance but stays below this fraction of the face's own size are split
  /// into planar triangles with a warning; beyond it they are an error.
  double max_nonplanar_fraction = 0.02;
};

/// Loads an OBJ (and the MTL files it names) into planar polygons. Throws
/// InputError ("FILE:LINE: what is wrong") on: a missing OBJ or MTL, an
/// unknown material, NaN/Inf coordinates, a face with fewer than 3 distinct
/// vertices, a non-planar face beyond tolerance, Kd outside [0, 1), negative
/// or non-finite Ke. Zero-area faces are skipped with a warning; slightly
/// non-planar ones are split into triangles with a warning. Warnings go to
/// the log and to `warnings` when given.
Scene load_obj(const std::string& path, const LoadOptions& options = {},
               std::vector<std::string>* warnings = nullptr);

}  // namespace penumbra
