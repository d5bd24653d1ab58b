// The radiosity solve against closed-form answers: the furnace (a closed box
// of uniform emission and reflectance reaches B = E / (1 - rho) everywhere),
// energy balance, bounce counting, and agreement of the solvers.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <ostream>
#include <vector>

#include <tbb/global_control.h>

#include "pipeline/pipeline.h"
#include "radiosity/form_factor.h"
#include "scene/obj_loader.h"
#include "support/ratchet.h"
#include "support/run.h"
#include "support/scene_builder.h"

namespace penumbra {
namespace {

using test::SceneBuilder;

Scene furnace_box(float rho, float le) {
  SceneBuilder sb;
  const int m = sb.material("furnace", {rho, rho, rho}, {le, le, le});
  sb.box({0, 0, 0}, {1, 1, 1}, m, /*inward=*/true);
  return sb.build();
}

MeshCommandOptions options(double max_edge, double tol = 1e-6) {
  MeshCommandOptions o;
  o.max_edge = max_edge;
  o.solver.tolerance = tol;
  return o;
}

std::string solver_name(SolverMethod m) {
  switch (m) {
    case SolverMethod::hierarchical: return "hierarchical";
    case SolverMethod::shooting: return "shooting";
    case SolverMethod::gathering: return "gathering";
  }
  return "unknown";
}

}  // namespace

/// How gtest prints a solver in the test list and in failures (found by
/// argument-dependent lookup, so in the enum's namespace).
void PrintTo(SolverMethod m, std::ostream* os) { *os << solver_name(m); }

namespace {

class Furnace : public ::testing::TestWithParam<std::tuple<float, SolverMethod>> {};

TEST_P(Furnace, ClosedBoxReachesEOverOneMinusRho) {
  const auto [rho, method] = GetParam();
  const float le = float(1.0 / kPi);  // E = 1
  MeshCommandOptions o = options(0.2);
  o.solver.method = method;
  const LitScene lit = run_mesh_stage(furnace_box(rho, le), o);
  const double expect = 1.0 / (1.0 - double(rho));
  double worst = 0;
  for (const Rgb& b : lit.mesh.radiosity)
    for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(double(b[c]) - expect) / expect);
  EXPECT_LT(worst, 1e-3) << "rho " << rho;
  // Closed: nothing escapes; everything emitted is absorbed.
  EXPECT_NEAR(lit.solve.absorbed.mean(), lit.solve.emitted.mean(), 1e-3 * lit.solve.emitted.mean());
  EXPECT_LT(lit.solve.escaped.mean(), 1e-6 * lit.solve.emitted.mean());
}

INSTANTIATE_TEST_SUITE_P(Reflectances, Furnace,
                         ::testing::Combine(::testing::Values(0.3f, 0.5f, 0.8f),
                                            ::testing::Values(SolverMethod::hierarchical,
                                                              SolverMethod::shooting,
                                                              SolverMethod::gathering)),
                         [](const auto& info) {
                           return solver_name(std::get<1>(info.param)) + "_rho" +
                                  std::to_string(int(std::get<0>(info.param) * 10));
                         });

TEST(Solver, ZeroBouncesIsEmissionPlusDirect) {
  // Furnace box with no bounces: B = E + rho * E (the direct light of the
  // other five faces, whose factors sum to exactly 1 from any point).
  MeshCommandOptions o = options(0.25);
  o.solver.bounces = 0;
  const LitScene lit = run_mesh_stage(furnace_box(0.5f, float(1.0 / kPi)), o);
  for (const Rgb& b : lit.mesh.radiosity) EXPECT_NEAR(b.r, 1.5f, 2e-6f);
  EXPECT_EQ(lit.solve.iterations, 0);
}

class Bounces : public ::testing::TestWithParam<SolverMethod> {};

TEST_P(Bounces, EachBounceAddsTheNextTermOfTheSeries) {
  // In the furnace, bounce k adds rho^(k+1) E: B_N = E (1 + rho + ... + rho^(N+1)).
  for (int n : {1, 2, 5}) {
    MeshCommandOptions o = options(0.25);
    o.solver.bounces = n;
    o.solver.method = GetParam();
    const LitScene lit = run_mesh_stage(furnace_box(0.5f, float(1.0 / kPi)), o);
    double expect = 0;
    for (int k = 0; k <= n + 1; ++k) expect += std::pow(0.5, k);
    for (const Rgb& b : lit.mesh.radiosity) ASSERT_NEAR(b.g, expect, 1e-5) << n << " bounces";
  }
}

// A huge bounce count ends when the light has died out (a sweep changes
// nothing, a bounce underflows), with the series' limit E / (1 - rho), and
// no sooner than the light has.
TEST_P(Bounces, AHugeCountStopsWhenNothingIsLeftToBounce) {
  MeshCommandOptions o = options(0.25);
  o.solver.bounces = 2000000000;
  o.solver.method = GetParam();
  const LitScene lit = run_mesh_stage(furnace_box(0.5f, float(1.0 / kPi)), o);
  for (const Rgb& b : lit.mesh.radiosity) ASSERT_NEAR(b.g, 2.0, 1e-5);
  if (GetParam() == SolverMethod::hierarchical) {
    EXPECT_LT(lit.solve.iterations, 5000) << "ran on after the sweeps stopped changing anything";
    EXPECT_GT(lit.solve.iterations, 40) << "stopped while 0.5^k was still above double's resolution";
  }
}

INSTANTIATE_TEST_SUITE_P(Solvers, Bounces,
                         ::testing::Values(SolverMethod::hierarchical, SolverMethod::shooting),
                         [](const auto& info) { return solver_name(info.param); });

// One bounce onto a wall, against quadrature: a small light above a floor
// and a wall standing clear of it, facing the floor; nothing blocks. With
// one bounce the wall's indirect irradiance is the floor's reflected direct
// light, and the floor's direct light at any point is the light's exact
// point factor: a midpoint rule over the floor (160 x 160, its kernel
// smooth: the wall is 0.7 from the floor at the nearest) gives the truth at
// each wall vertex. The wall's display mesh is much finer than its solution
// elements, so most of its vertices have their indirect light interpolated
// within their element rather than gathered: this holds both. Gathered at
// every vertex: mean error 0.19 %, worst 0.40 %; interpolated where the
// element passes its test: 0.25 % and 1.0 %, inside the interpolation's
// 2 % tolerance.
TEST(Solver, OneBounceOntoAWallMatchesQuadratureAtItsVertices) {
  SceneBuilder sb;
  const float le = 20.0f, rho_floor = 0.5f, rho_wall = 0.5f;
  const int light = sb.material("light", {0, 0, 0}, {le, le, le});
  const int floor = sb.material("floor", {rho_floor, rho_floor, rho_floor});
  const int wall = sb.material("wall", {rho_wall, rho_wall, rho_wall});
  sb.quad({-0.25, -0.25, 2}, {-0.25, 0.25, 2}, {0.25, 0.25, 2}, {0.25, -0.25, 2}, light);  // facing -z
  sb.quad({-2, -2, 0}, {2, -2, 0}, {2, 2, 0}, {-2, 2, 0}, floor);                        // facing +z
  sb.quad({2.5, -2, 0.5}, {2.5, -2, 2.5}, {2.5, 2, 2.5}, {2.5, 2, 0.5}, wall);           // facing -x
  const Scene scene = sb.build();
  MeshCommandOptions o = options(0.06);
  o.solver.bounces = 1;
  const LitScene lit = run_mesh_stage(scene, o);

  const double e_light = double(le) * kPi;
  const auto& lamp = scene.polygons[0].vertices;
  const int n = 160;
  const double h = 4.0 / n;
  std::vector<std::pair<Vec3, double>> floor_points;  // point, reflected power rho H A
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const Vec3 y{-2 + (i + 0.5) * h, -2 + (j + 0.5) * h, 0};
      floor_points.push_back({y, double(rho_floor) * e_light * point_polygon_form_factor(y, {0, 0, 1}, lamp) * h * h});
    }
  const Vec3 nw{-1, 0, 0};
  double worst = 0, sum = 0;
  int checked = 0, wall_vertices = 0;
  for (std::size_t v = 0; v < lit.mesh.vertex_count(); ++v) {
    if (lit.mesh.vertex_polygon[v] != 2) continue;
    if (++wall_vertices % 7) continue;
    const Vec3& x = lit.mesh.positions[v];
    double truth = 0;
    for (const auto& [y, power] : floor_points) {
      const Vec3 d = y - x;
      const double r2 = dot(d, d);
      truth += power * dot(nw, d) * -d.z / (kPi * r2 * r2);  // cos at the wall, cos at the floor, / r^2
    }
    const double direct = e_light * point_front_form_factor(x, nw, lamp, {0, 0, -1});
    const double indirect = double(lit.mesh.radiosity[v].g) / double(rho_wall) - direct;
    const double error = std::abs(indirect - truth) / truth;
    worst = std::max(worst, error);
    sum += error;
    ++checked;
  }
  ASSERT_GT(checked, 100);
  std::printf("[ one bounce ] %d wall vertices checked: mean error %.4f, worst %.4f; %zu vertices interpolated\n",
              checked, sum / checked, worst, lit.solve.interpolated_vertices);
  EXPECT_LT(sum / checked, 0.005);
  EXPECT_LT(worst, 0.02);
  EXPECT_GT(lit.solve.interpolated_vertices, std::size_t(wall_vertices / 2));
}

