#include "pipeline/pipeline.h"

#include <cmath>
#include <filesystem>

#include <tbb/parallel_for.h>

#include "meshing/backprojection.h"
#include "meshing/mesher.h"
#include "render/renderer.h"
#include "scene/obj_loader.h"
#include "util/error.h"
#include "util/log.h"

namespace penumbra {

DirectOptions direct_options(const MeshCommandOptions& options, const Scene& scene, const PairTable& pairs) {
  if (options.direct_method == DirectMethod::exact) return exact_direct_options(scene, pairs, options.direct);
  return options.direct;
}

SolverOptions solver_options(const MeshCommandOptions& options, double max_edge) {
  SolverOptions so = options.solver;
  if (so.min_element_edge <= 0) so.min_element_edge = 0.5 * max_edge;
  return so;
}

LitScene run_mesh_stage(const std::string& scene_path, const MeshCommandOptions& options) {
  Timer timer;
  std::vector<std::string> warnings;
  Scene scene = load_obj(scene_path, {}, &warnings);
  const double load = timer.seconds();
  LitScene lit = run_mesh_stage(std::move(scene), options);
  lit.warnings = std::move(warnings);
  lit.timings.load = load;
  lit.timings.total += load;
  return lit;
}

namespace {

/// The most elements a run may ask for by its edge length: 2e7 over the
/// scene's area, about 10^7 vertices and several GB of mesh, links and
/// lighting (a room of 10,000 polygons at the default edge makes 2 M). An
/// edge that would make more is refused before any work: it is a typo or a
/// unit mistake far more often than a wish, and left alone it runs out of
/// memory (or, for an edge near 1e-300, overflows an integer cell count).
constexpr double kMaxElements = 2e7;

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

/// One pass of a-posteriori refinement (Cohen et al. 1986's adaptive
/// subdivision, on the discontinuity mesh as in Lischinski, Tampieri &
/// Greenberg 1993): on receivers some light reaches, a triangle whose centroid
/// value, interpolated from its vertices, misses the exact direct light there
/// by more than `tol` of the receiver's brightest vertex gets its centroid
/// as a new vertex. Returns the number of points added to options.extra_points.
std::size_t add_adaptive_points(const Scene& s, const Mesh& mesh, const Visibility& vis, const PairTable& pairs,
                                const DirectOptions& dopt, double tol, DirectCache& cache, MeshingOptions& mopt,
                                int pass) {
  const std::size_t n = s.polygons.size();
  // Every receiver some light reaches: shadows need it, and so does the
  // bright patch an unoccluded light makes on a wall close to it.
  std::vector<bool> lit(n, false);
  for (int l : s.lights)
    for (std::size_t r = 0; r < n; ++r) {
      const PairClass c = pairs(l, int(r));
      lit[r] = lit[r] || c == PairClass::partial || c == PairClass::unoccluded;
    }
  const std::string vertices = fmt::format("direct light (pass {})", pass);
  const auto hv = direct_irradiance(s, mesh, vis, pairs, dopt, &cache, vertices.c_str());
  std::vector<double> peak(n, 0.0);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v)
    peak[std::size_t(mesh.vertex_polygon[v])] = std::max(peak[std::size_t(mesh.vertex_polygon[v])], hv[v].mean());
  std::vector<DirectQuery> centroids;  // seed: the triangle
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
    const int p = mesh.triangle_polygon[t];
    if (lit[std::size_t(p)] && peak[std::size_t(p)] > 0) centroids.push_back({mesh.triangle_centroid(t), p, t});
  }
  const std::string test = fmt::format("adaptive test (pass {})", pass);
  const auto exact = direct_at_all(s, centroids, vis, pairs, dopt, &cache, test.c_str());
  mopt.extra_points.resize(n);
  std::size_t added = 0;
  for (std::size_t i = 0; i < centroids.size(); ++i) {  // serial: order independent of threads
    const auto& f = mesh.triangles[centroids[i].seed];
    const RgbD interp = (hv[std::size_t(f[0])] + hv[std::size_t(f[1])] + hv[std::size_t(f[2])]) / 3.0;
    if (!(std::abs(exact[i].mean() - interp.mean()) > tol * peak[std::size_t(centroids[i].receiver)])) continue;
    mopt.extra_points[std::size_t(centroids[i].receiver)].push_back(centroids[i].p);
    ++added;
  }
  return added;
}

/// A partial (light, receiver) pair whose every mesh vertex sees none of the
/// light is reported as umbra: the receiver is wholly in its shadow.
void count_umbra_pairs(const Scene& s, const Mesh& mesh, const PairTable& pairs, PairTable::Counts& counts) {
  const std::size_t n = s.polygons.size();
  std::vector<std::vector<std::size_t>> vertices(n);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) vertices[std::size_t(mesh.vertex_polygon[v])].push_back(v);
  std::vector<std::uint8_t> umbra(s.lights.size() * n, 0);
  const double side = SceneTolerances::of(s).side_offset;
  tbb::parallel_for(std::size_t(0), umbra.size(), [&](std::size_t k) {
    const int l = s.lights[k / n], r = int(k % n);
    if (pairs(l, r) != PairClass::partial) return;
    const Vec3& nrm = s.polygons[std::size_t(r)].normal;
    bool hidden = !vertices[std::size_t(r)].empty();
    for (std::size_t v : vertices[std::size_t(r)]) {
      const Vec3 p = mesh.positions[v] + mesh.side_of(v) * side;
      if (visible_light_factor(s, p, nrm, l, pairs.occluders_seen_from(l, r, p)).visibility_class != 0) {
        hidden = false;
        break;
      }
    }
    umbra[k] = hidden;
  });
  for (std::uint8_t u : umbra)
    if (u) { ++counts.umbra; --counts.partial; }
}

}  // namespace

