// Benchmarks (Google Benchmark): never run as timed tests. Run with
//   build/penumbra_bench [--benchmark_filter=REGEX]
#include <benchmark/benchmark.h>

#include <algorithm>
#include <vector>

#include <tbb/global_control.h>

#include "geometry/mesh_locator.h"
#include "meshing/backprojection.h"
#include "meshing/discontinuity.h"
#include "meshing/events_internal.h"
#include "meshing/mesher.h"
#include "pipeline/pipeline.h"
#include "radiosity/form_factor.h"
#include "scene/obj_loader.h"
#include "support/meshes.h"
#include "support/scene_builder.h"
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

/// Exact visible part of the Cornell light seen from floor points, through
/// the blocks (backprojection: projection, polygon difference, contour
/// factor of what is left).
void BM_VisiblePartOfLight(benchmark::State& state) {
  const Scene& scene = cornell();
  const PairTable pairs(scene);
  const int light = scene.lights[0];
  const std::vector<int>* occ = pairs.occluders(light, 0);  // the floor
  std::vector<int> occluders = occ ? *occ : std::vector<int>{};
  Rng rng(3);
  std::vector<Vec3> pts(1024);
  for (auto& p : pts) p = {rng.uniform() * 550, 0, rng.uniform() * 559};
  std::size_t i = 0;
  for (auto _ : state)
    benchmark::DoNotOptimize(visible_light_factor(scene, pts[i++ & 1023], {0, 1, 0}, light, occluders).factor);
  state.SetItemsProcessed(state.iterations());
  state.counters["occluders"] = double(occluders.size());
}
BENCHMARK(BM_VisiblePartOfLight)->Unit(benchmark::kMicrosecond);

/// The rectangle [x0, x1] x [y0, y1] at height z, facing +z (or -z when `down`).
std::vector<Vec3> rect(double x0, double x1, double y0, double y1, double z, bool down) {
  std::vector<Vec3> v{{x0, y0, z}, {x1, y0, z}, {x1, y1, z}, {x0, y1, z}};
  if (down) std::reverse(v.begin(), v.end());
  return v;
}

/// A floor (polygon 0, z = 0, facing up), a unit square light at z = 1
/// facing down (1) and two overlapping horizontal occluders at z = 0.3 and
/// 0.6 (2, 3): the configuration of the backprojection unit tests.
const Scene& two_occluders() {
  static const Scene scene = [] {
    test::SceneBuilder b;
    const int white = b.material("white", {0.5f, 0.5f, 0.5f});
    const int lamp = b.material("lamp", {0, 0, 0}, {1, 1, 1});
    b.polygon(rect(-2, 2, -2, 2, 0, false), white);
    b.polygon(rect(-0.5, 0.5, -0.5, 0.5, 1, true), lamp);
    b.polygon(rect(-0.3, 0.1, -0.3, 0.2, 0.3, false), white);
    b.polygon(rect(-0.1, 0.3, -0.1, 0.4, 0.6, false), white);
    Scene s = b.build();
    s.path = "<two occluders>";
    return s;
  }();
  return scene;
}

/// Visible part of the light of two_occluders(): state.range(0) = 0 over a
/// 60 x 60 grid of floor points ([-1.5, 1.5]^2: lit, penumbra and umbra);
/// 1 at one point under one occluder (one projection over the light: a
/// convex cut, no arrangement); 2 at one point under both (two overlapping
/// projections: Boolean union and difference).
void BM_VisiblePartOfLightTwoOccluders(benchmark::State& state) {
  const Scene& scene = two_occluders();
  const std::vector<int> occluders{2, 3};
  std::vector<Vec3> pts;
  if (state.range(0) == 0) {
    for (int i = 0; i < 60; ++i)
      for (int j = 0; j < 60; ++j) pts.push_back({-1.5 + 3.0 * i / 60, -1.5 + 3.0 * j / 60, 0});
  } else {
    pts.push_back(state.range(0) == 1 ? Vec3{0.5, 0.5, 0} : Vec3{0.05, 0.02, 0});
  }
  std::size_t i = 0;
  for (auto _ : state)
    benchmark::DoNotOptimize(visible_light_factor(scene, pts[i++ % pts.size()], {0, 0, 1}, 1, occluders).factor);
  state.SetItemsProcessed(state.iterations());
  state.SetLabel(state.range(0) == 0 ? "60x60 floor grid" : state.range(0) == 1 ? "under one occluder" : "under two");
}
BENCHMARK(BM_VisiblePartOfLightTwoOccluders)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMicrosecond);

