// Exact direct light by backprojection (Drettakis & Fiume 1994; Stewart &
// Ghali 1994): the visible part of a light from a point is the light polygon
// minus the central projections of the occluders onto its plane, computed
// with exact polygon differences (CGAL EPECK) in backprojection.cpp.
#pragma once

#include <span>

#include "geometry/vec.h"
#include "radiosity/direct.h"

namespace penumbra {

struct Scene;
class PairTable;

/// The exact factor from (p, n) to the part of `light` that p sees past
/// `occluders`, and its visibility class.
VisibleLight visible_light_factor(const Scene& scene, const Vec3& p, const Vec3& n, int light,
                                  std::span<const int> occluders);

/// `base` with its partial-pair hook set to visible_light_factor over the
/// pair's candidate occluders: exact direct light for every pair. The hook
/// refers to `scene` and `pairs`, which must outlive the options.
DirectOptions exact_direct_options(const Scene& scene, const PairTable& pairs, DirectOptions base = {});

}  // namespace penumbra
