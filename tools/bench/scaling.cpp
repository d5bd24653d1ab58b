// Scaling benchmarks: full-pipeline (mesh stage) time and peak memory versus
// the number of occluders under one light, and versus the number of polygons
// of a finely tessellated room with nothing in it. Each configuration runs in
// a child process, so its peak resident memory (getrusage of the child) is
// its own. tools/scaling.sh runs them and fits the growth exponents.
#include <benchmark/benchmark.h>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>

#include "pipeline/pipeline.h"
#include "util/log.h"

namespace penumbra {
namespace {

int add_material(Scene& s, const std::string& name, Rgb kd, Rgb ke = {}) {
  s.materials.push_back({name, kd, ke});
  return int(s.materials.size()) - 1;
}

void add_quad(Scene& s, std::vector<Vec3> v, int material) {
  ScenePolygon p;
  p.vertices = std::move(v);
  p.material = material;
  p.obj_face = int(s.polygons.size());
  p.line = p.obj_face + 1;
  p.update_geometry();
  s.polygons.push_back(std::move(p));
}

/// Axis-aligned box with outward faces, bottom included.
void add_box(Scene& s, Vec3 lo, Vec3 hi, int m) {
  const Vec3 p[8] = {{lo.x, lo.y, lo.z}, {hi.x, lo.y, lo.z}, {hi.x, hi.y, lo.z}, {lo.x, hi.y, lo.z},
                     {lo.x, lo.y, hi.z}, {hi.x, lo.y, hi.z}, {hi.x, hi.y, hi.z}, {lo.x, hi.y, hi.z}};
  const int f[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4}, {2, 3, 7, 6}, {1, 2, 6, 5}, {0, 4, 7, 3}};
  for (const auto& k : f) add_quad(s, {p[k[0]], p[k[1]], p[k[2]], p[k[3]]}, m);
}

/// A 10 x 10 floor, a 2 x 2 light 8 above it, and `n` boxes (0.6 wide,
/// floating 1 to 1.6 above the floor) on a grid under the light.
Scene occluder_scene(int n) {
  Scene s;
  s.path = "<occluders " + std::to_string(n) + ">";
  const int white = add_material(s, "white", {0.6f, 0.6f, 0.6f});
  const int light = add_material(s, "light", {0, 0, 0}, {10, 10, 10});
  add_quad(s, {{0, 0, 0}, {0, 0, 10}, {10, 0, 10}, {10, 0, 0}}, white);
  add_quad(s, {{4, 8, 4}, {6, 8, 4}, {6, 8, 6}, {4, 8, 6}}, light);
  const int side = int(std::ceil(std::sqrt(double(n))));
  for (int i = 0; i < n; ++i) {
    const double x = 1.5 + 7.0 * (i % side + 0.5) / side, z = 1.5 + 7.0 * (i / side + 0.5) / side;
    add_box(s, {x - 0.3, 1.0, z - 0.3}, {x + 0.3, 1.6, z + 0.3}, white);
  }
  s.obj_face_count = int(s.polygons.size());
  s.finalize();
  return s;
}

/// A closed 10 x 4 x 10 room, each wall tessellated into k x k quads, one
/// ceiling quad emitting: every pair sees every other unoccluded.
Scene tessellated_room(int k) {
  Scene s;
  s.path = "<room " + std::to_string(k) + ">";
  const int white = add_material(s, "white", {0.6f, 0.6f, 0.6f});
  const int light = add_material(s, "light", {0.6f, 0.6f, 0.6f}, {10, 10, 10});
  const Vec3 size{10, 4, 10};
  // Each wall: origin, two edge vectors spanning it (inward normal = u x v).
  struct Wall { Vec3 o, u, v; };
  const Wall walls[6] = {
      {{0, 0, 0}, {0, 0, size.z}, {size.x, 0, 0}},            // floor, +y
      {{0, size.y, 0}, {size.x, 0, 0}, {0, 0, size.z}},       // ceiling, -y
      {{0, 0, 0}, {size.x, 0, 0}, {0, size.y, 0}},            // z = 0, +z
      {{0, 0, size.z}, {0, size.y, 0}, {size.x, 0, 0}},       // z = max, -z
      {{0, 0, 0}, {0, size.y, 0}, {0, 0, size.z}},            // x = 0, +x
      {{size.x, 0, 0}, {0, 0, size.z}, {0, size.y, 0}},       // x = max, -x
  };
  for (int w = 0; w < 6; ++w)
    for (int i = 0; i < k; ++i)
      for (int j = 0; j < k; ++j) {
        const Wall& W = walls[w];
        const Vec3 a = W.o + W.u * (double(i) / k) + W.v * (double(j) / k);
        const Vec3 du = W.u / double(k), dv = W.v / double(k);
        const bool emits = w == 1 && i == k / 2 && j == k / 2;
        add_quad(s, {a, a + du, a + du + dv, a + dv}, emits ? light : white);
      }
  s.obj_face_count = int(s.polygons.size());
  s.finalize();
  return s;
}

struct ChildFigures {
  double seconds = 0, mesh = 0, direct = 0, solve = 0;
  double vertices = 0, partial = 0, segments = 0, links = 0, rays = 0;
};

/// Runs the mesh stage on `make()` in a child process; returns its figures
/// and peak resident memory in MB.
template <class Make>
bool run_in_child(Make make, double max_edge, ChildFigures& fig, double& peak_mb) {
  int fds[2];
  if (pipe(fds) != 0) return false;
  const pid_t pid = fork();
  if (pid == 0) {
    close(fds[0]);
    set_quiet(true);
    set_log_level(LogLevel::error);
    Scene scene = make();
    MeshCommandOptions opt;
    opt.max_edge = max_edge;
    const auto t0 = std::chrono::steady_clock::now();
    const LitScene lit = run_mesh_stage(std::move(scene), opt);
    ChildFigures f;
    f.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    f.mesh = lit.timings.mesh;
    f.direct = lit.timings.direct;
    f.solve = lit.timings.solve;
    f.vertices = double(lit.mesh.vertex_count());
    f.partial = double(lit.pairs.partial);
    f.segments = double(lit.discontinuities.traced[0] + lit.discontinuities.traced[1] + lit.discontinuities.traced[2]);
    f.links = double(lit.solve.links);
    f.rays = double(lit.rays);
    const ssize_t w = write(fds[1], &f, sizeof f);
    _exit(w == ssize_t(sizeof f) ? 0 : 1);
  }
  close(fds[1]);
  if (pid < 0) { close(fds[0]); return false; }
  const ssize_t got = read(fds[0], &fig, sizeof fig);
  close(fds[0]);
  int status = 0;
  rusage ru{};
  wait4(pid, &status, 0, &ru);
  peak_mb = double(ru.ru_maxrss) / 1024.0;
  return got == ssize_t(sizeof fig) && WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

void report(benchmark::State& state, const ChildFigures& f, double peak_mb, double polygons) {
  state.SetIterationTime(f.seconds);
  state.counters["polygons"] = polygons;
  state.counters["peak_MB"] = peak_mb;
  state.counters["mesh_s"] = f.mesh;
  state.counters["direct_s"] = f.direct;
  state.counters["solve_s"] = f.solve;
  state.counters["vertices"] = f.vertices;
  state.counters["partial_pairs"] = f.partial;
  state.counters["segments"] = f.segments;
  state.counters["links"] = f.links;
  state.counters["rays"] = f.rays;
}

void BM_ScalingOccluders(benchmark::State& state) {
  const int n = int(state.range(0));
  for (auto _ : state) {
    ChildFigures f;
    double peak = 0;
    if (!run_in_child([n] { return occluder_scene(n); }, 0.4, f, peak)) {
      state.SkipWithError("child failed");
      return;
    }
    report(state, f, peak, double(2 + 6 * n));
  }
  state.counters["occluders"] = n;
}
BENCHMARK(BM_ScalingOccluders)
    ->Arg(1)->Arg(2)->Arg(4)->Arg(8)->Arg(16)->Arg(32)
    ->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(1);

void BM_ScalingTessellatedRoom(benchmark::State& state) {
  const int k = int(state.range(0));
  for (auto _ : state) {
    ChildFigures f;
    double peak = 0;
    // Elements as fine as the tessellation, so the mesh grows with it.
    if (!run_in_child([k] { return tessellated_room(k); }, 10.0 / k, f, peak)) {
      state.SkipWithError("child failed");
      return;
    }
    report(state, f, peak, 6.0 * k * k);
  }
}
BENCHMARK(BM_ScalingTessellatedRoom)
    ->Arg(2)->Arg(3)->Arg(4)->Arg(6)->Arg(8)->Arg(12)
    ->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace
}  // namespace penumbra
