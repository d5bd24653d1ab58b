// The meshing stage: the discontinuity mesh refined where interpolation
// misses the exact direct light, or a uniform mesh; both to a vertex budget
// (--vertices) or an error target (--mesh-tolerance) when one is given.
#include "pipeline/mesh_stage.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "meshing/mesher.h"
#include "util/error.h"
#include "util/log.h"

namespace penumbra {
namespace {

/// The most elements a run may ask for by its edge length: 2e7 over the
/// scene's area, about 10^7 vertices and several GB of mesh, links and
/// lighting (a room of 10,000 polygons at the default edge makes 2 M). An
/// edge that would make more is refused before any work: it is a typo or a
/// unit mistake far more often than a wish, and left alone it runs out of
/// memory (or, for an edge near 1e-300, overflows an integer cell count).
constexpr double kMaxElements = 2e7;

/// Refinement passes allowed when a budget or a target drives them (each
/// pass meshes again; 8 passes of centroid splits shrink an element's edges
/// by up to 3^4, far past what the budgets that reach this point can pay).
constexpr int kBudgetPasses = 8;

/// A split triangle is assumed to keep a third of its error: a centroid
/// split shortens its edges by about 1/sqrt(3), and the linear
/// interpolation error falls with the square of the edge.
constexpr double kKeptAfterSplit = 1.0 / 3.0;

void check_element_budget(const Scene& s, double max_edge) {
  double area = 0;
  for (const ScenePolygon& p : s.polygons) area += p.area;
  // An equilateral triangle of edge e covers sqrt(3) / 4 e^2.
  const double per_element = std::sqrt(3.0) / 4 * max_edge * max_edge;
  const double elements = area / per_element;
  if (elements <= kMaxElements) return;
  const std::string count = std::isfinite(elements) ? fmt::format("about {:.2g}", elements) : "more than 1e308";
  throw InputError(s.path, 0,
                   fmt::format("--max-edge {:g} would make {} elements over the scene's area of {:.4g}, more than "
                               "{:.0e}; use --max-edge {:.3g} or more",
                               max_edge, count, area, kMaxElements, std::sqrt(area / (kMaxElements * std::sqrt(3.0) / 4))));
}

void copy_stats(const DiscontinuityMesh& dm, LitScene& lit) {
  lit.discontinuities = dm.stats;
  lit.boundary_edges.assign(dm.edges.size(), {});
  lit.boundary_edge_kinds.assign(dm.edges.size(), {});
  for (std::size_t p = 0; p < dm.edges.size(); ++p)
    for (const auto& e : dm.edges[p]) {
      lit.boundary_edges[p].push_back({e.a, e.b});
      lit.boundary_edge_kinds[p].push_back(e.kind);
    }
}

/// Every receiver some light reaches: shadows need refinement, and so does
/// the bright patch an unoccluded light makes on a wall close to it.
std::vector<bool> lit_receivers(const Scene& s, const PairTable& pairs) {
  std::vector<bool> lit(s.polygons.size(), false);
  for (int l : s.lights)
    for (std::size_t r = 0; r < lit.size(); ++r) {
      const PairClass c = pairs(l, int(r));
      lit[r] = lit[r] || c == PairClass::partial || c == PairClass::unoccluded;
    }
  return lit;
}

/// The a posteriori error of linear interpolation of direct light, per lit
/// triangle: the exact light at its centroid against the mean of its
/// vertices (Cohen et al. 1986's adaptive subdivision; on a discontinuity
/// mesh as in Lischinski, Tampieri & Greenberg 1993).
struct ErrorEstimate {
  std::vector<DirectQuery> centroids;  // of the lit triangles; seed: the triangle
  std::vector<double> error;           // |exact - interpolated| at the centroid, mean of the channels
  std::vector<double> peak;            // per polygon: its brightest vertex
  std::vector<double> weight;          // area x error: the triangle's share of the L1 error
  double weighted = 0;                 // sum of weight
  double norm = 0;                     // sum of area x interpolated light, the same triangles
  /// The estimated L1 error relative to the mean direct light where it falls.
  double relative() const { return norm > 0 ? weighted / norm : 0; }
};

struct Context {
  const Scene& scene;
  const Visibility& vis;
  const PairTable& pairs;
  const DirectOptions& dopt;
  DirectCache& cache;
  std::vector<bool> lit;
};

ErrorEstimate estimate_errors(const Context& c, const Mesh& mesh, int pass) {
  const std::string vertices = fmt::format("direct light (pass {})", pass);
  const auto hv = direct_irradiance(c.scene, mesh, c.vis, c.pairs, c.dopt, &c.cache, vertices.c_str());
  ErrorEstimate e;
  e.peak.assign(c.scene.polygons.size(), 0.0);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
    double& peak = e.peak[std::size_t(mesh.vertex_polygon[v])];
    peak = std::max(peak, hv[v].mean());
  }
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
    const int p = mesh.triangle_polygon[t];
    if (c.lit[std::size_t(p)] && e.peak[std::size_t(p)] > 0) e.centroids.push_back({mesh.triangle_centroid(t), p, t});
  }
  const std::string test = fmt::format("adaptive test (pass {})", pass);
  const auto exact = direct_at_all(c.scene, e.centroids, c.vis, c.pairs, c.dopt, &c.cache, test.c_str());
  for (std::size_t i = 0; i < e.centroids.size(); ++i) {  // serial: sums independent of threads
    const auto& f = mesh.triangles[e.centroids[i].seed];
    const double interp = (hv[std::size_t(f[0])] + hv[std::size_t(f[1])] + hv[std::size_t(f[2])]).mean() / 3.0;
    const double area = mesh.triangle_area(e.centroids[i].seed);
    const double err = std::abs(exact[i].mean() - interp);
    e.error.push_back(std::isfinite(err) ? err : 0.0);
    e.weight.push_back(area * e.error.back());
    e.weighted += e.weight.back();
    e.norm += area * interp;
  }
  return e;
}

