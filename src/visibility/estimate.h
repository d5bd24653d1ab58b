// The one visibility estimate of the solvers: what fraction of the exchange
// between two surfaces gets through, from shadow rays between sample points.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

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
/// 1989's ray-cast form factors, normalised), for several exchanges at once:
/// each `add` draws `samples` rays between points drawn by sample_a(rng) on
/// a surface with normal na and sample_b(rng) on one with normal nb (drawn in
/// that order, a then b, per ray; a sampler that returns a SurfacePoint gives
/// its own normal instead), each weighted by the point-to-point form-factor
/// kernel cos(a) cos(b) / r^2; `trace` casts all of them together, as
/// Embree's packets. A ray between close points, which carry most of the
/// exchange, counts more than one between far corners: an unweighted
/// fraction darkens contact regions, where the close pairs see each other.
/// An estimate is 1 when no sample pair faces each other (the factor is then
/// about 0 anyway).
class VisibilityBatch {
 public:
  void clear() {
    segments_.clear();
    weights_.clear();
    owners_.clear();
    estimates_ = 0;
  }

  /// Draws one exchange's rays; returns its index for visibility().
  template <class SampleA, class SampleB>
  int add(SampleA&& sample_a, const Vec3& na, SampleB&& sample_b, const Vec3& nb, int samples, Rng& rng) {
    for (int s = 0; s < std::max(1, samples); ++s) {
      const SurfacePoint a = with_normal(sample_a(rng), na);
      const SurfacePoint b = with_normal(sample_b(rng), nb);
      const Vec3 d = b.p - a.p;
      const double r2 = dot(d, d);
      const double w = r2 > 0 ? std::max(0.0, dot(a.n, d)) * std::max(0.0, -dot(b.n, d)) / (r2 * r2) : 0.0;
      if (!(w > 0)) continue;
      segments_.push_back({a.p, b.p});
      weights_.push_back(w);
      owners_.push_back(estimates_);
    }
    return estimates_++;
  }

  /// Casts every ray drawn so far.
  void trace(const Visibility& vis) {
    blocked_.resize(segments_.size());
    vis.occluded_here(segments_, blocked_);
    seen_.assign(std::size_t(estimates_), 0.0);
    total_.assign(std::size_t(estimates_), 0.0);
    for (std::size_t i = 0; i < segments_.size(); ++i) {
      total_[std::size_t(owners_[i])] += weights_[i];
      if (!blocked_[i]) seen_[std::size_t(owners_[i])] += weights_[i];
    }
  }

  double visibility(int k) const {
    const double total = total_[std::size_t(k)];
    return total > 0 ? seen_[std::size_t(k)] / total : 1.0;
  }

 private:
  std::vector<Segment> segments_;
  std::vector<double> weights_;
  std::vector<int> owners_;
  std::vector<std::uint8_t> blocked_;
  std::vector<double> seen_, total_;
  int estimates_ = 0;
};

/// One exchange's kernel-weighted visibility (VisibilityBatch, alone).
template <class SampleA, class SampleB>
double weighted_visibility(const Visibility& vis, SampleA&& sample_a, const Vec3& na, SampleB&& sample_b,
                           const Vec3& nb, int samples, Rng& rng) {
  thread_local VisibilityBatch batch;
  batch.clear();
  batch.add(sample_a, na, sample_b, nb, samples, rng);
  batch.trace(vis);
  return batch.visibility(0);
}

}  // namespace penumbra