class EnergyBalance : public ::testing::TestWithParam<SolverMethod> {};

TEST_P(EnergyBalance, CornellBoxEmittedIsAbsorbedOrEscapes) {
  // Open box: emitted = absorbed + escaped, up to the discretisation error of
  // point collocation (reciprocity holds only approximately).
  MeshCommandOptions o = options(50, 1e-4);
  o.solver.method = GetParam();
  const LitScene lit = run_mesh_stage(test::source_path("scenes/cornell_box.obj"), o);
  const RgbD& e = lit.solve.emitted;
  const RgbD sum = lit.solve.absorbed + lit.solve.escaped;
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(sum[c], e[c], 0.02 * e[c]) << "channel " << c;
  EXPECT_GT(lit.solve.escaped.mean(), 0.05 * e.mean());  // the open front lets light out
  EXPECT_LT(lit.solve.residual, 1e-4);
}

INSTANTIATE_TEST_SUITE_P(Solvers, EnergyBalance,
                         ::testing::Values(SolverMethod::hierarchical, SolverMethod::shooting),
                         [](const auto& info) { return solver_name(info.param); });

/// Area-weighted mean radiosity of each polygon.
std::vector<double> polygon_means(const Mesh& m, std::size_t polygons) {
  std::vector<double> sum(polygons, 0.0), area(polygons, 0.0);
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    const auto& f = m.triangles[t];
    const double a = m.triangle_area(t);
    double b = 0;
    for (int v : f) b += double(m.radiosity[std::size_t(v)].mean()) / 3.0;
    sum[std::size_t(m.triangle_polygon[t])] += a * b;
    area[std::size_t(m.triangle_polygon[t])] += a;
  }
  for (std::size_t p = 0; p < polygons; ++p) sum[p] /= area[p];
  return sum;
}

