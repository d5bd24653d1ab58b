// mesh --simplify TOL (simplify_lit_mesh, src/pipeline/simplify.cpp): the
// decimated lit mesh, checked by the project's point locator rather than by
// the decimation module's own bookkeeping: every vertex of the full mesh,
// located in the decimated one, is interpolated within the bound of its
// solved value; the mesh is still a valid, conforming partition of every
// polygon; the image barely moves.
#include <gtest/gtest.h>

#include <cstdio>

#include "geometry/mesh_locator.h"
#include "io/image.h"
#include "pipeline/pipeline.h"
#include "scene/obj_loader.h"
#include "support/mesh_checks.h"
#include "support/run.h"

namespace penumbra {
namespace {

/// The largest |interpolated - solved| / (tol (B + floor)) over the full
/// mesh's vertices that are not on a D0 line (their copies' sides differ).
double worst_over_bound(const LitScene& full, const Mesh& simple, double tol, double floor) {
  std::vector<std::vector<int>> tris(full.scene.polygons.size());
  for (std::size_t t = 0; t < simple.triangle_count(); ++t) tris[std::size_t(simple.triangle_polygon[t])].push_back(int(t));
  std::vector<std::unique_ptr<MeshLocator>> locators;
  for (std::size_t p = 0; p < tris.size(); ++p)
    locators.push_back(std::make_unique<MeshLocator>(simple, Frame::from_polygon(full.scene.polygons[p].vertices), tris[p]));
  double worst = 0;
  for (std::size_t v = 0; v < full.mesh.vertex_count(); ++v) {
    if (length(full.mesh.side_of(v)) > 0) continue;
    const int p = full.mesh.vertex_polygon[v];
    const MeshLocator::Hit h = locators[std::size_t(p)]->locate(full.mesh.positions[v], HUGE_VAL);
    if (h.triangle < 0) {
      ADD_FAILURE() << "vertex " << v << " lies in no triangle of the simplified polygon " << p;
      continue;
    }
    const auto& f = simple.triangles[std::size_t(h.triangle)];
    for (int c = 0; c < 3; ++c) {
      double b = 0;
      for (int k = 0; k < 3; ++k) b += h.l[k] * double(simple.radiosity[std::size_t(f[std::size_t(k)])][c]);
      const double solved = double(full.mesh.radiosity[v][c]);
      worst = std::max(worst, std::abs(b - solved) / (tol * (solved + floor)));
    }
  }
  return worst;
}

TEST(Simplify, KeepsTheLightWithinTheBoundWithFewerTriangles) {
  for (const char* name : {"cornell_box", "table_room"}) {
    std::vector<std::string> warnings;
    const LitScene full = run_mesh_stage(test::source_path(std::string("scenes/") + name + ".obj"), {});
    const double tol = 0.02;
    const SimplifyResult s = simplify_lit_mesh(full, tol);
    double mean = 0;
    for (const Rgb& b : full.mesh.radiosity) mean += double(b.mean());
    const double floor = 0.01 * mean / double(full.mesh.vertex_count());
    const double worst = worst_over_bound(full, s.mesh, tol, floor);
    EXPECT_LE(worst, 1.0 + 1e-4) << name << ": a vertex removed lies outside the bound";
    test::expect_valid_partition(full.scene, s.mesh, name, {full.scene.size() * 1e-9, 1e-9, 0});
    EXPECT_EQ(test::count_t_vertices(full.scene, s.mesh, full.scene.size() * 1e-9), 0u) << name;
    const double kept = double(s.triangles_after) / double(s.triangles_before);
    std::printf("[ figures  ] %s --simplify %g: %zu of %zu triangles kept (%.1f %%), worst %.3f of the bound\n", name,
                tol, s.triangles_after, s.triangles_before, 100 * kept, worst);
    const CameraSpec cam = resolve_camera(full.scene.path, "", 128, 128);
    const double image = mean_relative_error(downsample(render_lit_mesh(s.mesh, cam, 4), 8),
                                             downsample(render_lit_mesh(full.mesh, cam, 4), 8));
    std::printf("[ figures  ] %s: the image moves by %.4f over 8x8 blocks\n", name, image);
    EXPECT_LT(image, tol / 2) << name;  // measured 0.0017 (Cornell) and 0.0052 (table) here
    // Measured 0.302 (Cornell) and 0.284 (table) when this landed.
    EXPECT_LE(kept, 1.1 * (std::string(name) == "cornell_box" ? 0.302 : 0.284)) << name;
  }
}

}  // namespace
}  // namespace penumbra
