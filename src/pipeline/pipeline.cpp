#include "pipeline/pipeline.h"

#include <cmath>
#include <filesystem>
#include <set>

#include <tbb/parallel_for.h>

#include "meshing/backprojection.h"
#include "meshing/mesher.h"
#include "pipeline/mesh_stage.h"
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

/// A light that no surface can receive (every pair with it culled) is a
/// one-sided emitter facing away, as a DCC tool's default lamp often is:
/// one warning names the first such light and how many there are.
void warn_lights_facing_away(const Scene& s, const PairTable& pairs) {
  std::vector<int> away;
  for (int l : s.lights) {
    bool seen = false;
    for (std::size_t r = 0; r < s.polygons.size() && !seen; ++r)
      seen = int(r) != l && pairs(l, int(r)) != PairClass::culled;
    if (!seen) away.push_back(l);
  }
  if (away.empty()) return;
  const ScenePolygon& first = s.polygons[std::size_t(away[0])];
  log_warning("{}:{}: this light{} faces away from every surface, so nothing receives its light (lights emit "
              "from their front only); flip its normal (reverse the face's vertex order)",
              s.path, first.line,
              away.size() > 1 ? fmt::format(" and {} more of the {} lights", away.size() - 1, s.lights.size()) : "");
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

/// The lit mesh (lit.mesh, its time in lit.timings.mesh, counted from t's
/// start) and the direct light at its vertices (t restarted after the
/// mesh). The exact values kept across the refinement passes die here: the
/// solve never reads them, and at 19,794 box polygons they are millions of
/// points.
std::vector<RgbD> mesh_and_direct(const Visibility& bvh, const PairTable& pairs, const DirectOptions& dopt,
                                  const MeshCommandOptions& options, Timer& t, LitScene& lit) {
  DirectCache cache;
  std::vector<RgbD> direct = build_mesh(bvh, pairs, dopt, options, cache, lit);
  lit.timings.mesh = t.seconds();
  t.reset();
  if (direct.size() != lit.mesh.vertex_count())
    direct = direct_irradiance(lit.scene, lit.mesh, bvh, pairs, dopt, &cache, "direct light (final mesh)");
  return direct;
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
  warn_lights_facing_away(s, pairs);

  const DirectOptions dopt = direct_options(options, s, pairs);
  lit.direct_method = options.direct_method == DirectMethod::exact ? "exact" : "sampled";

  std::vector<RgbD> direct = mesh_and_direct(*bvh, pairs, dopt, options, t, lit);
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
  Image img = render_lit_mesh(mesh, *bvh, spec, spp);
  if (seconds) *seconds = t.seconds();
  return img;
}

Image render_lit_mesh(const Mesh& mesh, const Visibility& bvh, const CameraSpec& spec, int spp) {
  RenderOptions ro;
  ro.spp = spp;
  return render_mesh(mesh, bvh, PinholeCamera(spec, spec.width, spec.height), ro);
}

std::optional<CameraSpec> find_camera(const std::string& scene_path, const std::string& explicit_path) {
  if (!explicit_path.empty()) return load_camera(explicit_path);
  if (auto beside = camera_beside(scene_path)) return load_camera(*beside);
  return std::nullopt;
}

std::vector<WireEdge> wire_edges(const Mesh& mesh, const LitScene* lit) {
  std::vector<WireEdge> out;
  std::set<std::pair<int, int>> seen;
  for (const auto& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) {
      const int a = t[std::size_t(k)], b = t[std::size_t((k + 1) % 3)];
      if (seen.insert({std::min(a, b), std::max(a, b)}).second)
        out.push_back({mesh.positions[std::size_t(a)], mesh.positions[std::size_t(b)], Rgb(0.45f)});
    }
  if (!lit) return out;
  // On top, the shadow boundaries by kind.
  for (std::size_t p = 0; p < lit->boundary_edges.size(); ++p)
    for (std::size_t e = 0; e < lit->boundary_edges[p].size(); ++e)
      out.push_back({lit->boundary_edges[p][e][0], lit->boundary_edges[p][e][1],
                     discontinuity_colour(lit->boundary_edge_kinds[p][e])});
  return out;
}

void overlay_wireframe(Image& image, const Visibility& bvh, const CameraSpec& spec, std::span<const WireEdge> edges) {
  // The edges' colours are fractions of the image's bright end.
  const float level = float(1.0 / auto_exposure(image.pixels));
  std::vector<WireEdge> scaled(edges.begin(), edges.end());
  for (WireEdge& e : scaled) e.colour = e.colour * level;
  draw_wireframe(image, bvh, PinholeCamera(spec, spec.width, spec.height), scaled);
}

std::vector<CameraSpec> resolve_cameras(const std::string& scene_path, const std::vector<std::string>& explicit_paths,
                                        int width, int height) {
  std::vector<CameraSpec> out;
  for (const std::string& path : explicit_paths)
    for (CameraSpec c : load_cameras(path)) out.push_back(c);
  if (explicit_paths.empty()) {
    if (auto beside = camera_beside(scene_path)) out = load_cameras(*beside);
    else out.push_back(resolve_camera(scene_path, "", width, height));  // says where to put one
  }
  for (CameraSpec& c : out) {
    if (width > 0) c.width = width;
    if (height > 0) c.height = height;
  }
  return out;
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