TEST(Solver, HierarchicalAgreesWithShootingAndConvergesWithEpsilon) {
  // The dense progressive solve is the independent answer here (on 40 mm
  // elements it agrees with the path tracer to 0.3 % over the image; 60 mm
  // keeps this test quick).
  // Hierarchical radiosity must approach it as its link epsilon falls, each
  // polygon's mean within a few per cent, at a fraction of the links.
  const auto path = test::source_path("scenes/cornell_box.obj");
  MeshCommandOptions shoot = options(60, 1e-4);
  shoot.solver.method = SolverMethod::shooting;
  const LitScene ref = run_mesh_stage(path, shoot);
  const std::size_t np = ref.scene.polygons.size();
  const auto want = polygon_means(ref.mesh, np);
  double previous = HUGE_VAL;
  for (double eps : {5e-5, 5e-6}) {
    MeshCommandOptions o = options(60, 1e-4);
    o.solver.link_epsilon = eps;
    const LitScene h = run_mesh_stage(path, o);
    EXPECT_EQ(h.solve.method, "hierarchical");
    const auto got = polygon_means(h.mesh, np);
    double worst = 0, total = 0;
    for (std::size_t p = 0; p < np; ++p) {
      worst = std::max(worst, std::abs(got[p] - want[p]) / want[p]);
      total += std::abs(got[p] - want[p]) / want[p] / double(np);
    }
    std::printf("link epsilon %.0e: %zu links, mean polygon error %.2f %%, worst %.2f %%\n", eps,
                h.solve.links, 100 * total, 100 * worst);
    EXPECT_LT(worst, 0.12) << "epsilon " << eps;
    EXPECT_LT(total, previous) << "epsilon " << eps;
    previous = total;
    // Far fewer links than the dense solve's element pairs.
    EXPECT_LT(double(h.solve.links), 0.05 * double(ref.solve.elements) * double(ref.solve.elements));
  }
  EXPECT_LT(previous, 0.04);
}