LitScene run_mesh_stage(Scene scene, const MeshCommandOptions& options) {
  LitScene lit;
  lit.scene = std::move(scene);
  const Scene& s = lit.scene;
  if (s.lights.empty()) log_warning("{}: the scene has no emissive material (Ke); it will be black", s.path);
  Timer total;

  Timer t;
  const auto bvh = build_scene_visibility(s);
  const PairTable pairs(s);
  lit.pairs = pairs.light_pair_counts();

  const DirectOptions dopt = direct_options(options, s, pairs);
  lit.direct_method = options.direct_method == DirectMethod::exact ? "exact" : "sampled";

  DirectCache cache;  // exact direct light, kept across the adaptive passes
  MeshingOptions mopt;
  mopt.max_edge = options.max_edge > 0 ? options.max_edge : default_max_edge(s);
  check_element_budget(s, mopt.max_edge);
  lit.max_edge = mopt.max_edge;
  if (options.mesh == MeshMethod::discontinuity) {
    lit.mesh_method = "discontinuity";
    EventOptions eo;
    eo.trim = options.trim_events;
    const DiscontinuityBoundaries boundaries = trace_boundaries(s, *bvh, pairs, eo);
    if (options.adaptive_passes > 0) mopt.stage = "triangulate (pass 1)";
    DiscontinuityMesh dm = mesh_boundaries(s, boundaries, mopt);
    for (int pass = 0; pass < options.adaptive_passes; ++pass) {
      const std::size_t added =
          add_adaptive_points(s, dm.mesh, *bvh, pairs, dopt, options.adaptive_tolerance, cache, mopt, pass + 1);
      log_info("adaptive pass {} of {}: {} points added where interpolation misses the exact light", pass + 1,
               options.adaptive_passes, added);
      if (added == 0) break;
      lit.adaptive_points += added;
      lit.adaptive_passes_run = pass + 1;
      mopt.stage = fmt::format("triangulate (pass {})", pass + 2);
      dm = mesh_boundaries(s, boundaries, mopt);
    }
    copy_stats(dm, lit);
    lit.mesh = std::move(dm.mesh);
  } else {
    lit.mesh_method = "uniform";
    lit.mesh = mesh_uniform(s, mopt);
  }
  lit.timings.mesh = t.seconds();

  t.reset();
  const auto direct = direct_irradiance(s, lit.mesh, *bvh, pairs, dopt, &cache, "direct light (final mesh)");
  if (options.direct_method == DirectMethod::exact) count_umbra_pairs(s, lit.mesh, pairs, lit.pairs);
  lit.timings.direct = t.seconds();

  t.reset();
  lit.solve = solve_radiosity(s, lit.mesh, *bvh, pairs, direct, solver_options(options, lit.max_edge));
  lit.timings.solve = t.seconds();
  lit.rays = bvh->rays_cast();  // trimming, direct light and solve
  lit.timings.total = total.seconds();
  log_info("{} polygons, {} lights, {} elements, {} vertices; solver {} in {} iterations, residual {:.3g}",
           s.polygons.size(), s.lights.size(), lit.mesh.triangle_count(), lit.mesh.vertex_count(),
           lit.solve.method, lit.solve.iterations, lit.solve.residual);
  return lit;
}

std::vector<int> polygon_obj_faces(const Scene& scene) {
  std::vector<int> out(scene.polygons.size());
  for (std::size_t p = 0; p < out.size(); ++p) out[p] = scene.polygons[p].obj_face;
  return out;
}

Image render_lit_mesh(const Mesh& mesh, const CameraSpec& spec, int spp, double* seconds) {
  Timer t;
  const auto bvh = build_mesh_visibility(mesh);
  const PinholeCamera cam(spec, spec.width, spec.height);
  RenderOptions ro;
  ro.spp = spp;
  Image img = render_mesh(mesh, *bvh, cam, ro);
  if (seconds) *seconds = t.seconds();
  return img;
}

std::optional<CameraSpec> find_camera(const std::string& scene_path, const std::string& explicit_path) {
  if (!explicit_path.empty()) return load_camera(explicit_path);
  if (auto beside = camera_beside(scene_path)) return load_camera(*beside);
  return std::nullopt;
}

CameraSpec resolve_camera(const std::string& scene_path, const std::string& explicit_path, int width,
                          int height) {
  std::optional<CameraSpec> cam = find_camera(scene_path, explicit_path);
  if (!cam) {
    const std::filesystem::path p(scene_path);
    throw InputError(scene_path, 0,
                     "no camera: pass --camera CAM.json or put " +
                         (p.parent_path() / p.stem()).string() + ".camera.json beside the scene");
  }
  if (width > 0) cam->width = width;
  if (height > 0) cam->height = height;
  return *cam;
}

}  // namespace penumbra