/// The default rule: every triangle that misses by more than `tol` of its
/// receiver's peak.
std::vector<std::size_t> over_threshold(const ErrorEstimate& e, double tol) {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < e.centroids.size(); ++i)
    if (e.error[i] > tol * e.peak[std::size_t(e.centroids[i].receiver)]) out.push_back(i);
  return out;
}

/// Worst first by area x error across all receivers: at most `limit`
/// triangles, and no more than bring the estimated L1 error to `target` of
/// the light (0: no target).
std::vector<std::size_t> worst_first(const ErrorEstimate& e, std::size_t limit, double target) {
  std::vector<std::size_t> order(e.centroids.size());
  std::iota(order.begin(), order.end(), std::size_t(0));
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return e.weight[a] > e.weight[b]; });
  double left = e.weighted;
  std::size_t k = 0;
  while (k < order.size() && k < limit && e.weight[order[k]] > 0 && !(target > 0 && left <= target * e.norm))
    left -= (1 - kKeptAfterSplit) * e.weight[order[k++]];
  order.resize(k);
  return order;
}

void add_points(const ErrorEstimate& e, const std::vector<std::size_t>& chosen, MeshingOptions& mopt) {
  for (std::size_t i : chosen) mopt.extra_points[std::size_t(e.centroids[i].receiver)].push_back(e.centroids[i].p);
}

/// The default refinement: up to options.adaptive_passes passes of the
/// threshold rule.
void refine_by_threshold(const Context& c, const DiscontinuityBoundaries& boundaries, const MeshCommandOptions& options,
                         MeshingOptions& mopt, DiscontinuityMesh& dm, LitScene& lit) {
  for (int pass = 0; pass < options.adaptive_passes; ++pass) {
    const ErrorEstimate e = estimate_errors(c, dm.mesh, pass + 1);
    const std::vector<std::size_t> chosen = over_threshold(e, options.adaptive_tolerance);
    log_info("adaptive pass {} of {}: {} points added where interpolation misses the exact light", pass + 1,
             options.adaptive_passes, chosen.size());
    if (chosen.empty()) break;
    add_points(e, chosen, mopt);
    lit.adaptive_points += chosen.size();
    lit.adaptive_passes_run = pass + 1;
    mopt.stage = fmt::format("triangulate (pass {})", pass + 2);
    dm = mesh_boundaries(c.scene, boundaries, mopt);
  }
}

