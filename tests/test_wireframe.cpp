// render --wireframe (draw_wireframe, wire_edges): edges are drawn where they
// are seen and hidden behind surfaces, and the shadow boundaries of a solved
// scene come on top in their kind's colour.
#include <gtest/gtest.h>

#include "io/image.h"
#include "pipeline/pipeline.h"
#include "render/camera.h"
#include "render/renderer.h"
#include "support/run.h"

namespace penumbra {
namespace {

/// A 10 x 10 grid of squares on z = 0 and, in front of its middle, one
/// square of two triangles at z = 1, both facing the eye on +z.
Mesh grid_and_screen() {
  Mesh m;
  const int n = 10;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) m.positions.push_back({i * 0.4 - 2, j * 0.4 - 2, 0});
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i;
      m.triangles.push_back({a, a + 1, a + n + 2});
      m.triangles.push_back({a, a + n + 2, a + n + 1});
    }
  const int s = int(m.positions.size());
  for (const Vec3& p : {Vec3{-0.8, -0.8, 1}, Vec3{0.8, -0.8, 1}, Vec3{0.8, 0.8, 1}, Vec3{-0.8, 0.8, 1}}) m.positions.push_back(p);
  m.triangles.push_back({s, s + 1, s + 2});
  m.triangles.push_back({s, s + 2, s + 3});
  m.vertex_polygon.assign(m.positions.size(), 0);
  m.triangle_polygon.assign(m.triangles.size(), 0);
  m.radiosity.assign(m.positions.size(), Rgb(1.0f));
  return m;
}

TEST(Wireframe, EdgesBehindASurfaceStayHidden) {
  const Mesh m = grid_and_screen();
  CameraSpec spec;
  spec.eye = {0, 0, 6};
  spec.look_at = {0, 0, 0};
  spec.fov_y_deg = 45;
  spec.width = spec.height = 200;
  Image img(200, 200);
  overlay_wireframe(img, *build_mesh_visibility(m), spec, wire_edges(m, nullptr));
  const PinholeCamera cam(spec, 200, 200);
  double x0, y0, x1, y1;
  ASSERT_TRUE(cam.project({-0.8, 0.8, 1}, x0, y0) && cam.project({0.8, -0.8, 1}, x1, y1));
  int inside = 0, outside = 0;
  for (int y = 0; y < 200; ++y)
    for (int x = 0; x < 200; ++x) {
      const bool drawn = img.at(x, y).luminance() > 0;
      const bool in_screen = x > x0 + 2 && x < x1 - 2 && y > y0 + 2 && y < y1 - 2;
      const bool near_diagonal = std::abs((x - x0) - (y1 - y)) <= 3;  // the screen's own diagonal edge
      if (in_screen && !near_diagonal) inside += drawn;
      if (!in_screen && (x < x0 - 2 || x > x1 + 2 || y < y0 - 2 || y > y1 + 2)) outside += drawn;
    }
  EXPECT_EQ(inside, 0) << "grid edges drawn through the screen in front of them";
  EXPECT_GT(outside, 500) << "the grid's edges around the screen";
}

TEST(Wireframe, ShadowBoundariesComeInTheirKindsColours) {
  test::TempDir dir;
  const test::RunResult plain = test::run_penumbra("render '" + test::source_path("scenes/box_on_floor.obj") + "' -o '" +
                                                 dir.file("a.exr") + "' --width 96 --height 96 --quiet",
                                             dir);
  const test::RunResult wire = test::run_penumbra("render '" + test::source_path("scenes/box_on_floor.obj") + "' -o '" +
                                                dir.file("b.exr") + "' --width 96 --height 96 --wireframe --quiet",
                                            dir);
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  ASSERT_EQ(wire.exit_code, 0) << wire.err;
  const Image a = read_exr(dir.file("a.exr")), b = read_exr(dir.file("b.exr"));
  int changed = 0, red = 0, green = 0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) {
    const Rgb& p = b.pixels[i];
    changed += !(p == a.pixels[i]);
    red += p.r > 4 * (p.g + p.b) && p.r > 0;
    green += p.g > 4 * (p.r + p.b) && p.g > 0;
  }
  EXPECT_GT(changed, int(a.pixels.size()) / 20);
  EXPECT_LT(changed, int(a.pixels.size()) * 3 / 4);
  EXPECT_GT(red, 5) << "the box's contact line (D0)";
  EXPECT_GT(green, 5) << "the penumbra's boundaries (D2)";
}

}  // namespace
}  // namespace penumbra
