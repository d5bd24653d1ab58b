// Exact point-to-polygon form factors (Lambert's contour formula; Baum, Rushmeier
// & Winget 1989; Heckbert 1992) and the visibility-weighted factor to a light.
#pragma once

#include <array>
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

/// Form factor from (p, n) to the front side of a triangle far from p: the
/// differential kernel cos cos' / (pi r^2) integrated by Radon's 7-point
/// rule of degree 5 (Radon 1948; Stroud 1971, T2:5-1). Its relative error
/// falls as (R / d)^6 for a triangle whose corners are within R of its
/// centroid, at distance d: at most 7e-5 at 4 R over random orientations,
/// where the exact contour integral costs several times more. Nearer, use
/// point_front_form_factor.
double far_triangle_form_factor(const Vec3& p, const Vec3& n, const std::array<Vec3, 3>& tri, const Vec3& tri_normal);

/// A factor from (p, n) to the front side of a triangle, and its first
/// moment about the triangle's centroid c: the integral over the triangle of
/// (y - c) cos cos' / (pi r^2) dy. A radiosity that is linear over the
/// triangle, R(y) = R_c + g . (y - c), sends p the irradiance
/// F R_c + g . moment.
struct FactorMoment {
  double factor = 0;
  Vec3 moment;
};

/// Both by Radon's rule, as far_triangle_form_factor (the same factor); the
/// moment is within 1e-3 of F R at 2 radii and 1e-4 from 4 radii out, R the
/// triangle's radius.
FactorMoment triangle_factor_moment(const Vec3& p, const Vec3& n, const std::array<Vec3, 3>& tri,
                                    const Vec3& tri_normal);

/// Visibility-weighted form factor from (p, n) to a polygonal light: the exact
/// unoccluded factor times the kernel-weighted fraction of `samples` stratified
/// points on the light that `vis` sees from p. `seed` makes the jitter
/// deterministic per query (derive it from ids, never from threads).
double point_light_factor(const Vec3& p, const Vec3& n, const ScenePolygon& light,
                          const Visibility& vis, int samples, std::uint64_t seed);

}  // namespace penumbra
