// The reference path tracer against closed form (the furnace), and the
// radiosity pipeline against the path tracer on the Cornell box.
#include <gtest/gtest.h>

#include "pipeline/pipeline.h"
#include "render/path_tracer.h"
#include "scene/obj_loader.h"
#include "support/run.h"

namespace penumbra {
namespace {

TEST(PathTracer, FurnaceRadianceIsEOverPiTimesOneMinusRho) {
  // Inside a closed box of uniform emission E and reflectance rho, every
  // surface has radiance L = E / (pi (1 - rho)); Russian roulette keeps the
  // estimator unbiased, so the image mean converges to it.
  const Scene scene = load_obj(test::source_path("scenes/analytic/closed_box.obj"));
  const auto bvh = build_scene_visibility(scene);
  CameraSpec spec = load_camera(test::source_path("scenes/analytic/closed_box.camera.json"));
  PathTracerOptions opt;
  opt.spp = 64;
  const Image img = path_trace(scene, *bvh, PinholeCamera(spec, 32, 32), opt);
  const double rho = scene.materials[0].reflectance.g;
  const double expect = scene.materials[0].emitted_radiosity().g / (kPi * (1 - rho));
  double sum = 0;
  for (const Rgb& p : img.pixels) sum += double(p.g);
  EXPECT_NEAR(sum / double(img.pixels.size()), expect, 0.01 * expect);
}

TEST(PathTracer, DeterministicForASeed) {
  const Scene scene = load_obj(test::source_path("scenes/cornell_box.obj"));
  const auto bvh = build_scene_visibility(scene);
  const CameraSpec spec = load_camera(test::source_path("scenes/cornell_box.camera.json"));
  PathTracerOptions opt;
  opt.spp = 4;
  const PinholeCamera cam(spec, 24, 24);
  const Image a = path_trace(scene, *bvh, cam, opt), b = path_trace(scene, *bvh, cam, opt);
  EXPECT_EQ(a.pixels, b.pixels);
}

TEST(Pipeline, CornellRadiosityMatchesThePathTracer) {
  // Reference: 128 x 128 at 512 spp (its own noise is about 1.5 % per pixel,
  // 0.3 % over 8 x 8 blocks). Radiosity: uniform mesh with 60 mm edges.
  // Measured: block error 1.1 %, mean ratio 0.996, per-pixel error 2.9 %
  // (silhouette pixels and the reference's noise dominate the last figure).
  const std::string path = test::source_path("scenes/cornell_box.obj");
  const Scene scene = load_obj(path);
  const auto bvh = build_scene_visibility(scene);
  CameraSpec spec = load_camera(test::source_path("scenes/cornell_box.camera.json"));
  spec.width = spec.height = 128;
  PathTracerOptions pt;
  pt.spp = 512;
  const Image ref = path_trace(scene, *bvh, PinholeCamera(spec, spec.width, spec.height), pt);

  MeshCommandOptions mo;
  mo.max_edge = 60;
  const LitScene lit = run_mesh_stage(path, mo);
  const Image img = render_lit_mesh(lit.mesh, spec, 16);

  double sa = 0, sb = 0;
  for (std::size_t i = 0; i < img.pixels.size(); ++i) {
    sa += double(img.pixels[i].sum());
    sb += double(ref.pixels[i].sum());
  }
  EXPECT_NEAR(sa / sb, 1.0, 0.015);
  EXPECT_LT(mean_relative_error(downsample(img, 8), downsample(ref, 8)), 0.02);
  EXPECT_LT(mean_relative_error(img, ref), 0.05);
}

}  // namespace
}  // namespace penumbra
