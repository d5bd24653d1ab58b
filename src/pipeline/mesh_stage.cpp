// The meshing stage: the discontinuity mesh refined where interpolation
// misses the exact direct light, or a uniform mesh; both to a vertex budget
// (--vertices) or an error target (--mesh-tolerance) when one is given.
#include "pipeline/mesh_stage.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <cmath>
#include <limits>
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
/// pass meshes again). Each pass spends at most kPassShare of what is left
/// of the budget: a pass that spent it all on the first, coarse estimate put
/// vertices where the next estimate would not (measured on the seven shadow
/// scenes at their default meshes' vertex counts: penumbra L1 1.16-1.9x
/// lower with a share of 0.4 than with 0.9; a share of 0.25 over 20 passes
/// changed it by -2 % to +9 % for two thirds more meshing). 12 passes at 0.4
/// leave 0.6^12, 0.2 %, of a budget unspent.
constexpr int kBudgetPasses = 12;
constexpr double kPassShare = 0.4;
/// Nor may a pass add more points than a fifth of the mesh's vertices:
/// toward a tolerance alone the 1/N model asks for far more points than the
/// worst-first order needs (box_on_floor: 208 points took the estimate from
/// 0.0044 to 0.0019 where the model asked for 699), and one large pass put
/// them all by the coarse first estimate. Measured on four shadow scenes at
/// --mesh-tolerance 0.001: L1 error x vertices 7-30 % lower with 0.2 than
/// without (0.1: the same within 2 %, in more passes; at 0.0015, 0.35 was
/// 7-16 % worse); under a budget -11 % to +1 %.
constexpr double kPassGrowth = 0.2;
/// The base mesh's share of a budget (boundaries and size-driven refinement;
/// the error-driven points spend the rest): 0.35 measured best of 0.25,
/// 0.35 and 0.5 on the same scenes.
constexpr double kBaseShare = 0.35;

/// A split triangle is assumed to keep a third of its error: a centroid
/// split shortens its edges by about 1/sqrt(3), and the linear
/// interpolation error falls with the square of the edge.
constexpr double kKeptAfterSplit = 1.0 / 3.0;
/// A split edge's part of the error is assumed to fall to a quarter: its two
/// halves are half as long, and the error along an edge goes with the
/// square of its length.
constexpr double kKeptAfterBisection = 1.0 / 4.0;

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

/// The a posteriori error of linear interpolation of direct light at sample
/// points of the lit triangles, and where a point there would lower it.
struct ErrorEstimate {
  std::vector<DirectQuery> samples;  // where the exact light was taken, and where a point would go
  std::vector<double> error;         // |exact - interpolated| there, mean of the channels
  std::vector<double> peak;          // per polygon: its brightest vertex
  std::vector<double> weight;        // the sample's share of the L1 error (area x error x a rule's factor)
  /// Whether the points go in after the size and angle refinement (the
  /// budget's edge midpoints and centroids) or before it (the threshold
  /// rule's centroids).
  bool late = false;
  std::size_t edge_samples = 0;           // the first this many samples are edge midpoints
  std::vector<std::array<int, 2>> sides;  // the triangles a sample's point splits (-1: none)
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

/// Exact direct light at every vertex of the mesh; e.peak per polygon.
std::vector<RgbD> vertex_light(const Context& c, const Mesh& mesh, int pass, ErrorEstimate& e) {
  const std::string vertices = fmt::format("direct light (pass {})", pass);
  auto hv = direct_irradiance(c.scene, mesh, c.vis, c.pairs, c.dopt, &c.cache, vertices.c_str());
  e.peak.assign(c.scene.polygons.size(), 0.0);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
    double& peak = e.peak[std::size_t(mesh.vertex_polygon[v])];
    peak = std::max(peak, hv[v].mean());
  }
  return hv;
}

bool lit_triangle(const Context& c, const Mesh& mesh, const ErrorEstimate& e, std::size_t t) {
  const int p = mesh.triangle_polygon[t];
  return c.lit[std::size_t(p)] && e.peak[std::size_t(p)] > 0;
}

/// An edge of the lit triangles: its ends and the triangles on either side
/// (-1 for none: the polygon's border, whose point goes on the neighbour's
/// border too, or one side of a D0 edge, whose vertices are copied per side).
struct MeshEdge {
  int a, b;
  std::array<int, 2> sides;
};