/// With a vertex budget and no --max-edge, the base mesh (boundaries and
/// size-driven refinement) takes at most half the budget: the edge grows
/// until it does, and the error spends the rest.
void fit_base_to_budget(const Context& c, const DiscontinuityBoundaries& boundaries, const MeshCommandOptions& options,
                        MeshingOptions& mopt, DiscontinuityMesh& dm) {
  const double base = 0.5 * double(options.vertex_budget);
  for (int round = 0; round < 4 && options.max_edge <= 0 && double(dm.mesh.vertex_count()) > base; ++round) {
    mopt.max_edge *= std::sqrt(double(dm.mesh.vertex_count()) / base);
    dm = mesh_boundaries(c.scene, boundaries, mopt);
  }
  if (dm.mesh.vertex_count() > options.vertex_budget)
    log_warning("{}: --vertices {} is below the {} vertices that the shadow boundaries and polygons need alone",
                c.scene.path, options.vertex_budget, dm.mesh.vertex_count());
}

/// Meshes again with the chosen points; under a budget, a pass that would
/// overshoot is retried with a shorter prefix of its (worst-first) points,
/// and dropped when even that overshoots. Returns the points kept.
std::size_t mesh_with(const Context& c, const DiscontinuityBoundaries& boundaries, const ErrorEstimate& e,
                      std::vector<std::size_t> chosen, std::size_t budget, MeshingOptions& mopt,
                      DiscontinuityMesh& dm) {
  const auto before = mopt.extra_points;
  const std::size_t v0 = dm.mesh.vertex_count();
  for (int attempt = 0; attempt < 3 && !chosen.empty(); ++attempt) {
    mopt.extra_points = before;
    add_points(e, chosen, mopt);
    DiscontinuityMesh next = mesh_boundaries(c.scene, boundaries, mopt);
    const std::size_t v = next.mesh.vertex_count();
    if (budget == 0 || v <= budget) {
      dm = std::move(next);
      return chosen.size();
    }
    const double per_point = double(v - std::min(v, v0)) / double(chosen.size());
    chosen.resize(std::size_t(0.9 * double(budget - std::min(budget, v0)) / std::max(per_point, 1.0)));
  }
  mopt.extra_points = before;
  return 0;
}

/// --vertices N and --mesh-tolerance T: passes of worst-first refinement
/// until the budget is spent, the estimate reaches T, or kBudgetPasses.
void refine_to_budget(const Context& c, const DiscontinuityBoundaries& boundaries, const MeshCommandOptions& options,
                      MeshingOptions& mopt, DiscontinuityMesh& dm, LitScene& lit) {
  const std::size_t budget = options.vertex_budget;
  const int passes = std::max(options.adaptive_passes, kBudgetPasses);
  double per_point = 1.5;  // vertices a point adds (its own, and what quality refinement adds around it)
  for (int pass = 0;; ++pass) {
    const ErrorEstimate e = estimate_errors(c, dm.mesh, pass + 1);
    lit.estimated_error = e.relative();
    const std::size_t v = dm.mesh.vertex_count();
    const bool met = options.mesh_tolerance > 0 && e.relative() <= options.mesh_tolerance;
    const bool spent = budget > 0 && double(v) >= 0.98 * double(budget);
    if (pass == passes || met || spent) break;
    const std::size_t limit =
        budget > 0 ? std::size_t(0.9 * double(budget - std::min(budget, v)) / per_point) : e.centroids.size();
    const std::size_t added = mesh_with(c, boundaries, e, worst_first(e, limit, options.mesh_tolerance), budget, mopt, dm);
    log_info("refinement pass {}: estimated direct-light error {:.4f}; {} points added worst first ({} vertices)",
             pass + 1, e.relative(), added, dm.mesh.vertex_count());
    if (added == 0) break;
    per_point = std::max(1.0, double(dm.mesh.vertex_count() - std::min(dm.mesh.vertex_count(), v)) / double(added));
    lit.adaptive_points += added;
    lit.adaptive_passes_run = pass + 1;
    mopt.stage = fmt::format("triangulate (pass {})", pass + 2);
  }
}

