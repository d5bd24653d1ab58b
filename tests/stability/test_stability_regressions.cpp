// Regressions of the bugs the hard cases found, with the exact inputs that
// showed them (tests/stability/test_stability.cpp runs the scenes whole).
//
// 1. Nearly coincident traces (meshing/arrangement.cpp). Two occluders
//    sharing an edge, or a trace along the receiver's own edge, give the
//    same shadow line twice, computed with different rounding:
//
//        x = -1                     x = -1.0000000000000002
//        |                          |
//        |  (occluder A's trace)    |  (occluder B's trace)
//        |__________________________|
//              overlap along z
//
//    The exact arrangement kept them as two lines 2e-16 apart; as CDT
//    constraints each encroached on the other all along, the refinement
//    split both until its vertex budget (21692 floor vertices) and emitted
//    triangles whose corners round onto one line (zero area).
// 2. Refinement without a floor (meshing/cdt.cpp). Two constraints closer
//    than max_edge (a thin penumbra: an occluder edge just above the floor)
//    or a polygon of aspect 1e4 made Ruppert's refinement split edges down
//    to their distance: L / d vertices, 8376 on the floor of a random scene
//    with a triangle 0.2 above it, 41557 for two slivers.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "meshing/arrangement.h"
#include "meshing/cdt.h"
#include "meshing/discontinuity.h"
#include "meshing/mesher.h"
#include "visibility/shaft.h"
#include "stability_util.h"
#include "visibility/visibility.h"