std::vector<std::size_t> lit_triangles(const Context& c, const Mesh& mesh, const ErrorEstimate& e) {
  std::vector<std::size_t> out;
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t)
    if (lit_triangle(c, mesh, e, t)) out.push_back(t);
  return out;
}

/// Each edge of the triangles once, in the order of its ends.
std::vector<MeshEdge> edges_of(const Mesh& mesh, const std::vector<std::size_t>& triangles) {
  std::vector<std::pair<std::uint64_t, int>> ends;  // (a, b) with a < b, and the triangle
  for (std::size_t t : triangles)
    for (std::size_t k = 0; k < 3; ++k) {
      const auto a = std::uint32_t(mesh.triangles[t][k]), b = std::uint32_t(mesh.triangles[t][(k + 1) % 3]);
      ends.push_back({std::uint64_t(std::min(a, b)) << 32 | std::max(a, b), int(t)});
    }
  std::sort(ends.begin(), ends.end());
  std::vector<MeshEdge> edges;
  for (std::size_t i = 0; i < ends.size(); ++i) {
    const bool paired = i + 1 < ends.size() && ends[i + 1].first == ends[i].first;
    edges.push_back({int(ends[i].first >> 32), int(ends[i].first & 0xffffffffu),
                     {ends[i].second, paired ? ends[i + 1].second : -1}});
    i += paired;
  }
  return edges;
}

double mean_at(const std::vector<RgbD>& hv, const std::array<int, 3>& f) {
  return (hv[std::size_t(f[0])] + hv[std::size_t(f[1])] + hv[std::size_t(f[2])]).mean() / 3.0;
}

/// Adds one sample's error and L1 share to the estimate.
void add_term(ErrorEstimate& e, double error, double share, const std::array<int, 2>& sides) {
  e.error.push_back(std::isfinite(error) ? error : 0.0);
  e.weight.push_back(share * e.error.back());
  e.weighted += e.weight.back();
  e.sides.push_back(sides);
}

/// Per lit triangle, the exact light at its centroid against the mean of
/// its vertices (Cohen et al. 1986's adaptive subdivision; on a
/// discontinuity mesh as in Lischinski, Tampieri & Greenberg 1993).
ErrorEstimate estimate_errors(const Context& c, const Mesh& mesh, int pass) {
  ErrorEstimate e;
  const std::vector<RgbD> hv = vertex_light(c, mesh, pass, e);
  const std::vector<std::size_t> tris = lit_triangles(c, mesh, e);
  for (std::size_t t : tris) e.samples.push_back({mesh.triangle_centroid(t), mesh.triangle_polygon[t], t});
  const std::string test = fmt::format("adaptive test (pass {})", pass);
  const auto exact = direct_at_all(c.scene, e.samples, c.vis, c.pairs, c.dopt, &c.cache, test.c_str());
  for (std::size_t i = 0; i < tris.size(); ++i) {  // serial: sums independent of threads
    const double interp = mean_at(hv, mesh.triangles[tris[i]]), area = mesh.triangle_area(tris[i]);
    add_term(e, std::abs(exact[i].mean() - interp), area, {int(tris[i]), -1});
    e.norm += area * interp;
  }
  return e;
}

