// The one visibility estimate of the solvers: what fraction of the exchange
// between two surfaces gets through, from shadow rays between sample points.
#pragma once

#include <algorithm>

#include "geometry/vec.h"
#include "util/random.h"
#include "visibility/visibility.h"

namespace penumbra {

/// A sample point with its surface normal, for surfaces whose normal varies
/// from sample to sample (a cluster of polygons).
struct SurfacePoint {
  Vec3 p, n;
};
inline SurfacePoint with_normal(const Vec3& p, const Vec3& n) { return {p, n}; }
inline SurfacePoint with_normal(const SurfacePoint& s, const Vec3&) { return s; }

/// Kernel-weighted visibility (the estimator of Wallace, Elmquist & Haines
/// 1989's ray-cast form factors, normalised): `samples` rays between points
/// drawn by sample_a(rng) on a surface with normal na and sample_b(rng) on
/// one with normal nb (drawn in that order, a then b, per ray; a sampler
/// that returns a SurfacePoint gives its own normal instead), each
/// weighted by the point-to-point form-factor kernel cos(a) cos(b) / r^2.
/// A ray between close points, which carry most of the exchange, counts
/// more than one between far corners: an unweighted fraction darkens contact
/// regions, where the close pairs see each other. 1 when no sample pair
/// faces each other (the factor is then about 0 anyway).
template <class SampleA, class SampleB>
double weighted_visibility(const Visibility& vis, SampleA&& sample_a, const Vec3& na, SampleB&& sample_b,
                           const Vec3& nb, int samples, Rng& rng) {
  double seen = 0, total = 0;
  for (int s = 0; s < std::max(1, samples); ++s) {
    const SurfacePoint a = with_normal(sample_a(rng), na);
    const SurfacePoint b = with_normal(sample_b(rng), nb);
    const Vec3 d = b.p - a.p;
    const double r2 = dot(d, d);
    const double w = r2 > 0 ? std::max(0.0, dot(a.n, d)) * std::max(0.0, -dot(b.n, d)) / (r2 * r2) : 0.0;
    if (!(w > 0)) continue;
    total += w;
    if (!vis.occluded(a.p, b.p)) seen += w;
  }
  return total > 0 ? seen / total : 1.0;
}

}  // namespace penumbra
