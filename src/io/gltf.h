// The lit mesh as glTF 2.0 (binary .glb or JSON .gltf with the buffer
// embedded); the layout is in README.md, section 'File formats'.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <vector>
#include <span>
#include <string>

#include "geometry/mesh.h"

namespace penumbra {

/// A perspective view in scene coordinates, as glTF stores it: vertical field
/// of view and width / height.
struct GltfView {
  Vec3 eye, look_at, up;
  double fov_y_deg = 45;
  double aspect = 1;
};

struct GltfWriteOptions {
  /// COLOR_0 = clamp(exposure × B / pi, 0, 1): linear radiance, as viewers
  /// display an unlit material.
  double exposure = 1.0;
  /// Scene units to glTF's metres (0.001 for a scene in millimetres), and
  /// the unit's name as recorded in asset.extras.
  double metres_per_unit = 1.0;
  std::string unit = "m";
  /// The scene's up axis is +Z (as Blender's): rotated to glTF's +Y.
  bool z_up = false;
  std::optional<GltfView> camera;
  /// The traced shadow boundaries (scene coordinates) and their kinds (0 D0,
  /// 1 D1, 2 D2): written as lines in a second scene. May be empty.
  std::vector<std::array<Vec3, 2>> edges;
  std::vector<std::uint8_t> edge_kinds;
  std::string version;  // Penumbra's, recorded in asset.generator and asset.extras
};

/// Writes the mesh atomically as .glb (binary) or .gltf (JSON), chosen by the
/// extension of `path`. Vertices are written as they are in the mesh, so
/// copies on a D0 edge stay apart. `polygon_obj_face[p]` is the OBJ face of
/// scene polygon p (the `_POLYGON` attribute); empty writes the mesh's own.
/// Throws RunError on I/O failure, an empty mesh, and any NaN or Inf.
void write_gltf(const std::string& path, const Mesh& mesh, std::span<const int> polygon_obj_face,
                const GltfWriteOptions& options);

/// Reads back the radiosity, positions (in scene units and axes) and
/// `polygon` of a glTF written by write_gltf; of any other glTF, the
/// triangles of its meshes' node-transformed primitives, radiosity from
/// COLOR_0 (× pi / exposure). Throws InputError naming the file.
Mesh read_gltf(const std::string& path);

}  // namespace penumbra