/// The a posteriori error of linear interpolation of direct light on the
/// lit triangles, by the hierarchical basis (Bank & Smith 1993): along every
/// edge, d = the exact light at its midpoint minus the mean of its ends. The
/// light's quadratic part on a triangle is the sum over its edges of
/// 4 d l_a l_b (l: barycentric coordinates), whose integral over a triangle
/// of area A is A d / 3 per edge: an edge's share of the L1 error is
/// |d| (A1 + A2) / 3. For a quadratic light d = e^T H e / 8, so the edge
/// that misses most is the longest in the metric of the light's Hessian
/// (Cao 2005), and splitting it at its middle makes elements short across a
/// penumbra and long along it. What the quadratic part does not explain is
/// measured at the centroid (the light there minus the linear and quadratic
/// parts, 4/9 of the sum of d), with the cubic bubble's share 27/60 A of it:
/// a feature inside a triangle that no edge's middle sees.
ErrorEstimate estimate_edge_errors(const Context& c, const Mesh& mesh, int pass) {
  ErrorEstimate e;
  e.late = true;
  const std::vector<RgbD> hv = vertex_light(c, mesh, pass, e);
  const std::vector<std::size_t> tris = lit_triangles(c, mesh, e);
  const std::vector<MeshEdge> edges = edges_of(mesh, tris);
  const double side = SceneTolerances::of(c.scene).side_offset;
  const auto at = [&](int v) { return mesh.positions[std::size_t(v)] + mesh.side_of(std::size_t(v)) * side; };
  for (const MeshEdge& m : edges)  // a D0 side's midpoint a hair inside its side, as its ends are evaluated
    e.samples.push_back({(at(m.a) + at(m.b)) * 0.5, mesh.vertex_polygon[std::size_t(m.a)], e.samples.size()});
  e.edge_samples = e.samples.size();
  for (std::size_t t : tris) e.samples.push_back({mesh.triangle_centroid(t), mesh.triangle_polygon[t], e.samples.size()});
  const std::string test = fmt::format("adaptive test (pass {})", pass);
  const auto exact = direct_at_all(c.scene, e.samples, c.vis, c.pairs, c.dopt, &c.cache, test.c_str());
  std::vector<double> quadratic(mesh.triangle_count(), 0.0);  // per triangle: the sum of its edges' d
  for (std::size_t i = 0; i < edges.size(); ++i) {  // serial: sums independent of threads
    const MeshEdge& m = edges[i];
    const double d = exact[i].mean() - 0.5 * (hv[std::size_t(m.a)] + hv[std::size_t(m.b)]).mean();
    double area = 0;
    for (int t : m.sides)
      if (t >= 0) {
        quadratic[std::size_t(t)] += d;
        area += mesh.triangle_area(std::size_t(t));
      }
    add_term(e, std::abs(d), area / 3, m.sides);
    e.samples[i].p = (mesh.positions[std::size_t(m.a)] + mesh.positions[std::size_t(m.b)]) * 0.5;  // where it splits
  }
  for (std::size_t k = 0; k < tris.size(); ++k) {
    const std::size_t t = tris[k];
    const double interp = mean_at(hv, mesh.triangles[t]);
    add_term(e, std::abs(exact[edges.size() + k].mean() - interp - 4.0 / 9.0 * quadratic[t]),
             27.0 / 60.0 * mesh.triangle_area(t), {int(t), -1});
    e.norm += mesh.triangle_area(t) * interp;
  }
  return e;
}

/// The default rule: every triangle that misses by more than `tol` of its
/// receiver's peak.
std::vector<std::size_t> over_threshold(const ErrorEstimate& e, double tol) {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < e.samples.size(); ++i)
    if (e.error[i] > tol * e.peak[std::size_t(e.samples[i].receiver)]) out.push_back(i);
  return out;
}

/// Whether a point may go in this pass: each triangle is split once a pass
/// (its other edges are judged again on the mesh the split makes). Marks the
/// triangles when it may.
bool claim(const std::array<int, 2>& sides, std::vector<bool>& split) {
  for (int t : sides)
    if (t >= 0 && split[std::size_t(t)]) return false;
  for (int t : sides)
    if (t >= 0) split[std::size_t(t)] = true;
  return true;
}

/// Worst first by area x error across all receivers: at most `limit`
/// samples, and no more than bring the estimated L1 error to `target` of
/// the light (0: no target).
std::vector<std::size_t> worst_first(const ErrorEstimate& e, std::size_t triangles, std::size_t limit, double target) {
  std::vector<std::size_t> order(e.samples.size()), chosen;
  std::iota(order.begin(), order.end(), std::size_t(0));
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return e.weight[a] > e.weight[b]; });
  std::vector<bool> split(triangles, false);
  double left = e.weighted;
  for (std::size_t k = 0; k < order.size() && chosen.size() < limit && e.weight[order[k]] > 0; ++k) {
    if (target > 0 && left <= target * e.norm) break;
    const std::size_t i = order[k];
    if (!claim(e.sides[i], split)) continue;
    chosen.push_back(i);
    left -= (1 - (i < e.edge_samples ? kKeptAfterBisection : kKeptAfterSplit)) * e.weight[i];
  }
  return chosen;
}