TEST(Solver, ShootingAndGatheringAgree) {
  MeshCommandOptions shoot = options(80, 1e-6), gather = options(80, 1e-6);
  shoot.solver.method = SolverMethod::shooting;
  gather.solver.method = SolverMethod::gathering;
  const auto path = test::source_path("scenes/cornell_box.obj");
  const LitScene a = run_mesh_stage(path, shoot), b = run_mesh_stage(path, gather);
  ASSERT_EQ(a.mesh.radiosity.size(), b.mesh.radiosity.size());
  // Both stop at 1e-6 of the emitted power unconverged; locally that leaves
  // differences of a small fraction of the mean radiosity.
  double mean = 0;
  for (const Rgb& x : b.mesh.radiosity) mean += double(x.mean());
  mean /= double(b.mesh.radiosity.size());
  for (std::size_t v = 0; v < a.mesh.radiosity.size(); ++v)
    for (int c = 0; c < 3; ++c)
      ASSERT_NEAR(a.mesh.radiosity[v][c], b.mesh.radiosity[v][c], 1e-3 * mean) << "vertex " << v;
}

TEST(Solver, IdenticalAtOneAndTwoThreads) {
  const auto path = test::source_path("scenes/cornell_box.obj");
  LitScene one, two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = run_mesh_stage(path, options(60, 1e-3));
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = run_mesh_stage(path, options(60, 1e-3));
  }
  EXPECT_EQ(one.mesh.positions, two.mesh.positions);
  ASSERT_EQ(one.mesh.radiosity.size(), two.mesh.radiosity.size());
  for (std::size_t v = 0; v < one.mesh.radiosity.size(); ++v) ASSERT_EQ(one.mesh.radiosity[v], two.mesh.radiosity[v]);
  EXPECT_EQ(one.rays, two.rays);
}

TEST(Solver, UnoccludedSceneCastsNoShadowRay) {
  // Two facing squares, one a light: nothing lies between them, so direct
  // light is the exact factor and the solve needs no visibility.
  SceneBuilder sb;
  const int light = sb.material("light", {0.0f, 0.0f, 0.0f}, {1, 1, 1});
  const int white = sb.material("white", {0.5f, 0.5f, 0.5f});
  sb.quad({0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}, light);  // faces -z ... fixed below
  sb.quad({0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, white);  // faces +z
  Scene scene = sb.build();
  std::reverse(scene.polygons[0].vertices.begin(), scene.polygons[0].vertices.end());
  scene.polygons[0].update_geometry();
  scene.finalize();
  const LitScene lit = run_mesh_stage(std::move(scene), options(0.2));
  EXPECT_EQ(lit.rays, 0u);
  EXPECT_EQ(lit.pairs.unoccluded, 1u);
  EXPECT_EQ(lit.pairs.partial, 0u);
}

}  // namespace
}  // namespace penumbra

