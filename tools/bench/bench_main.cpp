// Benchmarks (Google Benchmark): never run as timed tests. Run with
//   build/penumbra_bench [--benchmark_filter=REGEX]
#include <benchmark/benchmark.h>

#include <tbb/global_control.h>

#include "meshing/mesher.h"
#include "pipeline/pipeline.h"
#include "radiosity/form_factor.h"
#include "scene/obj_loader.h"
#include "util/log.h"
#include "util/random.h"

namespace penumbra {
namespace {

const Scene& cornell() {
  static const Scene scene = [] {
    set_quiet(true);
    set_log_level(LogLevel::error);
    return load_obj(std::string(PENUMBRA_SOURCE_DIR) + "/scenes/cornell_box.obj");
  }();
  return scene;
}

void BM_PointTriangleFormFactor(benchmark::State& state) {
  const std::array<Vec3, 3> tri{Vec3{0, 1, 0}, Vec3{1, 1, 0.2}, Vec3{0.3, 1.2, 1}};
  Rng rng(1);
  std::vector<Vec3> pts(1024);
  for (auto& p : pts) p = {rng.uniform(), 0, rng.uniform()};
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(point_front_form_factor(pts[i++ & 1023], {0, 1, 0}, tri, {0, -1, 0}));
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_PointTriangleFormFactor);

/// Shadow rays between random points on the Cornell box's floor and its light.
void BM_ShadowRays(benchmark::State& state) {
  const int threads = int(state.range(0));
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
  const Scene& scene = cornell();
  const auto bvh = build_scene_visibility(scene);
  const auto& light = scene.polygons[std::size_t(scene.lights[0])];
  Rng rng(2);
  std::vector<Segment> segs(1 << 18);
  for (auto& s : segs) {
    s.a = {rng.uniform() * 550, 0, rng.uniform() * 559};
    s.b = light.vertices[0] + (light.vertices[1] - light.vertices[0]) * rng.uniform() +
          (light.vertices[3] - light.vertices[0]) * rng.uniform();
  }
  std::vector<std::uint8_t> out(segs.size());
  for (auto _ : state) {
    bvh->occluded(segs, out);
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * std::int64_t(segs.size()));
}
BENCHMARK(BM_ShadowRays)->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

void BM_UniformMeshCornell(benchmark::State& state) {
  MeshingOptions opt;
  opt.max_edge = double(state.range(0));
  std::size_t tris = 0;
  for (auto _ : state) tris = mesh_uniform(cornell(), opt).triangle_count();
  state.counters["triangles"] = double(tris);
}
BENCHMARK(BM_UniformMeshCornell)->Arg(80)->Arg(40)->Arg(20)->Unit(benchmark::kMillisecond);

void BM_CornellMeshStage(benchmark::State& state) {
  MeshCommandOptions opt;
  opt.max_edge = double(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(run_mesh_stage(cornell(), opt).mesh.radiosity.data());
}
BENCHMARK(BM_CornellMeshStage)->Arg(80)->Arg(40)->UseRealTime()->Unit(benchmark::kSecond)->Iterations(1);

void BM_RenderLitMesh(benchmark::State& state) {
  MeshCommandOptions opt;
  opt.max_edge = 80;
  static const LitScene lit = run_mesh_stage(cornell(), opt);
  CameraSpec cam = load_camera(std::string(PENUMBRA_SOURCE_DIR) + "/scenes/cornell_box.camera.json");
  for (auto _ : state) benchmark::DoNotOptimize(render_lit_mesh(lit.mesh, cam, int(state.range(0))).pixels.data());
}
BENCHMARK(BM_RenderLitMesh)->Arg(1)->Arg(4)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace penumbra

BENCHMARK_MAIN();
