// The dense radiosity solves (shooting, gathering) on constant triangle elements.
//
// Discretisation: point collocation at element centroids. The factor from
// element i to element j is the exact point-to-triangle factor from i's
// centroid (Lambert's formula) times the visible fraction of j seen from
// there; rows then sum to exactly 1 in a closed, unoccluded enclosure, which
// is what makes the furnace test exact. Direct light is computed exactly at
// the vertices elsewhere and is never shot again here: the solve carries only
// reflected radiosity R = B - E (Cohen, Chen, Wallace & Greenberg 1988 for
// progressive refinement; Cohen & Greenberg 1985 for Gauss-Seidel).
#include "radiosity/solvers.h"

#include <algorithm>
#include <cmath>

#include <tbb/parallel_for.h>

#include "geometry/mesh.h"
#include "radiosity/form_factor.h"
#include "radiosity/seams.h"
#include "visibility/shaft.h"
#include "scene/scene.h"
#include "util/error.h"
#include "util/log.h"
#include "util/random.h"
#include "visibility/estimate.h"
#include "visibility/visibility.h"

namespace penumbra {
namespace {

struct Elements {
  std::vector<Vec3> centroid, normal;
  std::vector<std::array<Vec3, 3>> corners;
  std::vector<double> area, radius;  // radius: farthest corner from the centroid
  std::vector<int> polygon;
  std::vector<RgbD> rho, emitted, direct;  // direct: irradiance H_d (mean of the vertices)
  std::size_t size() const { return area.size(); }
};

Elements make_elements(const Scene& scene, const Mesh& mesh, const std::vector<RgbD>& hv) {
  Elements e;
  const std::size_t n = mesh.triangle_count();
  e.centroid.resize(n); e.normal.resize(n); e.corners.resize(n); e.area.resize(n); e.radius.resize(n);
  e.polygon.resize(n); e.rho.resize(n); e.emitted.resize(n); e.direct.resize(n);
  for (std::size_t t = 0; t < n; ++t) {
    const auto& f = mesh.triangles[t];
    e.corners[t] = {mesh.positions[std::size_t(f[0])], mesh.positions[std::size_t(f[1])],
                    mesh.positions[std::size_t(f[2])]};
    e.centroid[t] = mesh.triangle_centroid(t);
    e.area[t] = mesh.triangle_area(t);
    for (const Vec3& c : e.corners[t]) e.radius[t] = std::max(e.radius[t], distance(c, e.centroid[t]));
    e.polygon[t] = mesh.triangle_polygon[t];
    // The polygon's normal, not the triangle's: they agree to rounding, and
    // all elements of a polygon then share one exact plane.
    e.normal[t] = scene.polygons[std::size_t(e.polygon[t])].normal;
    const Material& m = scene.material_of(e.polygon[t]);
    e.rho[t] = to_double(m.reflectance);
    e.emitted[t] = m.emitted_radiosity();
    // Linear H over the triangle: its mean is the mean of the corner values.
    e.direct[t] = (hv[std::size_t(f[0])] + hv[std::size_t(f[1])] + hv[std::size_t(f[2])]) / 3.0;
  }
  return e;
}

/// Factor from element i (at its centroid) to element j, visibility included.
class FactorEvaluator {
 public:
  FactorEvaluator(const Elements& e, const Visibility& vis, const PairTable& pairs, int samples)
      : e_(e), vis_(vis), pairs_(pairs), samples_(std::max(1, samples)) {}

  double operator()(std::size_t i, std::size_t j) const {
    const int pi = e_.polygon[i], pj = e_.polygon[j];
    if (pi == pj) return 0.0;  // planar polygons do not see themselves
    const PairClass c = pairs_(pj, pi);
    if (c == PairClass::culled) return 0.0;
    const auto& tri = e_.corners[j];
    const double f = point_front_form_factor(e_.centroid[i], e_.normal[i], tri, e_.normal[j]);
    if (f <= 0 || c == PairClass::unoccluded) return f;
    if (!pairs_.capsule_may_block(pj, pi, e_.centroid[i], e_.centroid[j], e_.radius[j]))
      return f;
    return f * visible_fraction(i, j);
  }