/// Visible part of a 0.6 m square light at z = 1 over a 60 x 60 grid of
/// floor points ([-0.6, 0.6]^2: umbra, penumbra, lit) under a closed UV
/// sphere of state.range(0) rings x 2 range(0) segments (r = 0.2 at
/// z = 0.5): hundreds of pieces whose front and back halves overlap.
void BM_VisiblePartOfLightSphere(benchmark::State& state) {
  const int rings = int(state.range(0));
  test::SceneBuilder b;
  const int white = b.material("white", {0.5f, 0.5f, 0.5f});
  const int lamp = b.material("lamp", {0, 0, 0}, {1, 1, 1});
  b.polygon(rect(-2, 2, -2, 2, 0, false), white);
  b.polygon(rect(-0.3, 0.3, -0.3, 0.3, 1, true), lamp);
  for (auto& t : test::uv_sphere({0, 0, 0.5}, 0.2, rings, 2 * rings)) b.polygon(std::move(t), white);
  const Scene scene = b.build();
  std::vector<int> occluders;
  for (int k = 2; k < int(scene.polygons.size()); ++k) occluders.push_back(k);
  std::vector<Vec3> pts;
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 60; ++j) pts.push_back({-0.6 + 1.2 * i / 60, -0.6 + 1.2 * j / 60, 0});
  std::size_t i = 0;
  for (auto _ : state)
    benchmark::DoNotOptimize(visible_light_factor(scene, pts[i++ % pts.size()], {0, 0, 1}, 1, occluders).factor);
  state.SetItemsProcessed(state.iterations());
  state.counters["triangles"] = double(occluders.size());
}
BENCHMARK(BM_VisiblePartOfLightSphere)->Arg(8)->Arg(16)->Arg(32)->Unit(benchmark::kMicrosecond);

/// A VE wedge (light vertex x occluder edge) traced onto a receiver: the
/// wedge plane, its region, and the clipped trace.
void BM_WedgePlaneTrace(benchmark::State& state) {
  const std::vector<Vec3> floor{{0, 0, 0}, {0, 0, 10}, {10, 0, 10}, {10, 0, 0}};
  const events::ReceiverClip clip(floor, 1e-9);
  Rng rng(4);
  struct Wedge { Vec3 v, a, b; };
  std::vector<Wedge> w(256);
  for (auto& x : w)
    x = {{4 + rng.uniform() * 2, 8, 4 + rng.uniform() * 2},
         {2 + rng.uniform() * 2, 4, 2 + rng.uniform() * 6},
         {6 + rng.uniform() * 2, 4, 2 + rng.uniform() * 6}};
  std::size_t i = 0, pieces = 0;
  for (auto _ : state) {
    const Wedge& x = w[i++ & 255];
    Vec3 n;
    if (!events::wedge_normal(x.v, x.a, x.b, 1e-12, n)) continue;
    const auto region = events::ve_region(x.v, x.a, x.b, n);
    pieces += clip.trace_plane(n, x.v, region).size();
  }
  benchmark::DoNotOptimize(pieces);
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_WedgePlaneTrace);

