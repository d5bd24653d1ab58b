// OBJ + MTL loading and validation (conventions: README.md, section 'File formats').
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
/// InputError ("FILE:LINE: what is wrong") on: a missing or unreadable OBJ or
/// MTL (a folder included), a NUL byte, a number with an exponent of more
/// than 9 digits, an unknown material, NaN/Inf or malformed coordinates,
/// coordinates beyond 1e12 in magnitude, malformed face indices, a face with
/// fewer than 3 distinct vertices or more than 255, a non-planar face beyond
/// tolerance, Kd outside [0, 1), negative, non-finite or beyond-float Ke. The
/// `vw` and `t` extensions are ignored. Zero-area faces are skipped with a warning; slightly
/// non-planar ones are split into triangles with a warning. Warnings go to
/// the log and to `warnings` when given.
Scene load_obj(const std::string& path, const LoadOptions& options = {},
               std::vector<std::string>* warnings = nullptr);

}  // namespace penumbra