 private:
  /// Kernel-weighted fraction of `samples_` stratified points on triangle j
  /// that i's centroid sees (the one estimate every solver uses).
  double visible_fraction(std::size_t i, std::size_t j) const {
    Rng rng(hash_ids(i, j, 0x5010e));
    const auto& t = e_.corners[j];
    const int side = int(std::ceil(std::sqrt(double(samples_))));
    int k = 0;
    auto stratified = [&](Rng& r) {  // a jittered square sample folded onto the triangle
      const int a = k / side, b = k % side;
      ++k;
      double u = (a + r.uniform()) / side, v = (b + r.uniform()) / side;
      if (u + v > 1) { u = 1 - u; v = 1 - v; }
      return t[0] + (t[1] - t[0]) * u + (t[2] - t[0]) * v;
    };
    return weighted_visibility(
        vis_, [&](Rng&) { return e_.centroid[i]; }, e_.normal[i], stratified, e_.normal[j], samples_, rng);
  }

  const Elements& e_;
  const Visibility& vis_;
  const PairTable& pairs_;
  int samples_;
};

/// The factors, stored (source-major: column j is contiguous) when they fit
/// the memory budget, else evaluated per use.
class FactorMatrix {
 public:
  FactorMatrix(const FactorEvaluator& eval, std::size_t n, bool store) : eval_(eval), n_(n) {
    row_sum_.assign(n, 0.0);
    if (!store) return;
    m_.resize(n * n);
    Progress progress("form factors", n);
    tbb::parallel_for(std::size_t(0), n, [&](std::size_t j) {
      for (std::size_t i = 0; i < n; ++i) m_[j * n + i] = float(eval_(i, j));
      progress.advance();
    });
    progress.done();
    for (std::size_t j = 0; j < n; ++j)
      for (std::size_t i = 0; i < n; ++i) row_sum_[i] += double(m_[j * n + i]);
  }
  bool stored() const { return !m_.empty(); }
  /// Column j: the factor from every element i to j.
  void column(std::size_t j, std::vector<double>& out) const {
    out.resize(n_);
    if (stored()) {
      for (std::size_t i = 0; i < n_; ++i) out[i] = m_[j * n_ + i];
      return;
    }
    tbb::parallel_for(std::size_t(0), n_, [&](std::size_t i) { out[i] = eval_(i, j); });
  }
  double at(std::size_t i, std::size_t j) const { return stored() ? double(m_[j * n_ + i]) : eval_(i, j); }
  /// Sum over j of F(i -> j): the fraction of what leaves i that lands anywhere.
  const std::vector<double>& row_sums() const { return row_sum_; }