namespace penumbra {
namespace {

TEST(Pairs, WhollyShadowedReceiverIsCountedAsUmbra) {
  // A small floor patch under a plate that hides the whole light from it.
  test::SceneBuilder sb;
  const int light = sb.material("light", {0.0f, 0.0f, 0.0f}, {5, 5, 5});
  const int white = sb.material("white", {0.5f, 0.5f, 0.5f});
  sb.quad({-0.25, 0, -0.25}, {-0.25, 0, 0.25}, {0.25, 0, 0.25}, {0.25, 0, -0.25}, white);  // floor, +y
  sb.quad({-2, 1.5, -2}, {-2, 1.5, 2}, {2, 1.5, 2}, {2, 1.5, -2}, white);                  // plate, +y
  sb.quad({-0.5, 3, -0.5}, {0.5, 3, -0.5}, {0.5, 3, 0.5}, {-0.5, 3, 0.5}, light);          // light, -y
  MeshCommandOptions o;
  o.max_edge = 0.2;
  o.solver.bounces = 0;
  const LitScene lit = run_mesh_stage(sb.build(), o);
  EXPECT_EQ(lit.pairs.umbra, 1u);  // (light, floor)
  EXPECT_EQ(lit.pairs.partial, 0u);
  for (std::size_t v = 0; v < lit.mesh.vertex_count(); ++v)
    if (lit.mesh.vertex_polygon[v] == 0) {
      EXPECT_EQ(lit.mesh.radiosity[v].g, 0.0f);
    }
}

/// A closed 10 x 4 x 10 room (inward walls) with a light under its ceiling
/// and a grid of n x n boxes floating at mid-height (no contacts).
Scene room_of_boxes(int n) {
  SceneBuilder sb;
  const int white = sb.material("white", {0.6f, 0.6f, 0.6f});
  const int lamp = sb.material("lamp", {0, 0, 0}, {8, 8, 8});
  sb.box({-5, 0, -5}, {5, 4, 5}, white, /*inward=*/true);
  sb.polygon(test::horizontal(-1, 1, -1, 1, 3.99, false), lamp);
  const double cell = 8.0 / n;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double x = -4 + (i + 0.5) * cell, z = -4 + (j + 0.5) * cell, h = 0.2 * cell;
      sb.box({x - h, 1.0 + 0.1 * ((i + j) % 3), z - h}, {x + h, 1.6 + 0.1 * ((i * j) % 3), z + h}, white);
    }
  return sb.build();
}

/// A closed 10 x 4 x 10 room (inward walls) with a 2 x 2 light set into
/// its ceiling, flush, so nothing anywhere is occluded: all the light
/// reflected inside lands inside.
Scene room_with_a_flush_light() {
  SceneBuilder sb;
  const int white = sb.material("white", {0.7f, 0.7f, 0.7f});
  const int red = sb.material("red", {0.6f, 0.1f, 0.1f});
  const int lamp = sb.material("lamp", {0, 0, 0}, {20, 20, 20});
  sb.polygon(test::horizontal(-5, 5, -5, 5, 0, true), white);  // floor
  // The ceiling, facing down, as four quads around the light's opening.
  sb.polygon(test::horizontal(-5, 5, -5, -1, 4, false), white);
  sb.polygon(test::horizontal(-5, 5, 1, 5, 4, false), white);
  sb.polygon(test::horizontal(-5, -1, -1, 1, 4, false), white);
  sb.polygon(test::horizontal(1, 5, -1, 1, 4, false), white);
  sb.polygon(test::horizontal(-1, 1, -1, 1, 4, false), lamp);
  sb.quad({-5, 0, -5}, {5, 0, -5}, {5, 4, -5}, {-5, 4, -5}, white);  // back, +z
  sb.quad({-5, 0, 5}, {-5, 4, 5}, {5, 4, 5}, {5, 0, 5}, white);      // front, -z
  sb.quad({-5, 0, -5}, {-5, 4, -5}, {-5, 4, 5}, {-5, 0, 5}, red);    // left, +x
  sb.quad({5, 0, -5}, {5, 0, 5}, {5, 4, 5}, {5, 4, -5}, white);      // right, -x
  return sb.build();
}

/// A 4 x 4 floor under a 1 m light at 3 m with a 1.6 x 1.2 red rug on it,
/// the rug's plane `lift` above the floor's.
Scene floor_with_rug(const test::TempDir& dir, double lift) {
  dir.write("rug.mtl", "newmtl white\nKd 0.5 0.5 0.5\nnewmtl red\nKd 0.6 0.1 0.1\n"
                       "newmtl light\nKd 0 0 0\nKe 10 10 10\n");
  const std::string y = std::to_string(lift);
  return load_obj(dir.write("rug.obj", "mtllib rug.mtl\n"
                                       "v -2 0 -2\nv 2 0 -2\nv 2 0 2\nv -2 0 2\n"
                                       "v -0.8 " + y + " -0.6\nv 0.8 " + y + " -0.6\nv 0.8 " + y + " 0.6\nv -0.8 " +
                                       y + " 0.6\n"
                                       "v -0.5 3 -0.5\nv 0.5 3 -0.5\nv 0.5 3 0.5\nv -0.5 3 0.5\n"
                                       "usemtl white\nf 1 4 3 2\nusemtl red\nf 5 8 7 6\nusemtl light\nf 9 10 11 12\n"));
}

TEST(Solver, ARugOnTheFloorAbsorbsWhatARugJustAboveItDoes) {
  // Coplanar with the floor, the rug covers it: the floor under it is left
  // out (a rug lifted off the floor shades it, to the same effect). Both
  // being lit over the overlap gained 17 % of the absorbed power. Shooting,
  // whose accounting is exact to its tolerance, on both.
  test::TempDir dir;
  MeshCommandOptions o;
  o.solver.method = SolverMethod::shooting;
  o.max_edge = 0.4;
  o.adaptive_passes = 0;
  const double on = run_mesh_stage(floor_with_rug(dir, 0), o).solve.absorbed.mean();
  const double above = run_mesh_stage(floor_with_rug(dir, 1e-3), o).solve.absorbed.mean();
  EXPECT_NEAR(on, above, 1e-3 * above);
  std::cout << "[ figures  ] absorbed with the rug on the floor " << on << " W, 1 mm above it " << above << " W\n";
}

TEST(Solver, ClosedUnoccludedRoomLetsNothingEscape) {
  // Unlike the furnace, the radiosity varies (bright under the light, dark in
  // the corners), so a solve that sends a coarse element's mean radiosity
  // with its mean factor misplaces light between its parts: with the means
  // alone 1.2 % of the emitted power went missing here; with each element's
  // linear fit 0.13 %, of which the direct light's quadrature is 0.13 %.
  const LitScene lit = run_mesh_stage(room_with_a_flush_light(), MeshCommandOptions{});
  const double escaped = lit.solve.escaped.mean() / lit.solve.emitted.mean();
  const double absorbed = lit.solve.absorbed.mean() / lit.solve.emitted.mean();
  std::printf("[ figures  ] closed room: escaped %.4f, absorbed %.4f of the emitted power\n", escaped, absorbed);
  EXPECT_LT(escaped, 0.002);
  EXPECT_NEAR(absorbed, 1.0, 0.002);
  EXPECT_EQ(lit.pairs.partial, 0u);
}

/// A closed 10 x 4 x 10 room (inward walls) with a 2 x 2 lamp facing down,
/// hung `gap` under its ceiling, and the boxes without bottoms (size, height)
/// standing on its floor at the centres given: the ceiling above the lamp
/// and the floor under each box are enclosed (every ray from them meets the
/// back of a polygon).
Scene room_with_boxes_on_the_floor(double gap, const std::vector<std::array<double, 2>>& centres, double size,
                                   double height) {
  SceneBuilder sb;
  const int white = sb.material("white", {0.7f, 0.7f, 0.7f});
  const int lamp = sb.material("lamp", {0, 0, 0}, {20, 20, 20});
  sb.box({-5, 0, -5}, {5, 4, 5}, white, /*inward=*/true);
  sb.polygon(test::horizontal(-1, 1, -1, 1, 4 - gap, false), lamp);
  for (const auto& [x, z] : centres)
    sb.box({x - size / 2, 0, z - size / 2}, {x + size / 2, height, z + size / 2}, white, false, /*bottom=*/false);
  return sb.build();
}

/// The lamp 4 mm under the ceiling, nine 0.6 x 0.8 x 0.6 boxes.
Scene room_with_enclosures() {
  std::vector<std::array<double, 2>> centres;
  for (const double x : {-3.0, 0.0, 3.0})
    for (const double z : {-3.0, 0.0, 3.0}) centres.push_back({x, z});
  return room_with_boxes_on_the_floor(0.004, centres, 0.6, 0.8);
}

/// The lamp 1 mm under the ceiling, a 6 x 6 grid of 0.4 x 0.5 x 0.4 boxes
/// 1.5 m apart: coarse floor elements hold several footprints each.
Scene room_with_many_footprints() {
  std::vector<std::array<double, 2>> centres;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) centres.push_back({-3.75 + 1.5 * i, -3.75 + 1.5 * j});
  return room_with_boxes_on_the_floor(0.001, centres, 0.4, 0.5);
}