namespace penumbra {
namespace {

const std::vector<Vec2> kSquare{{-2, -2}, {2, -2}, {2, 2}, {-2, 2}};

/// Pairs of distinct arrangement edges that overlap along one line within
/// `near` without lying exactly on it: one shadow line kept twice.
std::size_t nearly_coincident_pairs(const std::vector<LabeledSegment2>& edges, double near) {
  std::size_t pairs = 0;
  for (std::size_t i = 0; i < edges.size(); ++i)
    for (std::size_t j = i + 1; j < edges.size(); ++j) {
      const Vec2 d = edges[i].b - edges[i].a;
      const double len = length(d);
      const auto off = [&](const Vec2& p) { return std::abs(cross(d, p - edges[i].a)) / len; };
      const double da = off(edges[j].a), db = off(edges[j].b);
      if (da > near || db > near || (da == 0 && db == 0)) continue;
      const double ta = dot(edges[j].a - edges[i].a, d) / len, tb = dot(edges[j].b - edges[i].a, d) / len;
      if (std::max(ta, tb) <= 1e-12 || std::min(ta, tb) >= len - 1e-12) continue;  // no overlap
      ++pairs;
    }
  return pairs;
}

TEST(StabilityRegression, TracesOneUlpApartBecomeOneLine) {
  // The literal traces of the two occluders sharing the edge z = 1 (y = 1,
  // x in [-0.5, 0.5]) under the 1 x 1 light at y = 3, on the floor's frame.
  const std::vector<LabeledSegment2> traces{
      {{-1.0, 0.5}, {-1.0, 1.7501280624847486}, 1},
      {{-1.0000000000000002, 1.25}, {-1.0000000000000002, 2.0}, 1},
      {{-1.0, 0.5}, {1.0, 0.5}, 2},
  };
  const double tol = 6.4e-5;  // feature_tolerance of that scene
  const ReceiverArrangement arr = build_receiver_arrangement(kSquare, traces, tol);
  EXPECT_EQ(nearly_coincident_pairs(arr.edges, tol), 0u);
  double along = 0;
  for (const auto& e : arr.edges)
    if (std::abs(e.a.x + 1) <= tol && std::abs(e.b.x + 1) <= tol) along += length(e.b - e.a);
  EXPECT_NEAR(along, 1.5, 2 * tol) << "the union of both traces, once";
}

TEST(StabilityRegression, TraceOneUlpInsideTheBoundaryIsDropped) {
  // From the interpenetrating-polygons scene: a D1 trace along the floor's
  // edge x = -2, an ulp inside it.
  const std::vector<LabeledSegment2> traces{
      {{-1.9999999999999998, 1.1666666666666661}, {-1.9999999999999998, 0.22727285159958727}, 1},
      {{-1.3333333333333333, 1.1666666666666665}, {-2.0, 1.1666666666666665}, 2},
  };
  const ReceiverArrangement arr = build_receiver_arrangement(kSquare, traces, 6.4e-5);
  for (const auto& e : arr.edges)
    EXPECT_FALSE(std::abs(e.a.x + 2) < 1e-9 && std::abs(e.b.x + 2) < 1e-9)
        << "an edge along the boundary: " << e.a << " - " << e.b;
  EXPECT_EQ(arr.edges.size(), 1u);
}

/// Floor, a light (the 1 x 1 square at y = 3 unless given) and the given
/// occluders (white), meshed by mesh_discontinuity at max_edge size / k (no
/// adaptive refinement).
struct Meshed {
  Scene scene;
  DiscontinuityMesh dm;
};
Meshed mesh_scene(const std::vector<std::vector<Vec3>>& occluders, double k = 12,
                  std::vector<Vec3> light = {{-0.5, 3, -0.5}, {0.5, 3, -0.5}, {0.5, 3, 0.5}, {-0.5, 3, 0.5}}) {
  test::SceneBuilder b;
  const int white = b.material("white", {0.5f, 0.5f, 0.5f});
  const int lamp = b.material("lamp", {0, 0, 0}, {10, 10, 10});
  b.polygon({{-2, 0, -2}, {-2, 0, 2}, {2, 0, 2}, {2, 0, -2}}, white);
  b.polygon(std::move(light), lamp);
  for (const auto& o : occluders) b.polygon(o, white);
  Meshed m{b.build(), {}};
  const auto vis = build_scene_visibility(m.scene);
  const PairTable pairs(m.scene);
  MeshingOptions mo;
  mo.max_edge = m.scene.size() / k;
  m.dm = mesh_discontinuity(m.scene, *vis, pairs, mo);
  return m;
}

std::size_t vertices_of(const Mesh& mesh, int polygon) {
  return std::size_t(std::count(mesh.vertex_polygon.begin(), mesh.vertex_polygon.end(), polygon));
}

TEST(StabilityRegression, OccludersSharingAnEdgeMeshTheFloorOnce) {
  const Meshed m = mesh_scene({{{-0.5, 1, 0.6}, {-0.5, 1, 1.0}, {0.5, 1, 1.0}, {0.5, 1, 0.6}},
                               {{-0.5, 1, 1.0}, {-0.5, 1, 1.4}, {0.5, 1, 1.4}, {0.5, 1, 1.0}}});
  stability::expect_valid_partition(m.scene, m.dm.mesh, "two occluders sharing an edge");
  EXPECT_LT(vertices_of(m.dm.mesh, 0), 1000u) << "was 21692, with zero-area triangles";
}

TEST(StabilityRegression, LowOccluderEdgeDoesNotRefineToItsPenumbraWidth) {
  // Random scene 1 of StabilityProperty, at max_edge size / 8: the triangle
  // 0.21-0.49 above the floor casts penumbra lines 3.5e-4 apart over 0.85.
  const Meshed m = mesh_scene(
      {{{0.54972772962592387, 1.3169062924824659, 1.2056689224854231},
        {0.20698551468607487, 2.0203891639287059, 0.89751485435429657},
        {0.28888698034336663, 1.8154228614206218, 1.3070898350555959}},
       {{0.3896455576154676, 1.9042143456766008, -0.65024862952970897},
        {0.62535309701281516, 2.3369025066694564, -0.80694702990192546},
        {0.53012150024151505, 2.0408602351158875, -0.4297909909472773}},
       {{0.79331774551805367, 0.20933903381044591, 0.47534700084404335},
        {0.034472554194676153, 0.21801753180652103, 0.6993812785879413},
        {0.38471006159528487, 0.48732891936603107, 0.51370577595118383}}},
      8,
      {{0.010622236775036514, 3.0901447914479223, -0.15279079685123817},
       {-0.70970301942006409, 3.0215406714019077, -0.41168206565239962},
       {-0.83889371332692686, 2.9111982901642182, -0.69545090719921343},
       {-0.1185684571318262, 2.9798024102102327, -0.4365596383980519}});
  stability::expect_valid_partition(m.scene, m.dm.mesh, "low triangle");
  EXPECT_LT(vertices_of(m.dm.mesh, 0), 2000u) << "was 8376";
}

PolygonCdtInput strip(double width, double max_edge, std::vector<KindedSegment> constraints = {}) {
  PolygonCdtInput in;
  // The boundary as the conforming mesher hands it over: subdivided to max_edge.
  const int n = int(std::ceil(1.0 / max_edge));
  for (int i = 0; i < n; ++i) in.boundary.push_back({double(i) / n, 0, 0});
  in.boundary.push_back({1, 0, 0});
  for (int i = n; i > 0; --i) in.boundary.push_back({double(i) / n, width, 0});
  in.boundary.push_back({0, width, 0});
  in.frame = Frame::from_polygon(in.boundary);
  in.constraints = std::move(constraints);
  in.max_edge = max_edge;
  in.min_angle_deg = 20;
  in.snap_tolerance = 1e-9;
  return in;
}

TEST(StabilityRegression, SliverPolygonRefinesToTheFloorOnly) {
  // Aspect 1e4: 1 x 1e-4 at max_edge 0.1. Ruppert's refinement makes the
  // long edges Gabriel by splitting them to ~1e-4 (1e4 points each, then the
  // vertex budget); with the floor max_edge / 64 they stop at 640.
  const PolygonCdtOutput out = triangulate_constrained(strip(1e-4, 0.1));
  EXPECT_FALSE(out.refinement_truncated);
  EXPECT_LT(out.positions.size(), 3000u);  // was 10242
  EXPECT_NEAR(test::triangulated_area(out), 1e-4, 1e-12);
  for (const auto& t : out.triangles)
    EXPECT_GT(dot(cross(out.positions[std::size_t(t[1])] - out.positions[std::size_t(t[0])],
                        out.positions[std::size_t(t[2])] - out.positions[std::size_t(t[0])]),
                  Vec3{0, 0, 1}),
              0.0);
}

TEST(StabilityRegression, CloseParallelConstraintsRefineToTheFloorOnly) {
  // Two constraints 1e-4 apart across a unit square (a thin penumbra band).
  PolygonCdtInput in = strip(1.0, 0.1,
                             {{{0, 0.5, 0}, {1, 0.5, 0}, 2}, {{0, 0.5001, 0}, {1, 0.5001, 0}, 2}});
  const PolygonCdtOutput out = triangulate_constrained(in);
  EXPECT_FALSE(out.refinement_truncated);
  EXPECT_LT(out.positions.size(), 8000u);  // 4432 (640 points per line, graded out); was 16842
  EXPECT_NEAR(test::triangulated_area(out), 1.0, 1e-12);
  double covered = 0;
  for (const auto& e : out.constrained_edges) covered += distance(e.a, e.b);
  EXPECT_NEAR(covered, 2.0, 1e-12) << "both constraints stay edges";
}

}  // namespace
}  // namespace penumbra
