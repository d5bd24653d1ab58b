// `penumbra error`: the reconstruction error of a lit mesh against exact
// direct light (src/pipeline/evaluate.h). A light field that is constant to
// 1e-9 gives no error; linear interpolation converges at second order; a
// discontinuity mesh beats a coarse uniform one in a contact shadow; a lit
// mesh that does not belong to the scene is refused.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>

#include <nlohmann/json.hpp>

#include "io/ply.h"
#include "pipeline/evaluate.h"
#include "pipeline/pipeline.h"
#include "scene/obj_loader.h"
#include "support/direct_truth.h"
#include "support/mesh_checks.h"
#include "support/ratchet.h"
#include "support/run.h"
#include "support/scene_builder.h"

namespace penumbra {
namespace {

using test::SceneBuilder;
using test::TempDir;

/// A 1 x 1 m floor (rho 0.5) at y = 0 under a square light of half-size
/// `half` at height `height`, facing down, centred over the floor.
Scene floor_under_light(double half, double height) {
  SceneBuilder b;
  const int white = b.material("white", Rgb(0.5f));
  const int light = b.material("light", Rgb(0.0f), Rgb(1.0f));
  b.quad({0, 0, 0}, {0, 0, 1}, {1, 0, 1}, {1, 0, 0}, white);
  const double c = 0.5;
  b.quad({c - half, height, c - half}, {c + half, height, c - half}, {c + half, height, c + half},
         {c - half, height, c + half}, light);
  return b.build();
}

/// The lit mesh as `penumbra error` sees it: through write_ply and read_ply
/// (triangle_polygon becomes the OBJ face index).
Mesh lit_mesh(const Scene& scene, MeshCommandOptions o, const TempDir& dir) {
  o.solver.bounces = 0;
  const LitScene lit = run_mesh_stage(scene, o);
  const std::string path = dir.file("lit.ply");
  write_ply(path, lit.mesh, polygon_obj_faces(lit.scene));
  return read_ply(path);
}

MeshCommandOptions uniform(double max_edge) {
  MeshCommandOptions o;
  o.mesh = MeshMethod::uniform;
  o.max_edge = max_edge;
  return o;
}

EvaluateOptions points(std::size_t n) {
  EvaluateOptions e;
  e.points = n;
  return e;
}

TEST(Evaluate, ConstantLightGivesNoError) {
  // A 40 m light 1 m above a 1 m floor: the factor is 1 - sum over the four
  // edges of ~h^2 / (4 d^2) = 1 - O(2.5e-3), and varies across the floor by
  // O(3 h^2 x^2 / a^4) ~ 5e-6 (the linear terms of opposite edges cancel).
  const Scene s = floor_under_light(20, 1);
  TempDir dir;
  const Mesh m = lit_mesh(s, uniform(1.0), dir);
  const Evaluation e = evaluate_lit_mesh(s, m, dir.file("lit.ply"), points(4000));
  EXPECT_EQ(e.overall.points, 4000u);
  EXPECT_EQ(e.unlocated, 0u);
  EXPECT_EQ(e.penumbra.points, 0u);
  EXPECT_EQ(e.receivers, 1u);
  EXPECT_NEAR(e.receiver_area, 1.0, 1e-12);
  EXPECT_NEAR(e.mean_exact, 0.5 * kPi, 0.5 * kPi * 5e-3);  // rho E F, F ~ 1
  EXPECT_LT(e.overall.max, 1e-5);
  EXPECT_LT(e.overall.l2, 1e-5);
  std::cout << "[ figures  ] constant light: L1 " << e.overall.l1 << ", L2 " << e.overall.l2 << ", max "
            << e.overall.max << "\n";
  EXPECT_EQ(e.indirect_vertices, 0u);
}

TEST(Evaluate, LinearInterpolationConvergesAtSecondOrder) {
  // An unoccluded 0.4 m light 0.5 m above the floor: smooth, so halving the
  // element size should divide the RMS error by about four.
  const Scene s = floor_under_light(0.2, 0.5);
  TempDir dir;
  double prev = 0;
  for (double h : {0.2, 0.1, 0.05}) {
    const Evaluation e = evaluate_lit_mesh(s, lit_mesh(s, uniform(h), dir), "lit.ply", points(4000));
    EXPECT_EQ(e.unlocated, 0u);
    EXPECT_GT(e.overall.l2, 0.0);
    if (prev > 0) {
      EXPECT_GT(prev / e.overall.l2, 2.5) << "max_edge " << h;
      EXPECT_LT(prev / e.overall.l2, 7.0) << "max_edge " << h;
    }
    std::cout << "[ figures  ] max_edge " << h << ": L1 " << e.overall.l1 << ", L2 " << e.overall.l2
              << ", max " << e.overall.max << "\n";
    prev = e.overall.l2;
  }
}

TEST(Evaluate, DiscontinuityMeshBeatsCoarseUniformInAContactShadow) {
  std::vector<std::string> warnings;
  const Scene s = load_obj(test::source_path("scenes/box_on_floor.obj"), {}, &warnings);
  TempDir dir;
  const Evaluation u = evaluate_lit_mesh(s, lit_mesh(s, uniform(0.5), dir), "u.ply", points(5000));
  MeshCommandOptions d;
  d.max_edge = 0.5;
  const Evaluation e = evaluate_lit_mesh(s, lit_mesh(s, d, dir), "d.ply", points(5000));
  // The same points (same seed), so the same exact values and classes.
  EXPECT_EQ(u.penumbra.points, e.penumbra.points);
  EXPECT_DOUBLE_EQ(u.mean_exact, e.mean_exact);
  EXPECT_GT(e.penumbra.points, 100u);
  EXPECT_GT(u.overall.l1, 2 * e.overall.l1);
  EXPECT_GT(u.penumbra.l1, 2 * e.penumbra.l1);
  std::cout << "[ figures  ] box_on_floor, max_edge 0.5: L1 uniform " << u.overall.l1 << " discontinuity "
            << e.overall.l1 << "; penumbra L1 uniform " << u.penumbra.l1 << " discontinuity " << e.penumbra.l1
            << "\n";
}

/// --vertices N and --mesh-tolerance T (MeshCommandOptions::vertex_budget,
/// mesh_tolerance), measured by evaluate_lit_mesh at random points against
/// the exact direct light.
MeshCommandOptions budget(std::size_t vertices, MeshMethod method = MeshMethod::discontinuity) {
  MeshCommandOptions o;
  o.mesh = method;
  o.vertex_budget = vertices;
  return o;
}

TEST(VertexBudget, IsKeptAndSpent) {
  const Scene s = load_obj(test::source_path("scenes/box_on_floor.obj"));
  TempDir dir;
  for (MeshMethod m : {MeshMethod::discontinuity, MeshMethod::uniform})
    for (std::size_t n : {1500u, 5000u}) {
      const std::size_t v = lit_mesh(s, budget(n, m), dir).vertex_count();
      EXPECT_LE(v, n) << (m == MeshMethod::uniform ? "uniform" : "discontinuity");
      EXPECT_GE(double(v), 0.9 * double(n)) << (m == MeshMethod::uniform ? "uniform" : "discontinuity");
      if (m != MeshMethod::uniform) continue;
      // The edge the run reports (and sizes the solver's elements by) is the one its mesh was made with.
      MeshCommandOptions o = budget(n, m);
      o.solver.bounces = 0;
      const LitScene fitted = run_mesh_stage(s, o);
      EXPECT_EQ(lit_mesh(s, uniform(fitted.max_edge), dir).vertex_count(), fitted.mesh.vertex_count()) << n;
    }
}

TEST(VertexBudget, MoreVerticesLessErrorAndFarBelowUniform) {
  const Scene s = load_obj(test::source_path("scenes/box_on_floor.obj"));
  TempDir dir;
  double prev = HUGE_VAL;
  for (std::size_t n : {800u, 2000u, 5000u}) {
    const Evaluation e = evaluate_lit_mesh(s, lit_mesh(s, budget(n), dir), "b.ply", points(20000));
    EXPECT_LT(e.overall.l1, prev) << n << " vertices";
    prev = e.overall.l1;
  }
  const Evaluation d = evaluate_lit_mesh(s, lit_mesh(s, budget(3000), dir), "d.ply", points(20000));
  const Evaluation u =
      evaluate_lit_mesh(s, lit_mesh(s, budget(3000, MeshMethod::uniform), dir), "u.ply", points(20000));
  // Measured 3.18x overall and 4.07x in the penumbra when this landed;
  // 5.80x and 11.5x with the refinement by edge midpoints and centroids.
  test::ratchet_at_least("box_on_floor, 3000 vertices: uniform L1 / discontinuity L1", u.overall.l1 / d.overall.l1,
                         5.80, 0.85, 10);
  EXPECT_GE(u.penumbra.l1 / d.penumbra.l1, 10) << "box_on_floor, 3000 vertices, in the penumbra";
}

TEST(VertexBudget, ToleranceIsMetAsMeasured) {
  TempDir dir;
  std::vector<std::string> warnings;
  const Scene bof = load_obj(test::source_path("scenes/box_on_floor.obj"), {}, &warnings);
  // Both meshes, with the one estimator (edge midpoints and centroids).
  for (MeshMethod m : {MeshMethod::discontinuity, MeshMethod::uniform})
    for (double tol : {0.004, 0.0015}) {
      MeshCommandOptions o;
      o.mesh = m;
      o.mesh_tolerance = tol;
      o.solver.bounces = 0;
      const LitScene lit = run_mesh_stage(bof, o);
      EXPECT_GE(lit.estimated_error, 0);
      EXPECT_LE(lit.estimated_error, tol);
      write_ply(dir.file("t.ply"), lit.mesh, polygon_obj_faces(lit.scene));
      const Evaluation e = evaluate_lit_mesh(bof, read_ply(dir.file("t.ply")), "t.ply", points(20000));
      // The estimate is taken at edge midpoints and centroids; the truth at random points.
      EXPECT_LE(e.overall.l1, 2 * tol) << lit.mesh_method << ": estimate " << lit.estimated_error << ", "
                                       << lit.mesh.vertex_count() << " vertices";
      std::cout << "[ figures  ] " << lit.mesh_method << " --mesh-tolerance " << tol << ": estimated "
                << lit.estimated_error << ", measured L1 " << e.overall.l1 << ", " << lit.mesh.vertex_count()
                << " vertices\n";
    }
}

/// What a tolerance costs: the measured L1 error times the vertices spent to
/// meet --mesh-tolerance 0.001 on box_on_floor, against the exact direct
/// light. With every point a pass asked for added at once, 4,315 vertices
/// and L1 0.00057 (2.47 at these 20,000 points); with a pass capped at a
/// fifth of the mesh's vertices, 3,165 and 0.00065 (2.03). A budget of the
/// same vertices does 1.24 (its coarser base mesh): the target.
TEST(VertexBudget, ToleranceSpendsItsVerticesWhereTheErrorIs) {
  const Scene s = load_obj(test::source_path("scenes/box_on_floor.obj"));
  TempDir dir;
  MeshCommandOptions o;
  o.mesh_tolerance = 0.001;
  o.solver.bounces = 0;
  const LitScene lit = run_mesh_stage(s, o);
  write_ply(dir.file("t.ply"), lit.mesh, polygon_obj_faces(lit.scene));
  const Evaluation e = evaluate_lit_mesh(s, read_ply(dir.file("t.ply")), "t.ply", points(20000));
  EXPECT_LE(e.overall.l1, 2 * o.mesh_tolerance);
  test::ratchet_at_most("box_on_floor, --mesh-tolerance 0.001: measured L1 x vertices",
                        e.overall.l1 * double(lit.mesh.vertex_count()), 2.03, 1.1, 1.24);
}

/// The shadow scenes of scenes/ at their default meshes' vertex counts (the
/// README's table): the budgeted discontinuity mesh against a uniform mesh
/// given the same budget, both exact at their vertices, at the same 20,000
/// seeded points; the factors measured when the budget's refinement became
/// edge midpoints and centroids after the angle refinement (box_on_floor's
/// and cornell_box's again when a pass's points were capped at a fifth of
/// the mesh's vertices).
struct BudgetScene {
  const char* name;
  std::size_t vertices;
  double overall, penumbra;  // uniform L1 / budget L1, as measured
};

const BudgetScene kBudgetScenes[] = {
    {"box_on_floor", 3035, 6.23, 13.8},   {"parallel_occluder", 889, 3.88, 6.16},
    {"rotated_triangle", 1186, 2.34, 2.79}, {"two_occluders", 2007, 2.74, 2.66},
    {"square_light_floating_square", 1720, 1.92, 1.89}, {"cornell_box", 7736, 6.76, 8.59},
    {"table_room", 5258, 5.14, 46.4}};

void PrintTo(const BudgetScene& b, std::ostream* os) { *os << b.name << ", " << b.vertices << " vertices"; }

class BudgetScenes : public ::testing::TestWithParam<BudgetScene> {};

/// The mesh stage with `o`, direct light only, and the lit mesh through its PLY.
std::pair<LitScene, Mesh> budget_run(const Scene& s, MeshCommandOptions o, const TempDir& dir) {
  o.solver.bounces = 0;
  LitScene lit = run_mesh_stage(s, o);
  write_ply(dir.file("budget.ply"), lit.mesh, polygon_obj_faces(lit.scene));
  return {std::move(lit), read_ply(dir.file("budget.ply"))};
}

/// Vertex v's radiosity against the direct light there by Monte Carlo over
/// every light (192 x 192 jittered strata, brute-force visibility): within
/// 1e-3, or four standard errors where the estimate is that uncertain.
void expect_exact_at(const LitScene& lit, std::size_t v, const std::string& what) {
  const Scene& s = lit.scene;
  const Mesh& m = lit.mesh;
  const int p = m.vertex_polygon[v];
  const Vec3 x = m.positions[v] + m.side_of(v) * SceneTolerances::of(s).side_offset;
  double truth = 0, sigma = 0;
  for (int l : s.lights) {
    const std::vector<int> skip{l};
    const test::McFactor mc = test::mc_light_factor(s.polygons[std::size_t(l)], test::BruteOcclusion(s, skip), x,
                                                    s.polygons[std::size_t(p)].normal, 192, v);
    const double scale = double(s.material_of(p).reflectance.r) * s.material_of(l).emitted_radiosity().r;
    truth += scale * mc.factor;
    sigma += scale * mc.sigma;
  }
  const double got = double(m.radiosity[v].r) - double(s.material_of(p).emitted_radiosity().r);
  EXPECT_NEAR(got, truth, std::max({1e-3 * truth, 4 * sigma, 1e-6}))
      << what << ": vertex " << v << " at " << m.positions[v] << " side " << m.side_of(v);
}

TEST_P(BudgetScenes, FarBelowUniformConformingAndExactAtVertices) {
  const BudgetScene& b = GetParam();
  const Scene s = load_obj(test::source_path(std::string("scenes/") + b.name + ".obj"));
  TempDir dir;
  const auto [lit, d] = budget_run(s, budget(b.vertices), dir);
  const Evaluation ed = evaluate_lit_mesh(s, d, "d.ply", points(20000));
  const Evaluation eu =
      evaluate_lit_mesh(s, budget_run(s, budget(b.vertices, MeshMethod::uniform), dir).second, "u.ply", points(20000));
  EXPECT_LE(d.vertex_count(), b.vertices);
  // The target, 10x in the penumbra, is asserted where it is reached.
  test::ratchet_at_least(std::string(b.name) + ": uniform L1 / budget L1", eu.overall.l1 / ed.overall.l1, b.overall,
                         0.85, 10);
  const double penumbra = eu.penumbra.l1 / ed.penumbra.l1;
  if (b.penumbra >= 10)
    EXPECT_GE(penumbra, 10) << b.name;
  else
    test::ratchet_at_least(std::string(b.name) + ": the same in the penumbra", penumbra, b.penumbra, 0.85, 10);
  // Still a conforming partition with no T-vertices, whatever the late
  // points split (interior, constrained and border edges).
  test::expect_valid_partition(s, lit.mesh, b.name, {s.size() * 1e-9, 1e-9, 0});
  EXPECT_EQ(test::count_t_vertices(s, lit.mesh, 1e-9 * s.size()), 0u) << b.name;
  // Exact at its vertices, D0 copies (one value per side) among them.
  std::size_t copies = 0, checked = 0;
  for (std::size_t v = 0; v < lit.mesh.vertex_count(); ++v)
    if (lit.mesh.side_of(v) != Vec3{} ? copies++ < 6 : v % std::max<std::size_t>(lit.mesh.vertex_count() / 12, 1) == 0) {
      expect_exact_at(lit, v, b.name);
      ++checked;
    }
  std::cout << "[ figures  ] " << b.name << ": " << d.vertex_count() << " vertices; L1 budget " << ed.overall.l1
            << " uniform " << eu.overall.l1 << "; penumbra " << ed.penumbra.l1 << " / " << eu.penumbra.l1 << "; "
            << checked << " vertices checked against Monte Carlo (" << std::min<std::size_t>(copies, 6)
            << " D0 copies)\n";
}

INSTANTIATE_TEST_SUITE_P(Shadows, BudgetScenes, ::testing::ValuesIn(kBudgetScenes),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(EeeSurfaces, WhatTheyBuyOnTwoOverlappingOccluders) {
  // Two stacked squares whose shadows overlap: the EEE surfaces (an edge of
  // each square and a light edge) traced as polylines (--eee) against the
  // default, which leaves them out. Without adaptive refinement they lower
  // the penumbra error (0.00490 -> 0.00412 when measured) for half again
  // the vertices (1,008 -> 1,526): the polylines meet the wedges' traces at
  // small angles, where the Delaunay refinement adds points. At an equal
  // budget they cost more than they give (penumbra L1 at 2,000 vertices
  // 0.00102 without, 0.00130 with), which is why they are off by default.
  // Either way the mesh stays a conforming partition with no T-vertices.
  const Scene s = load_obj(test::source_path("scenes/two_occluders.obj"));
  TempDir dir;
  auto run = [&](bool eee, std::size_t vertices, int adaptive) {
    MeshCommandOptions o = budget(vertices);
    o.eee_events = eee;
    o.adaptive_passes = adaptive;
    const auto [lit, read] = budget_run(s, o, dir);
    if (eee) {
      EXPECT_GT(lit.discontinuities.eee, 0u);
      test::expect_valid_partition(s, lit.mesh, "two_occluders --eee", {s.size() * 1e-9, 1e-9, 0});
      EXPECT_EQ(test::count_t_vertices(s, lit.mesh, 1e-9 * s.size()), 0u);
    } else {
      EXPECT_EQ(lit.discontinuities.eee, 0u);
    }
    const Evaluation e = evaluate_lit_mesh(s, read, "t.ply", points(20000));
    std::cout << "[ figures  ] two_occluders" << (eee ? " --eee" : "") << " --adaptive " << adaptive
              << " --vertices " << vertices << ": " << read.vertex_count() << " vertices, penumbra L1 "
              << e.penumbra.l1 << "\n";
    return e.penumbra.l1;
  };
  const double with = run(true, 0, 0), without = run(false, 0, 0);
  EXPECT_LT(with, 0.9 * without) << "the EEE traces must resolve part of the overlapping penumbra";
  const double with_budget = run(true, 2000, 2), without_budget = run(false, 2000, 2);
  test::ratchet_at_most("two_occluders at 2,000 vertices: penumbra L1 with EEE / without", with_budget / without_budget,
                        1.28, 1.15, 1.0);
}

TEST(VertexBudget, CornellBoxDirectLightWithinOnePercentL2At5000Vertices) {
  // The target: relative L2 (RMS error over the mean exact B) within 1 %
  // overall and 2 % in the penumbra with at most 5,000 vertices; a uniform
  // mesh of the same budget, for scale, misses by several percent.
  const Scene s = load_obj(test::source_path("scenes/cornell_box.obj"));
  TempDir dir;
  const Mesh d = lit_mesh(s, budget(5000), dir);
  const Evaluation e = evaluate_lit_mesh(s, d, "d.ply", points(20000));
  const Evaluation u = evaluate_lit_mesh(s, lit_mesh(s, budget(5000, MeshMethod::uniform), dir), "u.ply", points(20000));
  EXPECT_LE(d.vertex_count(), 5000u);
  EXPECT_LT(e.overall.l2, 0.01);
  EXPECT_LT(e.penumbra.l2, 0.02);
  EXPECT_GT(u.overall.l2, 5 * e.overall.l2);
  std::cout << "[ figures  ] cornell_box, 5000 vertices: relative L2 " << e.overall.l2 << " overall, "
            << e.penumbra.l2 << " in the penumbra (" << d.vertex_count() << " vertices); uniform " << u.overall.l2
            << " and " << u.penumbra.l2 << "\n";
}

TEST(Evaluate, ALightFlushWithAWallIsAJumpOnTheWall) {
  // A 1 m ceiling light facing down with one edge on a wall: below the
  // edge the wall sees the light's front (its irradiance rises to half the
  // light's exitance at the edge), above it the light's back, nothing. The
  // edge is a D0 line of the wall: a copy per side, each the limit from its
  // side. Interpolated across it, the wall above glowed (relative L2 0.29;
  // a uniform mesh 0.53); measured 0.024 with the line.
  SceneBuilder b;
  const int white = b.material("white", Rgb(0.5f));
  const int light = b.material("light", Rgb(0.0f), Rgb(10.0f));
  b.quad({0, 0, 0}, {0, 0, 4}, {4, 0, 4}, {4, 0, 0}, white);      // floor, facing up
  b.quad({0, 0, 0}, {0, 3, 0}, {0, 3, 4}, {0, 0, 4}, white);      // wall at x = 0, facing +x
  b.quad({0, 2.5, 1.5}, {1, 2.5, 1.5}, {1, 2.5, 2.5}, {0, 2.5, 2.5}, light);  // facing down
  const Scene s = b.build();
  ASSERT_NEAR(s.polygons[1].normal.x, 1, 1e-12);
  ASSERT_NEAR(s.polygons[2].normal.y, -1, 1e-12);
  TempDir dir;
  const Mesh d = lit_mesh(s, MeshCommandOptions{}, dir);
  const Evaluation e = evaluate_lit_mesh(s, d, "d.ply", points(20000));
  const Evaluation u =
      evaluate_lit_mesh(s, lit_mesh(s, budget(d.vertex_count(), MeshMethod::uniform), dir), "u.ply", points(20000));
  EXPECT_LT(e.overall.l2, 0.05);
  EXPECT_GT(u.overall.l2, 5 * e.overall.l2);
  // On the wall along the light's edge: copies above take nothing, below
  // they take most of half the light's exitance (pi L = 31.4 W/m^2, rho 0.5).
  std::size_t above = 0, below = 0;
  for (std::size_t v = 0; v < d.vertex_count(); ++v) {
    const Vec3& p = d.positions[v];
    if (std::abs(p.x) > 1e-6 || std::abs(p.y - 2.5) > 1e-6 || p.z < 1.6 || p.z > 2.4) continue;
    const double bv = double(d.radiosity[v].r);
    if (bv < 1e-6) ++above;
    else if (bv > 0.5 * 0.5 * 31.4 * 0.8 && bv < 0.5 * 31.4) ++below;  // the light's own vertices give E = 31.4
  }
  EXPECT_GT(above, 3u);
  EXPECT_EQ(above, below) << "one copy on each side";
  std::cout << "[ figures  ] a light flush with a wall: relative L2 " << e.overall.l2 << " (uniform with the same "
            << d.vertex_count() << " vertices " << u.overall.l2 << "); " << above << " vertex pairs on the edge\n";
}

TEST(Evaluate, IndirectLightIsFlaggedAndDirectOnlySkipsUnlitReceivers) {
  // A ceiling beside the light, in its plane: no direct light reaches it, the
  // floor lights it once the solver bounces.
  SceneBuilder b;
  const int white = b.material("white", Rgb(0.5f));
  const int light = b.material("light", Rgb(0.0f), Rgb(1.0f));
  b.quad({0, 0, 0}, {0, 0, 1}, {1, 0, 1}, {1, 0, 0}, white);
  b.quad({0.4, 1, 0.4}, {0.6, 1, 0.4}, {0.6, 1, 0.6}, {0.4, 1, 0.6}, light);
  b.quad({0, 1, 0}, {1, 1, 0}, {1, 1, 0.3}, {0, 1, 0.3}, white);  // facing down
  const Scene s = b.build();
  TempDir dir;
  MeshCommandOptions full = uniform(0.2);
  const LitScene lit = run_mesh_stage(s, full);
  write_ply(dir.file("full.ply"), lit.mesh, polygon_obj_faces(lit.scene));
  const Mesh m = read_ply(dir.file("full.ply"));
  const Evaluation all = evaluate_lit_mesh(s, m, "full.ply", points(2000));
  EXPECT_GT(all.indirect_vertices, 0u);
  EXPECT_EQ(all.receivers, 2u);
  EvaluateOptions o = points(2000);
  o.direct_only = true;
  const Evaluation lit_only = evaluate_lit_mesh(s, m, "full.ply", o);
  EXPECT_EQ(lit_only.receivers, 1u);
  EXPECT_NEAR(lit_only.receiver_area, 1.0, 1e-12);
  // The direct-only mesh of the same scene has nothing beyond E there.
  const Evaluation direct = evaluate_lit_mesh(s, lit_mesh(s, uniform(0.2), dir), "lit.ply", points(2000));
  EXPECT_EQ(direct.indirect_vertices, 0u);
}

TEST(Evaluate, SameSeedSameFigures) {
  const Scene s = floor_under_light(0.2, 0.5);
  TempDir dir;
  const Mesh m = lit_mesh(s, uniform(0.2), dir);
  const Evaluation a = evaluate_lit_mesh(s, m, "lit.ply", points(3000));
  const Evaluation b = evaluate_lit_mesh(s, m, "lit.ply", points(3000));
  EXPECT_EQ(a.overall.l1, b.overall.l1);
  EXPECT_EQ(a.overall.max, b.overall.max);
  EvaluateOptions other = points(3000);
  other.seed = 7;
  EXPECT_NE(evaluate_lit_mesh(s, m, "lit.ply", other).overall.l1, a.overall.l1);
}

// --- through the CLI -------------------------------------------------------------

const char* kMtl =
    "newmtl white\nKd 0.5 0.5 0.5\n"
    "newmtl light\nKd 0 0 0\nKe 1 1 1\n";
const char* kObj =
    "mtllib scene.mtl\n"
    "v 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\n"
    "v 0.3 1 0.3\nv 0.7 1 0.3\nv 0.7 1 0.7\nv 0.3 1 0.7\n"
    "usemtl white\nf 1 4 3 2\n"
    "usemtl light\nf 5 6 7 8\n";

struct CliCase {
  TempDir dir;
  std::string obj, ply;
  CliCase() {
    dir.write("scene.mtl", kMtl);
    obj = dir.write("scene.obj", kObj);
    ply = dir.file("lit.ply");
    const auto r =
        test::run_penumbra("mesh '" + obj + "' -o '" + ply + "' --bounces 0 --max-edge 0.25 --quiet", dir);
    EXPECT_EQ(r.exit_code, 0) << r.err;
  }
};

TEST(Evaluate, CliWritesJsonAndOneLine) {
  CliCase c;
  const std::string json = c.dir.file("e.json");
  auto r = test::run_penumbra(
      "error '" + c.obj + "' '" + c.ply + "' --points 2000 --json '" + json + "' --quiet", c.dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(
      std::regex_search(r.out, std::regex("^error: 2000 points, 0 in the penumbra; .* L1 [0-9.e-]+ L2 ")))
      << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1);
  std::ifstream in(json);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["command"], "error");
  EXPECT_EQ(j["overall"]["points"], 2000);
  EXPECT_EQ(j["penumbra"]["points"], 0);
  for (const char* k : {"l1", "l2", "max", "mean_abs_W_m2", "rms_W_m2", "max_abs_W_m2"})
    EXPECT_TRUE(j["overall"].contains(k)) << k;
  EXPECT_GT(double(j["mean_exact_B_W_m2"]), 0.0);
  EXPECT_LT(double(j["overall"]["l1"]), 0.05);
  // Bitwise the same figures at one and two threads.
  const std::string json1 = c.dir.file("e1.json");
  r = test::run_penumbra(
      "error '" + c.obj + "' '" + c.ply + "' --points 2000 --threads 1 --json '" + json1 + "' --quiet",
      c.dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in1(json1);
  const nlohmann::json j1 = nlohmann::json::parse(in1);
  EXPECT_EQ(j1["overall"], j["overall"]);
  EXPECT_EQ(j1["penumbra"], j["penumbra"]);
}

/// Exit 1, one line naming `file`, no JSON written.
void expect_refused(const CliCase& c, const std::string& scene, const std::string& ply,
                    const std::string& file, const std::string& fragment) {
  const std::string json = c.dir.file("refused.json");
  const auto r =
      test::run_penumbra("error '" + scene + "' '" + ply + "' --json '" + json + "' --quiet", c.dir);
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_EQ(r.err.rfind("penumbra: " + file + ": ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find(fragment), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(std::filesystem::exists(json));
  EXPECT_TRUE(r.out.empty()) << r.out;
}

TEST(Evaluate, CliRefusesALitMeshOfAnotherScene) {
  CliCase c;
  // The box on the floor has more faces and other planes than the lit mesh's.
  const std::string other = test::source_path("scenes/box_on_floor.obj");
  expect_refused(c, other, c.ply, c.ply, "not made from this scene");
  // The other way round: face indices beyond this scene's two faces.
  const std::string big = c.dir.file("box.ply");
  auto r =
      test::run_penumbra("mesh '" + other + "' -o '" + big + "' --bounces 0 --mesh uniform --quiet", c.dir);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  expect_refused(c, c.obj, big, big, "no face of");
}

TEST(Evaluate, CliRefusesAPartialLitMesh) {
  CliCase c;
  Mesh m = read_ply(c.ply);
  m.triangles.resize(m.triangles.size() / 2);  // half the floor (and no light)
  m.triangle_polygon.resize(m.triangles.size());
  const std::string half = c.dir.file("half.ply");
  write_ply(half, m);
  expect_refused(c, c.obj, half, half, "cover");
}

TEST(Evaluate, CliRefusesMissingFiles) {
  CliCase c;
  expect_refused(c, c.obj, c.dir.file("none.ply"), c.dir.file("none.ply"), "no such file");
  expect_refused(c, c.dir.file("none.obj"), c.ply, c.dir.file("none.obj"), "no such file");
}

}  // namespace
}  // namespace penumbra