/// The threshold rule's centroids go in before the size and angle
/// refinement; the budget's edge midpoints and centroids after it
/// (MeshingOptions::late_points), so that nothing rounds out the thin
/// elements they make.
void add_points(const ErrorEstimate& e, const std::vector<std::size_t>& chosen, MeshingOptions& mopt) {
  auto& points = e.late ? mopt.late_points : mopt.extra_points;
  points.resize(mopt.extra_points.size());
  for (std::size_t i : chosen) points[std::size_t(e.samples[i].receiver)].push_back(e.samples[i].p);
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
/// size-driven refinement) takes at most kBaseShare of the budget: the edge
/// grows until it does, and the error spends the rest.
void fit_base_to_budget(const Context& c, const DiscontinuityBoundaries& boundaries, const MeshCommandOptions& options,
                        MeshingOptions& mopt, DiscontinuityMesh& dm) {
  const double base = kBaseShare * double(options.vertex_budget);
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
  const auto before = mopt.extra_points, before_late = mopt.late_points;
  const std::size_t v0 = dm.mesh.vertex_count();
  for (int attempt = 0; attempt < 3 && !chosen.empty(); ++attempt) {
    mopt.extra_points = before;
    mopt.late_points = before_late;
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
  mopt.late_points = before_late;
  return 0;
}

/// The points a pass may add: kPassShare of the vertices still to spend,
/// over the vertices a point adds, and at most kPassGrowth of the mesh's
/// vertices (one at least, for a mesh of a few). Still to spend: under a
/// budget, what is left of it; toward a tolerance T, what an optimal linear
/// mesh would still need (its L1 error goes as 1/N, so from error E at N
/// vertices it needs N (E / T - 1) more).
std::size_t pass_limit(const MeshCommandOptions& options, std::size_t v, double error, double per_point) {
  double left = std::numeric_limits<double>::infinity();
  if (options.vertex_budget > 0) left = double(options.vertex_budget - std::min(options.vertex_budget, v));
  if (options.mesh_tolerance > 0) left = std::min(left, double(v) * std::max(error / options.mesh_tolerance - 1, 0.0));
  return std::size_t(std::min(std::max(1.0, kPassGrowth * double(v)), kPassShare * left / per_point));
}

/// --vertices N and --mesh-tolerance T: passes of worst-first refinement
/// until the budget is spent, the estimate reaches T, or kBudgetPasses.
void refine_to_budget(const Context& c, const DiscontinuityBoundaries& boundaries, const MeshCommandOptions& options,
                      MeshingOptions& mopt, DiscontinuityMesh& dm, LitScene& lit) {
  const std::size_t budget = options.vertex_budget;
  const int passes = std::max(options.adaptive_passes, kBudgetPasses);
  double per_point = 1.5;  // vertices a point adds (its own, and what quality refinement adds around it)
  for (int pass = 0;; ++pass) {
    const ErrorEstimate e = estimate_edge_errors(c, dm.mesh, pass + 1);
    lit.estimated_error = e.relative();
    const std::size_t v = dm.mesh.vertex_count();
    const bool met = options.mesh_tolerance > 0 && e.relative() <= options.mesh_tolerance;
    const bool spent = budget > 0 && double(v) >= 0.98 * double(budget);
    if (pass == passes || met || spent) break;
    const std::size_t limit = pass_limit(options, v, e.relative(), per_point);
    const std::size_t added = mesh_with(c, boundaries, e, worst_first(e, dm.mesh.triangle_count(), limit, options.mesh_tolerance), budget, mopt, dm);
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
    lit.estimated_error = estimate_edge_errors(c, mesh, round + 1).relative();
    if (lit.estimated_error <= options.mesh_tolerance || round == kBudgetPasses) break;
    mopt.max_edge /= std::clamp(std::sqrt(lit.estimated_error / options.mesh_tolerance), 1.2, 2.0);
    check_element_budget(c.scene, mopt.max_edge);
    mesh = mesh_uniform(c.scene, mopt);
  }
  if (budget > 0 && options.mesh_tolerance <= 0) lit.estimated_error = estimate_edge_errors(c, mesh, 1).relative();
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
  mopt.interreflection = options.solver.bounces != 0 && options.solver.method == SolverMethod::hierarchical;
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
  eo.eee = options.eee_events;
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
