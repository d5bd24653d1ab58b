// Exact point-to-polygon form factors (Lambert's contour formula; Baum, Rushmeier
// & Winget 1989; Heckbert 1992) and the visibility-weighted factor to a light.
#pragma once

#include <cstdint>
#include <span>

#include "geometry/vec.h"

namespace penumbra {

class Visibility;
struct ScenePolygon;

/// Form factor from a differential area at `p` with unit normal `n` to the
/// polygon `poly` (any orientation: both of its sides count). The polygon is
/// first clipped to the half-space in front of the differential area, so the
/// result is exact for polygons that straddle its plane. Never NaN: at a point
/// on the polygon's boundary or plane it returns the limit for the given
/// normal (0.5 at an edge midpoint seen from a perpendicular wall).
double point_polygon_form_factor(const Vec3& p, const Vec3& n, std::span<const Vec3> poly);

/// Like point_polygon_form_factor, but only for the polygon's front side
/// (its right-hand normal `poly_normal`): 0 when p is behind it. This is the
/// factor to a light, which emits on its front side only.
double point_front_form_factor(const Vec3& p, const Vec3& n, std::span<const Vec3> poly,
                               const Vec3& poly_normal);

/// Visibility-weighted form factor from (p, n) to a polygonal light: the exact
/// unoccluded factor times the kernel-weighted fraction of `samples` stratified
/// points on the light that `vis` sees from p. `seed` makes the jitter
/// deterministic per query (derive it from ids, never from threads).
double point_light_factor(const Vec3& p, const Vec3& n, const ScenePolygon& light,
                          const Visibility& vis, int samples, std::uint64_t seed);

}  // namespace penumbra