TEST(Solver, ShadowRaysOfCoarseElementsComeFromTheirOpenLeaves) {
  // A link to a coarse floor element drew its shadow rays from the
  // element's own cells, which straddle the footprints inside it; the rays
  // from their enclosed parts met the insides of the boxes, so every link
  // from the floor delivered too little (3 % at 3,001 box polygons, against
  // where cosine rays from the floor land), and 1.03 % of the emitted power
  // escaped here. Drawn from the element's leaves, cut at the footprints,
  // 0.74 % (what remains is not yet placed).
  const LitScene lit = run_mesh_stage(room_with_many_footprints(), MeshCommandOptions{});
  const double escaped = lit.solve.escaped.mean() / lit.solve.emitted.mean();
  test::ratchet_at_most("closed room with 36 box footprints, escaped / emitted power", escaped, 0.0074, 1.2, 0.001);
}

TEST(Solver, EnclosedPartsOfElementsLoseNoLight) {
  // Nothing escapes a closed room. Elements straddling the lamp's outline or
  // a box's footprint hold dark, enclosed area beside lit area: spreading
  // their radiosity over both while drawing their shadow rays from both
  // lost 1.77 % of the emitted power here; with the exchanges taken between
  // the elements' open parts at 16 cells an element, 0.50 %; with 64 cells
  // where the 16 disagree (an element astride an outline), 0.17 %; with a
  // coarse element's shadow rays drawn from its leaves, 0.21 % (the lamp's
  // outline is cut by no plane: its leaves keep cells astride it). The
  // links take 16 rays here, not 4: with 4 the figure scatters over
  // 0.001-0.0043 from one seed of the rays to another (a change in how
  // points are drawn moves it anywhere in that range), with 16 over
  // 0.0012-0.0030 (six seeds), so the test sees the bias more than the
  // noise; the ratchet stands at the top of that range.
  MeshCommandOptions options;
  options.solver.visibility_samples = 16;
  const LitScene lit = run_mesh_stage(room_with_enclosures(), options);
  const double escaped = lit.solve.escaped.mean() / lit.solve.emitted.mean();
  test::ratchet_at_most("closed room with a hung lamp and boxes on the floor, escaped / emitted power", escaped,
                        0.0030, 1.25, 0.001);
  EXPECT_GT(lit.pairs.partial, 0u);
}

