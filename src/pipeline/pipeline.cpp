#include "pipeline/pipeline.h"

#include <filesystem>

#include "meshing/mesher.h"
#include "render/renderer.h"
#include "scene/obj_loader.h"
#include "util/error.h"
#include "util/log.h"

namespace penumbra {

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

LitScene run_mesh_stage(Scene scene, const MeshCommandOptions& options) {
  LitScene lit;
  lit.scene = std::move(scene);
  const Scene& s = lit.scene;
  if (s.lights.empty()) log_warning("{}: the scene has no emissive material (Ke); it will be black", s.path);
  Timer total;

  Timer t;
  MeshingOptions mopt;
  mopt.max_edge = options.max_edge > 0 ? options.max_edge : default_max_edge(s);
  lit.max_edge = mopt.max_edge;
  if (options.mesh == MeshMethod::discontinuity)
    throw RunError("--mesh discontinuity is not available yet in this build; use --mesh uniform");
  lit.mesh_method = "uniform";
  lit.mesh = mesh_uniform(s, mopt);
  lit.timings.mesh = t.seconds();

  t.reset();
  const auto bvh = build_scene_visibility(s);
  const PairTable pairs(s);
  lit.pairs = pairs.light_pair_counts();
  const auto direct = direct_irradiance(s, lit.mesh, *bvh, pairs, options.direct);
  lit.timings.direct = t.seconds();
  const std::uint64_t direct_rays = bvh->rays_cast();

  t.reset();
  lit.solve = solve_radiosity(s, lit.mesh, *bvh, pairs, direct, options.solver);
  lit.timings.solve = t.seconds();
  lit.rays = direct_rays + lit.solve.rays;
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

CameraSpec resolve_camera(const std::string& scene_path, const std::string& explicit_path, int width,
                          int height) {
  CameraSpec cam;
  if (!explicit_path.empty()) {
    cam = load_camera(explicit_path);
  } else if (auto beside = camera_beside(scene_path)) {
    cam = load_camera(*beside);
  } else {
    const std::filesystem::path p(scene_path);
    throw InputError(scene_path, 0,
                     "no camera: pass --camera CAM.json or put " +
                         (p.parent_path() / p.stem()).string() + ".camera.json beside the scene");
  }
  if (width > 0) cam.width = width;
  if (height > 0) cam.height = height;
  return cam;
}

}  // namespace penumbra
