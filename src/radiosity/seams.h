// Indirect irradiance across seams between coplanar polygons.
#pragma once

#include <vector>

#include "geometry/color.h"

namespace penumbra {

struct Scene;
struct Mesh;

/// Where neighbouring coplanar polygons (a tiled floor) meet, the conforming
/// mesh gives each its own copy of every seam vertex, and each copy gathers
/// its indirect light through its own polygon's elements. Irradiance is
/// continuous there (nothing separates the two sides: a D0 copy, which has a
/// side, is only averaged with copies on the same side), so the copies get
/// the mean of their estimates: no seam shows in the image.
void average_indirect_across_seams(const Scene& scene, const Mesh& mesh, std::vector<RgbD>& indirect);

}  // namespace penumbra
