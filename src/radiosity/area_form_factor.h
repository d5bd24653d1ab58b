// Area-averaged polygon-to-polygon form factors: the exact point factor
// (form_factor.h) integrated over the emitting polygon by Gauss–Legendre
// quadrature on its triangles, with adaptive subdivision where the integrand is
// not smooth (polygons that touch or cross each other's planes).
#pragma once

#include <span>
#include <vector>

#include "geometry/vec.h"

namespace penumbra {

struct AreaQuadrature {
  int order = 4;              // Gauss–Legendre points per direction on each triangle
  double tolerance = 1e-9;    // target error of the factor, relative to it
  int max_triangles = 16384;  // subdivision budget; <= the base triangle count: none
};

struct AreaFormFactor {
  double factor = 0;
  double error = 0;           // estimated absolute error of `factor`
  int triangles = 0;          // leaves of the subdivision
  long long evaluations = 0;  // point factors computed
};

/// F_{from -> to} = (1 / A_from) * integral over `from` of
/// point_polygon_form_factor(x, n_from, to) dA, n_from the right-hand normal of
/// `from` (so only `from`'s front hemisphere counts; `to` counts from both
/// sides). Zero when `from` has no area.
AreaFormFactor area_form_factor(std::span<const Vec3> from, std::span<const Vec3> to,
                                const AreaQuadrature& quadrature = {});

/// The same with the default tolerance and budget and `order` points per direction.
double polygon_to_polygon_form_factor(std::span<const Vec3> from, std::span<const Vec3> to, int order);

/// Gauss–Legendre rule with n points on [0, 1] (weights sum to 1).
struct GaussRule {
  std::vector<double> nodes, weights;
};
GaussRule gauss_legendre_01(int n);

}  // namespace penumbra