/// Events, arrangements and constrained triangulations of every receiver of
/// the Cornell box (per-stage seconds as counters, per shadowed receiver).
void BM_DiscontinuityMeshCornell(benchmark::State& state) {
  const Scene& scene = cornell();
  const auto bvh = build_scene_visibility(scene);
  const PairTable pairs(scene);
  MeshingOptions opt;
  opt.max_edge = double(state.range(0));
  DiscontinuityStats st;
  std::size_t tris = 0;
  for (auto _ : state) {
    DiscontinuityMesh dm = mesh_discontinuity(scene, *bvh, pairs, opt, {});
    st = dm.stats;
    tris = dm.mesh.triangle_count();
  }
  std::size_t receivers = 0;
  for (std::size_t r = 0; r < scene.polygons.size(); ++r)
    for (int l : scene.lights) receivers += pairs(l, int(r)) == PairClass::partial;
  const double per = receivers > 0 ? 1e3 / double(receivers) : 0;
  state.counters["events_ms_per_receiver"] = st.events_s * per;
  state.counters["arrangement_ms_per_receiver"] = st.arrangement_s * per;
  state.counters["triangulation_ms_per_receiver"] = st.triangulation_s * per;
  state.counters["shadowed_receivers"] = double(receivers);
  state.counters["triangles"] = double(tris);
}
BENCHMARK(BM_DiscontinuityMeshCornell)->Arg(80)->Arg(40)->Unit(benchmark::kMillisecond);

/// The solve alone on a fixed Cornell mesh: hierarchical with 1 and 2
/// bounces (their difference is one Jacobi sweep plus nothing else: links
/// are refined the same way) and converged; shooting converged for scale.
void BM_SolveCornell(benchmark::State& state) {
  const Scene& scene = cornell();
  const auto bvh = build_scene_visibility(scene);
  const PairTable pairs(scene);
  MeshingOptions mo;
  mo.max_edge = 60;
  static const Mesh base = mesh_discontinuity(scene, *bvh, pairs, mo, {}).mesh;
  MeshCommandOptions options;
  static const std::vector<RgbD> direct =
      direct_irradiance(scene, base, *bvh, pairs, direct_options(options, scene, pairs));
  options.solver.method = state.range(0) == 0 ? SolverMethod::hierarchical : SolverMethod::shooting;
  options.solver.bounces = int(state.range(1));
  const SolverOptions so = solver_options(options, mo.max_edge);
  SolveResult r;
  for (auto _ : state) {
    Mesh m = base;
    r = solve_radiosity(scene, m, *bvh, pairs, direct, so);
  }
  state.counters["iterations"] = r.iterations;
  state.counters["links"] = double(r.links);
  state.counters["elements"] = double(r.elements);
  state.SetLabel(r.method);
}
BENCHMARK(BM_SolveCornell)
    ->Args({0, 1})->Args({0, 2})->Args({0, -1})->Args({1, -1})
    ->UseRealTime()->Unit(benchmark::kMillisecond)->Iterations(1);

/// The README's main job without file output: load, mesh, direct, solve and
/// a 512x512 render at 4 spp.
void BM_CornellFullPipeline(benchmark::State& state) {
  const std::string path = std::string(PENUMBRA_SOURCE_DIR) + "/scenes/cornell_box.obj";
  const CameraSpec cam = load_camera(std::string(PENUMBRA_SOURCE_DIR) + "/scenes/cornell_box.camera.json");
  for (auto _ : state) {
    const LitScene lit = run_mesh_stage(path, {});
    benchmark::DoNotOptimize(render_lit_mesh(lit.mesh, cam, 4).pixels.data());
  }
}
BENCHMARK(BM_CornellFullPipeline)->UseRealTime()->Unit(benchmark::kSecond)->Iterations(3);

/// Point location on the graded square: Arg 0, points uniform over it;
/// Arg 1, points within 1e-3 of the line, where the triangles crowd.
void BM_MeshLocatorGraded(benchmark::State& state) {
  static const Mesh mesh = test::graded_square();
  std::vector<int> tris(mesh.triangle_count());
  for (std::size_t t = 0; t < tris.size(); ++t) tris[t] = int(t);
  const MeshLocator locator(mesh, Frame::from_normal({0, 0, 0}, {0, 0, 1}), tris);
  Rng rng(3);
  std::vector<Vec3> pts(4096);
  for (auto& p : pts) p = {rng.uniform(), state.range(0) == 0 ? rng.uniform() : 1e-3 * rng.uniform(), 0};
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(locator.locate(pts[i++ & 4095], HUGE_VAL).triangle);
  state.SetItemsProcessed(state.iterations());
  state.counters["triangles"] = double(mesh.triangle_count());
}
BENCHMARK(BM_MeshLocatorGraded)->Arg(0)->Arg(1);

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