 private:
  const FactorEvaluator& eval_;
  std::size_t n_;
  std::vector<float> m_;
  std::vector<double> row_sum_;
};

double power(const RgbD& radiosity, double area) { return radiosity.mean() * area; }

struct State {
  std::vector<RgbD> reflected;  // R_i = B_i - E_i
  std::vector<RgbD> indirect;   // H_i gathered from other elements
  std::vector<RgbD> unshot;     // shooting only
  RgbD ambient;                 // display ambient irradiance
};

/// Progressive refinement: shoot the element with the most unshot power.
int solve_shooting(const Elements& e, const FactorMatrix& fm, double stop_power, State& s,
                   double& residual_power) {
  const std::size_t n = e.size();
  std::vector<double> col;
  int shots = 0;
  for (;;) {
    std::size_t j = 0;
    double best = -1, total = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const double p = power(s.unshot[k], e.area[k]);
      total += p;
      if (p > best) { best = p; j = k; }
    }
    residual_power = total;
    if (total <= stop_power || best <= 0) break;
    const RgbD shoot = s.unshot[j];
    s.unshot[j] = {};
    fm.column(j, col);
    for (std::size_t i = 0; i < n; ++i) {
      if (col[i] == 0) continue;
      const RgbD dh = shoot * col[i];
      const RgbD dr = e.rho[i] * dh;
      s.indirect[i] += dh;
      s.reflected[i] += dr;
      s.unshot[i] += dr;
    }
    ++shots;
  }
  return shots;
}

/// Gauss-Seidel gathering sweeps until a sweep changes less than stop_power.
int solve_gathering(const Elements& e, const FactorMatrix& fm, double stop_power, int max_sweeps,
                    State& s, double& residual_power) {
  const std::size_t n = e.size();
  int sweeps = 0;
  residual_power = HUGE_VAL;
  while (sweeps < max_sweeps && residual_power > stop_power) {
    double change = 0;
    for (std::size_t i = 0; i < n; ++i) {
      RgbD h;
      for (std::size_t j = 0; j < n; ++j) {
        const double f = fm.at(i, j);
        if (f != 0) h += s.reflected[j] * f;
      }
      const RgbD r = e.rho[i] * (e.direct[i] + h);
      change += power(RgbD(std::abs(r.r - s.reflected[i].r), std::abs(r.g - s.reflected[i].g),
                           std::abs(r.b - s.reflected[i].b)), e.area[i]);
      s.indirect[i] = h;
      s.reflected[i] = r;
    }
    residual_power = change;
    ++sweeps;
  }
  return sweeps;
}

/// Exactly `bounces` Jacobi sweeps: bounce k carries light reflected k times.
void solve_bounces(const Elements& e, const FactorMatrix& fm, int bounces, State& s) {
  const std::size_t n = e.size();
  std::vector<RgbD> last = s.reflected;  // bounce 0: rho * H_direct
  std::vector<double> col;
  for (int b = 0; b < bounces; ++b) {
    // Once every bounce has died out (underflowed to 0) the rest add nothing.
    if (std::all_of(last.begin(), last.end(), [](const RgbD& x) { return x.is_black(); })) break;
    std::vector<RgbD> h(n);
    for (std::size_t j = 0; j < n; ++j) {
      if (last[j].is_black()) continue;
      fm.column(j, col);
      for (std::size_t i = 0; i < n; ++i)
        if (col[i] != 0) h[i] += last[j] * col[i];
    }
    for (std::size_t i = 0; i < n; ++i) {
      s.indirect[i] += h[i];
      last[i] = e.rho[i] * h[i];
      s.reflected[i] += last[i];
    }
  }
}

/// Cohen et al. 1988's ambient term: the unshot power spread evenly, with the
/// geometric series of its interreflection at the mean reflectance. Cohen's
/// term assumes a closed room; in an open scene only the fraction `closure`
/// of what leaves a surface lands on another (the area-weighted mean row sum
/// of the factors), so both the first landing and every further bounce are
/// scaled by it (without this, an open scene stopped at --tolerance 0.1 came
/// out 57 % too bright).
RgbD ambient_irradiance(const Elements& e, const State& s, const FactorMatrix& fm) {
  RgbD unshot, rho;
  double area = 0, closure = 0;
  for (std::size_t i = 0; i < e.size(); ++i) {
    unshot += s.unshot[i] * e.area[i];
    rho += e.rho[i] * e.area[i];
    area += e.area[i];
    closure += (fm.stored() ? std::min(1.0, fm.row_sums()[i]) : 1.0) * e.area[i];
  }
  if (area <= 0) return {};
  unshot = unshot * (closure / area / area);
  rho = rho * (closure / area / area);
  return {unshot.r / (1 - rho.r), unshot.g / (1 - rho.g), unshot.b / (1 - rho.b)};
}

void write_vertex_radiosity(const Scene& scene, Mesh& mesh, const Elements& e, const State& s,
                            const std::vector<RgbD>& direct_vertex) {
  const std::size_t nv = mesh.vertex_count();
  std::vector<RgbD> h(nv);
  std::vector<double> w(nv, 0.0);
  for (std::size_t t = 0; t < e.size(); ++t)
    for (int v : mesh.triangles[t]) {
      h[std::size_t(v)] += s.indirect[t] * e.area[t];
      w[std::size_t(v)] += e.area[t];
    }
  for (std::size_t v = 0; v < nv; ++v) h[v] = (w[v] > 0 ? h[v] / w[v] : RgbD{}) + s.ambient;
  average_indirect_across_seams(scene, mesh, h);
  mesh.radiosity.assign(nv, Rgb{});
  for (std::size_t v = 0; v < nv; ++v) {
    const Material& m = scene.material_of(mesh.vertex_polygon[v]);
    const RgbD b = m.emitted_radiosity() + to_double(m.reflectance) * (direct_vertex[v] + h[v]);
    if (!b.finite()) throw RunError(fmt::format("non-finite radiosity at vertex {}", v));
    mesh.radiosity[v] = to_float(b);
  }
}

void account_energy(const Elements& e, const State& s, const FactorMatrix& fm, SolveResult& out) {
  for (std::size_t i = 0; i < e.size(); ++i) {
    out.emitted += e.emitted[i] * e.area[i];
    const RgbD h = e.direct[i] + s.indirect[i];
    out.absorbed += (RgbD(1.0) - e.rho[i]) * h * e.area[i];
    if (fm.stored()) {
      const double lost = std::max(0.0, 1.0 - fm.row_sums()[i]);
      out.escaped += (e.emitted[i] + s.reflected[i]) * (e.area[i] * lost);
    }
  }
  if (!fm.stored()) {
    // Without the matrix no row sums exist: what is neither absorbed nor
    // still unshot is counted as escaped.
    out.escaped = out.emitted - out.absorbed;
  }
}

}  // namespace