TEST(Clusters, LinksGrowWithTheSceneNotItsPairsAndTheClosedRoomAbsorbsItsLight) {
  // Hierarchical radiosity with clusters as sources: a receiver takes a far
  // cluster of boxes as one source when the power it could carry is small.
  // The links' growth between a room of 4 and one of 64 boxes (all root
  // pairs: exponent 2); and, the room being closed, the power absorbed
  // against the power emitted (the dense solves on these coarse elements
  // miss 2.7 % themselves, so they are no reference here).
  struct Size {
    int n;
    std::size_t polygons = 0, links = 0, cluster_links = 0;
    double absorbed = 0, emitted = 0;
  };
  std::vector<Size> sizes{{2}, {8}};
  for (Size& z : sizes) {
    MeshCommandOptions o = options(2.0, 1e-4);
    o.mesh = MeshMethod::uniform;
    const LitScene lit = run_mesh_stage(room_of_boxes(z.n), o);
    z.polygons = lit.scene.polygons.size();
    z.links = lit.solve.links;
    z.cluster_links = lit.solve.cluster_links;
    z.absorbed = lit.solve.absorbed.mean();
    z.emitted = lit.solve.emitted.mean();
  }
  const double growth = std::log(double(sizes[1].links) / double(sizes[0].links)) /
                        std::log(double(sizes[1].polygons) / double(sizes[0].polygons));
  std::printf("[ figures  ] %zu / %zu polygons: %zu / %zu links (%zu / %zu from clusters), growth n^%.2f\n",
              sizes[0].polygons, sizes[1].polygons, sizes[0].links, sizes[1].links, sizes[0].cluster_links,
              sizes[1].cluster_links, growth);
  EXPECT_GT(sizes[1].cluster_links, sizes[1].links / 20) << "clusters carry a real share of the links";
  EXPECT_LE(growth, 1.2) << "links grow faster than the scene";
  // 0.67 % today, 1.11 % with another seed of the links' visibility rays:
  // the ratchet stays at the level it had before, which both clear.
  test::ratchet_at_most("closed room of 64 boxes, 1 - absorbed / emitted power",
                        1 - sizes[1].absorbed / sizes[1].emitted, 0.0091, 1.25, 0.001);
}

}  // namespace
}  // namespace penumbra
