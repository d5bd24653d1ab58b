// Writing the lit mesh in the format its extension names, with one exposure
// rule and the glTF's units, axes and camera settled (README.md, 'File formats').
#include <cmath>

#include "io/gltf.h"
#include "io/ply.h"
#include "pipeline/pipeline.h"
#include "util/error.h"
#include "util/log.h"
#include "util/path.h"

namespace penumbra {
namespace {

struct Unit {
  const char* name;
  const char* long_name;
  double metres;
};
constexpr Unit kUnits[] = {{"m", "metres", 1},      {"cm", "centimetres", 0.01}, {"mm", "millimetres", 0.001},
                           {"km", "kilometres", 1000}, {"in", "inches", 0.0254}, {"ft", "feet", 0.3048}};

const Unit& unit_named(const std::string& name) {
  for (const Unit& u : kUnits)
    if (name == u.name) return u;
  throw InputError("--unit", 0, "'" + name + "' is not one of m, cm, mm, km, in, ft");
}

/// A scene more than 100 units across is taken to be in millimetres (rooms
/// and Cornell boxes are metres to tens of metres); the user is told.
const Unit& guess_unit(const Scene& scene, const std::string& path) {
  const Unit& u = scene.size() > 100 ? kUnits[2] : kUnits[0];
  log_warning("{}: scene units taken as {} (the scene is {:.3g} m across that way); give --unit to state them",
              path, u.long_name, scene.size() * u.metres);
  return u;
}

/// +Z is up when the camera says so, or, with no camera, when the lights
/// (whose area-weighted normal points down in nearly every scene) face -Z more
/// than -Y.
bool guess_z_up(const Scene& scene, const std::optional<CameraSpec>& camera, const std::string& path) {
  bool z_up = false;
  if (camera) {
    z_up = std::abs(camera->up.z) > std::abs(camera->up.y);
  } else {
    Vec3 down;
    for (int l : scene.lights) down = down - scene.polygons[std::size_t(l)].normal * scene.polygons[std::size_t(l)].area;
    z_up = down.z > std::abs(down.y);
  }
  if (z_up) log_warning("{}: the scene is taken to be +Z up and turned to glTF's +Y up; give --up y to keep its axes", path);
  return z_up;
}

}  // namespace

LitMeshFormat lit_mesh_format(const std::string& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".ply") return LitMeshFormat::ply;
  if (ext == ".glb") return LitMeshFormat::glb;
  if (ext == ".gltf") return LitMeshFormat::gltf;
  throw InputError(path, 0, "a lit mesh is written as .ply, .glb or .gltf, not '" + ext + "'");
}

double lit_mesh_exposure(const Mesh& mesh) {
  std::vector<Rgb> radiance;
  radiance.reserve(mesh.radiosity.size());
  for (const Rgb& exitance : mesh.radiosity) radiance.push_back(exitance * float(1.0 / kPi));
  return auto_exposure(radiance);
}

void write_lit_mesh(const std::string& path, const LitScene& lit, const LitMeshOutput& out) {
  const double exposure = out.exposure > 0 ? out.exposure : lit_mesh_exposure(lit.mesh);
  const std::vector<int> faces = polygon_obj_faces(lit.scene);
  if (lit_mesh_format(path) == LitMeshFormat::ply) {
    write_ply(path, lit.mesh, faces, PlyWriteOptions{exposure});
    return;
  }
  const Unit& unit = out.unit.empty() ? guess_unit(lit.scene, path) : unit_named(out.unit);
  GltfWriteOptions o;
  o.exposure = exposure;
  o.metres_per_unit = unit.metres;
  o.unit = unit.name;
  o.z_up = out.up.empty() ? guess_z_up(lit.scene, out.camera, path) : out.up == "z";
  if (out.camera)
    o.camera = GltfView{out.camera->eye, out.camera->look_at, out.camera->up, out.camera->fov_y_deg,
                        double(out.camera->width) / double(out.camera->height)};
  for (std::size_t p = 0; p < lit.boundary_edges.size(); ++p) {
    o.edges.insert(o.edges.end(), lit.boundary_edges[p].begin(), lit.boundary_edges[p].end());
    o.edge_kinds.insert(o.edge_kinds.end(), lit.boundary_edge_kinds[p].begin(), lit.boundary_edge_kinds[p].end());
  }
  o.version = PENUMBRA_VERSION;
  write_gltf(path, lit.mesh, faces, o);
}

Mesh read_lit_mesh(const std::string& path) {
  return lit_mesh_format(path) == LitMeshFormat::ply ? read_ply(path) : read_gltf(path);
}

}  // namespace penumbra