/// A uniform mesh: with --vertices, the edge whose mesh has the most
/// vertices within the budget (the count goes as the inverse square of the
/// edge, corrected over a few meshings); with --mesh-tolerance, the edge
/// shrunk until the estimate meets it.
Mesh uniform_to_budget(const Context& c, const MeshCommandOptions& options, MeshingOptions& mopt, LitScene& lit) {
  Mesh mesh = mesh_uniform(c.scene, mopt);
  const std::size_t budget = options.vertex_budget;
  double kept_edge = mopt.max_edge;  // the edge `mesh` was made with
  for (int round = 0; round < 6 && budget > 0; ++round) {
    const double v = double(mesh.vertex_count());
    if (v <= double(budget) && v >= 0.95 * double(budget)) break;
    mopt.max_edge = kept_edge * std::sqrt(v / (0.975 * double(budget)));
    check_element_budget(c.scene, mopt.max_edge);
    Mesh next = mesh_uniform(c.scene, mopt);
    if (next.vertex_count() <= budget || mesh.vertex_count() > budget) {
      mesh = std::move(next);
      kept_edge = mopt.max_edge;
    }
  }
  mopt.max_edge = kept_edge;  // reported, and the solver's element size follows it
  for (int round = 0; options.mesh_tolerance > 0; ++round) {
    lit.estimated_error = estimate_errors(c, mesh, round + 1).relative();
    if (lit.estimated_error <= options.mesh_tolerance || round == kBudgetPasses) break;
    mopt.max_edge /= std::clamp(std::sqrt(lit.estimated_error / options.mesh_tolerance), 1.2, 2.0);
    check_element_budget(c.scene, mopt.max_edge);
    mesh = mesh_uniform(c.scene, mopt);
  }
  if (budget > 0 && options.mesh_tolerance <= 0) lit.estimated_error = estimate_errors(c, mesh, 1).relative();
  return mesh;
}

/// The data-dependent swaps on the final mesh, driven by its exact direct
/// light, which is returned (the swaps move no vertex).
std::vector<RgbD> swap_for_light(const Context& c, DiscontinuityMesh& dm) {
  std::vector<RgbD> hv = direct_irradiance(c.scene, dm.mesh, c.vis, c.pairs, c.dopt, &c.cache, "direct light (final mesh)");
  std::vector<double> light(hv.size());
  for (std::size_t v = 0; v < hv.size(); ++v) light[v] = hv[v].mean();
  std::vector<Frame> frames;
  for (const ScenePolygon& p : c.scene.polygons) frames.push_back(Frame::from_polygon(p.vertices));
  const std::size_t swaps =
      swap_edges_for_light(dm.mesh, light, frames, dm.edges, SceneTolerances::of(c.scene).coincident);
  log_info("data-dependent swaps: {} edges turned along the light", swaps);
  return hv;
}

}  // namespace

std::vector<RgbD> build_mesh(const Visibility& vis, const PairTable& pairs, const DirectOptions& dopt,
                             const MeshCommandOptions& options, DirectCache& cache, LitScene& lit) {
  const Scene& s = lit.scene;
  const Context c{s, vis, pairs, dopt, cache, lit_receivers(s, pairs)};
  const bool budgeted = options.vertex_budget > 0 || options.mesh_tolerance > 0;
  lit.vertex_budget = options.vertex_budget;
  lit.mesh_tolerance = options.mesh_tolerance;
  MeshingOptions mopt;
  mopt.max_edge = options.max_edge > 0 ? options.max_edge : default_max_edge(s);
  mopt.extra_points.resize(s.polygons.size());
  check_element_budget(s, mopt.max_edge);
  if (options.mesh == MeshMethod::uniform) {
    lit.mesh_method = "uniform";
    lit.mesh = uniform_to_budget(c, options, mopt, lit);
    lit.max_edge = mopt.max_edge;
    return {};
  }
  lit.mesh_method = "discontinuity";
  EventOptions eo;
  eo.trim = options.trim_events;
  const DiscontinuityBoundaries boundaries = trace_boundaries(s, vis, pairs, eo);
  if (options.adaptive_passes > 0 || budgeted) mopt.stage = "triangulate (pass 1)";
  DiscontinuityMesh dm = mesh_boundaries(s, boundaries, mopt);
  if (options.vertex_budget > 0) fit_base_to_budget(c, boundaries, options, mopt, dm);
  if (budgeted)
    refine_to_budget(c, boundaries, options, mopt, dm, lit);
  else
    refine_by_threshold(c, boundaries, options, mopt, dm, lit);
  std::vector<RgbD> direct = swap_for_light(c, dm);
  lit.max_edge = mopt.max_edge;
  copy_stats(dm, lit);
  lit.mesh = std::move(dm.mesh);
  return direct;
}

}  // namespace penumbra