SolveResult solve_dense(const Scene& scene, Mesh& mesh, const Visibility& vis, const PairTable& pairs,
                        const std::vector<RgbD>& direct_vertex, const SolverOptions& opt) {
  const Elements e = make_elements(scene, mesh, direct_vertex);
  const std::size_t n = e.size();
  const std::uint64_t rays0 = vis.rays_cast();
  FactorEvaluator eval(e, vis, pairs, opt.visibility_samples);
  const bool store = opt.bounces != 0 && n * n * sizeof(float) <= opt.max_matrix_bytes;
  const FactorMatrix fm(eval, opt.bounces == 0 ? 0 : n, store);

  State s;
  s.reflected.resize(n);
  s.indirect.assign(n, RgbD{});
  for (std::size_t i = 0; i < n; ++i) s.reflected[i] = e.rho[i] * e.direct[i];
  s.unshot = s.reflected;

  SolveResult out;
  out.elements = n;
  out.matrix_stored = fm.stored();
  double emitted_power = 0;
  for (std::size_t i = 0; i < n; ++i) emitted_power += power(e.emitted[i], e.area[i]);
  const double stop = opt.tolerance * std::max(emitted_power, 1e-300);
  double residual = 0;
  if (opt.bounces >= 0) {
    out.method = "jacobi";
    solve_bounces(e, fm, opt.bounces, s);
    out.iterations = opt.bounces;
  } else if (opt.method == SolverMethod::gathering) {
    out.method = "gauss-seidel";
    out.iterations = solve_gathering(e, fm, stop, 1000, s, residual);
  } else {
    out.method = "progressive-shooting";
    out.iterations = solve_shooting(e, fm, stop, s, residual);
    if (opt.ambient) s.ambient = ambient_irradiance(e, s, fm);
  }
  out.residual = emitted_power > 0 ? residual / emitted_power : 0.0;
  write_vertex_radiosity(scene, mesh, e, s, direct_vertex);
  account_energy(e, s, fm, out);
  out.rays = vis.rays_cast() - rays0;
  return out;
}

}  // namespace penumbra
