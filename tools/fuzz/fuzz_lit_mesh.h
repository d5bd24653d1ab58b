// Shared by fuzz_ply and fuzz_gltf: what a lit mesh that loaded promises to
// the renderer, and the harness body that hands the bytes to a reader.
#pragma once

#include "fuzz_common.h"
#include "geometry/mesh.h"

namespace penumbra::fuzz {

/// Sizes agree, indices in range, positions within 1e12, radiosity finite
/// and non-negative: what render_mesh indexes and shades without checking.
inline void check_lit_mesh(const Mesh& m) {
  const std::size_t n = m.vertex_count();
  expect(m.radiosity.size() == n, "radiosity count differs from the vertices");
  expect(m.vertex_polygon.size() == n, "vertex_polygon count differs from the vertices");
  expect(m.triangle_polygon.size() == m.triangle_count(), "triangle_polygon count differs from the triangles");
  for (std::size_t v = 0; v < n; ++v) {
    expect(finite(m.positions[v]) && max_abs_component(m.positions[v]) <= kMaxCoordinate, "position out of range");
    expect(finite(m.radiosity[v]) && m.radiosity[v].r >= 0 && m.radiosity[v].g >= 0 && m.radiosity[v].b >= 0,
           "radiosity not finite and non-negative");
  }
  for (const auto& t : m.triangles)
    for (int i : t) expect(i >= 0 && std::size_t(i) < n, "triangle index out of range");
}

/// Writes the input as `name` in the harness's folder and reads it back.
template <class Read>
int read_lit_mesh_bytes(const std::uint8_t* data, std::size_t size, const char* name, Read read) {
  static const FuzzDir dir;
  const std::string path = dir.write(name, std::string_view(reinterpret_cast<const char*>(data), size));
  expect_clean(path, [&] { check_lit_mesh(read(path)); });
  return 0;
}

}  // namespace penumbra::fuzz
