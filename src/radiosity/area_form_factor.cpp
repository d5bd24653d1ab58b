// Area-to-area factors by integrating the exact point factor (Lambert's
// contour formula; Baum, Rushmeier & Winget 1989 integrate it the same way,
// at sample points of the receiving element) over the emitting polygon:
//
//   F_{1->2} = 1/A_1  int_{A_1} F_{dA_1 -> A_2} dA_1       (Heckbert's thesis)
//
// The point factor is analytic on `from` except where a point of `from` sees an
// edge of `to` edge-on: on a shared edge or where `to` crosses `from`'s plane
// its derivative is singular (logarithmically). Fixed Gauss rules converge
// slowly there, so the triangles of `from` are refined adaptively, always the
// one with the largest error estimate first (globally adaptive quadrature,
// as in QUADPACK's QAG): the refinement grades itself geometrically towards the
// singular line and stays coarse where the integrand is smooth.
#include "radiosity/area_form_factor.h"

#include <array>
#include <cmath>
#include <limits>
#include <queue>

#include "geometry/polygon.h"
#include "radiosity/form_factor.h"

namespace penumbra {

GaussRule gauss_legendre_01(int n) {
  GaussRule rule;
  if (n < 1) return rule;
  rule.nodes.resize(std::size_t(n));
  rule.weights.resize(std::size_t(n));
  constexpr double kPi = 3.14159265358979323846;
  // P_n(x) and P_n'(x) by the three-term recurrence.
  auto legendre = [n](double x, double& dp) {
    double p0 = 1, p1 = x;
    for (int k = 2; k <= n; ++k) {
      const double p2 = ((2 * k - 1) * x * p1 - (k - 1) * p0) / k;
      p0 = p1;
      p1 = p2;
    }
    dp = n * (x * p1 - p0) / (x * x - 1);
    return p1;
  };
  for (int i = 0; i < n; ++i) {
    // Newton's method from Tricomi's approximation of the (i+1)-th largest
    // root; it converges quadratically, so stopping once the step is at
    // rounding level (2 ulps of |x| <= 1) leaves the root exact to rounding.
    double x = std::cos(kPi * (i + 0.75) / (n + 0.5)), dp = 0;
    for (int it = 0; it < 100; ++it) {
      const double dx = legendre(x, dp) / dp;
      x -= dx;
      if (std::abs(dx) <= 2 * std::numeric_limits<double>::epsilon()) break;
    }
    legendre(x, dp);
    const double w = 2 / ((1 - x * x) * dp * dp);
    // Map [-1, 1] to [0, 1]: nodes ascending, weights halved.
    rule.nodes[std::size_t(n - 1 - i)] = 0.5 * (x + 1);
    rule.weights[std::size_t(n - 1 - i)] = 0.5 * w;
  }
  return rule;
}

namespace {

struct Tri {
  Vec3 a, b, c;
  double area() const { return 0.5 * length(cross(b - a, c - a)); }
  /// Midpoint subdivision into four similar triangles.
  std::array<Tri, 4> split() const {
    const Vec3 ab = lerp(a, b, 0.5), bc = lerp(b, c, 0.5), ca = lerp(c, a, 0.5);
    return {{{a, ab, ca}, {ab, b, bc}, {ca, bc, c}, {ab, bc, ca}}};
  }
};

class Integrand {
 public:
  Integrand(const Vec3& n, std::span<const Vec3> to, const GaussRule& rule) : n_(n), to_(to), rule_(rule) {}

  /// integral over t of F(x -> to) dA: Gauss–Legendre on the unit square pulled
  /// back by the collapsed (Duffy) map x(u, v) = a + u (b - a) + u v (c - b),
  /// whose Jacobian is 2 A u.
  double over(const Tri& t) {
    const std::size_t q = rule_.nodes.size();
    double sum = 0;
    for (std::size_t i = 0; i < q; ++i) {
      const double u = rule_.nodes[i];
      double row = 0;
      for (std::size_t j = 0; j < q; ++j) {
        const double v = rule_.nodes[j];
        const Vec3 x = t.a + (t.b - t.a) * u + (t.c - t.b) * (u * v);
        row += rule_.weights[j] * point_polygon_form_factor(x, n_, to_);
      }
      sum += rule_.weights[i] * u * row;
    }
    evaluations += (long long)(q * q);
    return 2 * t.area() * sum;
  }

  long long evaluations = 0;

 private:
  Vec3 n_;
  std::span<const Vec3> to_;
  const GaussRule& rule_;
};

/// A leaf of the subdivision: its rule value, its children's (the finer
/// estimate, which is the one used) and their difference (the error estimate).
struct Region {
  Tri tri;
  std::array<double, 4> child{};
  double fine = 0, error = 0;
};

Region make_region(const Tri& t, double coarse, Integrand& f) {
  Region r{t, {}, 0, 0};
  const std::array<Tri, 4> kids = t.split();
  for (std::size_t i = 0; i < 4; ++i) {
    r.child[i] = f.over(kids[i]);
    r.fine += r.child[i];
  }
  r.error = std::abs(r.fine - coarse);
  return r;
}

/// The regions of the polygon's ear-clip triangles; `area` gets its area.
std::vector<Region> root_regions(std::span<const Vec3> from, Integrand& f, double& area) {
  std::vector<Region> regions;
  area = 0;
  for (const auto& [i, j, k] : triangulate_polygon(from)) {
    const Tri t{from[std::size_t(i)], from[std::size_t(j)], from[std::size_t(k)]};
    area += t.area();
    regions.push_back(make_region(t, f.over(t), f));
  }
  return regions;
}

/// Splits the region of largest error estimate into four, worst first,
/// until the summed estimate is below the relative target or at rounding
/// level (a factor of 0, nothing in front, has no relative error to reach,
/// and sums of order-1 point factors over the area carry ~ulps of it), or
/// the triangle budget is spent. Returns the leaves.
int refine_regions(std::vector<Region>& regions, Integrand& f, const AreaQuadrature& quadrature, double area) {
  auto by_error = [&](std::size_t x, std::size_t y) { return regions[x].error < regions[y].error; };
  std::priority_queue<std::size_t, std::vector<std::size_t>, decltype(by_error)> queue(by_error);
  double total = 0, error = 0;
  for (std::size_t i = 0; i < regions.size(); ++i) {
    queue.push(i);
    total += regions[i].fine;
    error += regions[i].error;
  }
  const double floor = 64 * std::numeric_limits<double>::epsilon() * area;
  int leaves = int(regions.size());
  while (leaves + 3 <= quadrature.max_triangles && error > quadrature.tolerance * std::abs(total) + floor) {
    const std::size_t top = queue.top();
    queue.pop();
    const Region parent = regions[top];
    total -= parent.fine;
    error -= parent.error;
    const std::array<Tri, 4> kids = parent.tri.split();
    for (std::size_t c = 0; c < 4; ++c) {
      Region r = make_region(kids[c], parent.child[c], f);
      total += r.fine;
      error += r.error;
      if (c == 0) {
        regions[top] = r;  // reuse the parent's slot
        queue.push(top);
      } else {
        regions.push_back(r);
        queue.push(regions.size() - 1);
      }
    }
    leaves += 3;
  }
  return leaves;
}

}  // namespace

AreaFormFactor area_form_factor(std::span<const Vec3> from, std::span<const Vec3> to,
                                const AreaQuadrature& quadrature) {
  AreaFormFactor out;
  if (from.size() < 3 || to.size() < 3 || quadrature.order < 1) return out;
  const Vec3 n = normalize(newell_normal(from));
  if (length2(n) == 0) return out;
  const GaussRule rule = gauss_legendre_01(quadrature.order);
  Integrand f(n, to, rule);
  double area = 0;
  std::vector<Region> regions = root_regions(from, f, area);
  if (area <= 0) return out;
  out.triangles = refine_regions(regions, f, quadrature, area);
  // The refinement keeps running sums; the result is summed again so that
  // cancellation over many updates does not leak into it.
  double total = 0, error = 0;
  for (const Region& r : regions) {
    total += r.fine;
    error += r.error;
  }
  out.factor = total / area;
  out.error = error / area;
  out.evaluations = f.evaluations;
  return out;
}

double polygon_to_polygon_form_factor(std::span<const Vec3> from, std::span<const Vec3> to, int order) {
  AreaQuadrature q;
  q.order = order;
  return area_form_factor(from, to, q).factor;
}

}  // namespace penumbra
