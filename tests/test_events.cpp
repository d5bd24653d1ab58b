// Critical-surface tracing (meshing/events.cpp) against independent truth:
// analytic shadows of squares under a square light, a box on the floor,
// visibility trimming with a known cut, brute-force enumeration of all
// vertex-edge pairs on random scenes, and the order of the discontinuities
// measured on the exact form factor.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <map>

#include "meshing/discontinuity.h"
#include "meshing/events_internal.h"
#include "radiosity/form_factor.h"
#include "visibility/shaft.h"
#include "scene/obj_loader.h"
#include "support/run.h"
#include "support/scene_builder.h"
#include "util/random.h"
#include "visibility/visibility.h"

namespace penumbra {
namespace {

using test::horizontal;
using test::random_unit;
using test::SceneBuilder;

/// A polygon at y = 0 facing up from (x, z) corners in either winding.
std::vector<Vec3> floor_polygon(const std::vector<Vec2>& xz) {
  std::vector<Vec3> v;
  for (const Vec2& q : xz) v.push_back({q.x, 0, q.y});
  if (newell_normal(v).y < 0) std::reverse(v.begin(), v.end());
  return v;
}

struct Pair {
  Scene scene;
  int light = 0, floor = 1;
  std::vector<int> occluders;
};

/// Polygon 0: light, polygon 1: floor, then the given occluders.
Pair make_pair_scene(const std::vector<Vec3>& light, const std::vector<Vec3>& floor,
                     const std::vector<std::vector<Vec3>>& occluders) {
  SceneBuilder b;
  const int white = b.material("white", {0.5f, 0.5f, 0.5f});
  const int lamp = b.material("lamp", {0, 0, 0}, {1, 1, 1});
  b.polygon(light, lamp).polygon(floor, white);
  Pair s;
  for (const auto& o : occluders) {
    b.polygon(o, white);
    s.occluders.push_back(int(s.occluders.size()) + 2);
  }
  s.scene = b.build();
  return s;
}

std::vector<TracedSegment> trace(const Pair& s, bool trim = true) {
  const auto vis = build_scene_visibility(s.scene);
  EventOptions opt;
  opt.trim = trim;
  return trace_events(s.scene, s.light, s.floor, s.occluders, *vis, opt);
}

bool same(const TracedSegment& s, const Vec3& a, const Vec3& b, double tol) {
  return (distance(s.a, a) <= tol && distance(s.b, b) <= tol) ||
         (distance(s.a, b) <= tol && distance(s.b, a) <= tol);
}

int count_same(const std::vector<TracedSegment>& segs, const Vec3& a, const Vec3& b, double tol) {
  return int(
      std::count_if(segs.begin(), segs.end(), [&](const TracedSegment& s) { return same(s, a, b, tol); }));
}

int count_kind(const std::vector<TracedSegment>& segs, DiscontinuityKind k) {
  return int(std::count_if(segs.begin(), segs.end(), [&](const TracedSegment& s) { return s.kind == k; }));
}

/// (f): every segment lies in the receiver's plane and polygon (1e-9 of the
/// scene), has distinct ends and names its light, receiver and occluder.
void expect_valid(const Scene& scene, const std::vector<TracedSegment>& segs, int light, int receiver,
                  const std::vector<int>& occluders) {
  const double eps = 1e-9 * scene.size();
  const ScenePolygon& r = scene.polygons[std::size_t(receiver)];
  const Frame f = Frame::from_polygon(r.vertices);
  std::vector<Vec2> poly;
  for (const Vec3& p : r.vertices) poly.push_back(f.to_local(p));
  auto inside = [&](const Vec3& x) {
    const Vec2 q = f.to_local(x);
    if (point_in_polygon(poly, q)) return true;
    for (std::size_t i = 0; i < poly.size(); ++i)
      if (segment_distance(poly[i], poly[(i + 1) % poly.size()], q) <= eps) return true;
    return false;
  };
  for (const TracedSegment& s : segs) {
    EXPECT_EQ(s.light, light);
    EXPECT_EQ(s.receiver, receiver);
    EXPECT_NE(std::find(occluders.begin(), occluders.end(), s.occluder), occluders.end());
    EXPECT_EQ(s.type == EventType::contact, s.kind == DiscontinuityKind::d0);
    EXPECT_GT(distance(s.a, s.b), SceneTolerances::of(scene).length);
    for (const Vec3& x : {s.a, s.b, lerp(s.a, s.b, 0.5)}) {
      EXPECT_LE(std::abs(r.plane.signed_distance(x)), eps) << x;
      EXPECT_TRUE(inside(x)) << x;
    }
  }
}

// ---- (a) parallel squares: D1 lines ------------------------------------------------

/// Unit light at y = 2 facing down, occluder [0.2, 0.8]^2 at y = 1. Every light
/// edge is parallel to two occluder edges; the shadow of occluder edge
/// x = xo cast from light edge x = xl is the floor line x = 2 xo - xl with
/// z = 2 p - l over p in [0.2, 0.8], l in [0, 1]: [-0.6, 1.6]. Same in z.
/// x -> offset + scale x, for the same scene at other magnitudes.
struct Similarity {
  double scale = 1;
  Vec3 offset;
  Vec3 operator()(const Vec3& x) const { return offset + x * scale; }
  std::vector<Vec3> operator()(std::vector<Vec3> v) const {
    for (Vec3& x : v) x = (*this)(x);
    return v;
  }
};

Pair parallel_squares(const std::vector<Vec3>& floor, bool occluder_up = true, const Similarity& m = {}) {
  return make_pair_scene(m(horizontal(0, 1, 0, 1, 2, false)), m(floor),
                         {m(horizontal(0.2, 0.8, 0.2, 0.8, 1, occluder_up))});
}

void expect_parallel_lines(const Pair& s, const std::vector<TracedSegment>& segs, const Similarity& m = {}) {
  const double tol = 1e-9 * s.scene.size();
  for (double c : {-0.6, 0.4, 0.6, 1.6}) {
    EXPECT_EQ(count_same(segs, m({c, 0, -0.6}), m({c, 0, 1.6}), tol), 1) << "x = " << c;
    EXPECT_EQ(count_same(segs, m({-0.6, 0, c}), m({1.6, 0, c}), tol), 1) << "z = " << c;
  }
  EXPECT_EQ(segs.size(), 8u);
  EXPECT_EQ(count_kind(segs, DiscontinuityKind::d1), 8);
}

TEST(EventsAnalytic, ParallelSquaresGiveEightD1Lines) {
  for (bool up : {true, false}) {
    const Pair s = parallel_squares(horizontal(-2, 3, -2, 3, 0, true), up);
    for (bool trim : {true, false}) {
      const auto segs = trace(s, trim);
      expect_parallel_lines(s, segs);
      expect_valid(s.scene, segs, s.light, s.floor, s.occluders);
    }
  }
}

TEST(EventsAnalytic, ParallelSquaresAtAnyMagnitude) {
  // Every tolerance is relative to the scene; the offset (ten scene sizes)
  // also exercises the Visibility epsilon, which grows with the coordinates.
  for (double scale : {1e-4, 1e4}) {
    const Similarity m{scale, Vec3{30, -20, 50} * scale};
    const Pair s = parallel_squares(horizontal(-2, 3, -2, 3, 0, true), true, m);
    const auto segs = trace(s);
    expect_parallel_lines(s, segs, m);
    expect_valid(s.scene, segs, s.light, s.floor, s.occluders);
  }
}

TEST(EventsAnalytic, OccludersFromTheShaft) {
  Pair s = parallel_squares(horizontal(-2, 3, -2, 3, 0, true));
  std::vector<int> occ;
  ASSERT_EQ(classify_pair(s.scene, s.light, s.floor, &occ), PairClass::partial);
  EXPECT_EQ(occ, s.occluders);
  expect_parallel_lines(s, trace(s));
}

// ---- (b) a rotated square: generic D2 ----------------------------------------------

TEST(EventsAnalytic, RotatedSquareGivesSixteenD2Segments) {
  // Diamond of radius 0.3 about (0.5, 1, 0.5). A diamond edge's wedge from a
  // light vertex meets the light's plane in a diagonal line, which supports
  // the light only at the two corners across it; a diamond vertex's wedge
  // with a light edge keeps both its edges on one side only when that edge is
  // perpendicular to the diamond's axis through the vertex.
  const std::vector<Vec3> d{{0.8, 1, 0.5}, {0.5, 1, 0.8}, {0.2, 1, 0.5}, {0.5, 1, 0.2}};
  const Pair s = make_pair_scene(horizontal(0, 1, 0, 1, 2, false), horizontal(-2, 3, -2, 3, 0, true), {d});
  const auto segs = trace(s);
  const double tol = 1e-9 * s.scene.size();
  auto proj = [](const Vec3& occ, const Vec3& light) {
    return Vec3{2 * occ.x - light.x, 0, 2 * occ.z - light.z};
  };
  const Vec3 l00{0, 2, 0}, l10{1, 2, 0}, l01{0, 2, 1}, l11{1, 2, 1};
  const std::pair<int, std::vector<Vec3>> ve[] = {
      {0, {l00, l11}}, {1, {l10, l01}}, {2, {l00, l11}}, {3, {l10, l01}}};
  for (const auto& [e, lights] : ve)
    for (const Vec3& v : lights) {
      const Vec3 &a = d[std::size_t(e)], &b = d[std::size_t(e + 1) % 4];
      EXPECT_EQ(count_same(segs, proj(a, v), proj(b, v), tol), 1) << "edge " << e << " from " << v;
    }
  const std::pair<int, std::vector<std::pair<Vec3, Vec3>>> ev[] = {{0, {{l00, l01}, {l10, l11}}},
                                                                   {2, {{l00, l01}, {l10, l11}}},
                                                                   {1, {{l00, l10}, {l01, l11}}},
                                                                   {3, {{l00, l10}, {l01, l11}}}};
  for (const auto& [w, edges] : ev)
    for (const auto& [l0, l1] : edges)
      EXPECT_EQ(count_same(segs, proj(d[std::size_t(w)], l0), proj(d[std::size_t(w)], l1), tol), 1)
          << "vertex " << w;
  EXPECT_EQ(segs.size(), 16u);
  EXPECT_EQ(count_kind(segs, DiscontinuityKind::d2), 16);
  expect_valid(s.scene, segs, s.light, s.floor, s.occluders);
}

// ---- (c) a box on the floor: contacts, silhouettes only ------------------------------

TEST(EventsAnalytic, BoxOnTheFloor) {
  // Box [0.2, 0.8] x [0, 0.4] x [0.2, 0.8] under a small light [0.4, 0.6]^2 at
  // y = 2: from every light vertex only the top faces the light, so the top
  // edges are the silhouettes and the vertical edges never are. The top edge
  // x = 0.2 seen from light edge x = xl falls at x = xl + 1.25 (0.2 - xl)
  // (1.25 = 2 / (2 - 0.4)), z in 1.25 [0.2, 0.8] - 0.25 [0.4, 0.6] = [0.1, 0.9].
  SceneBuilder b;
  const int white = b.material("white", {0.5f, 0.5f, 0.5f});
  const int lamp = b.material("lamp", {0, 0, 0}, {1, 1, 1});
  b.polygon(horizontal(0.4, 0.6, 0.4, 0.6, 2, false), lamp).polygon(horizontal(-2, 3, -2, 3, 0, true), white);
  b.box({0.2, 0, 0.2}, {0.8, 0.4, 0.8}, white);
  Pair s;
  s.scene = b.build();
  ASSERT_EQ(classify_pair(s.scene, s.light, s.floor, &s.occluders), PairClass::partial);
  const auto segs = trace(s);
  expect_valid(s.scene, segs, s.light, s.floor, s.occluders);
  const double tol = 1e-9 * s.scene.size();
  const Vec3 c[4] = {{0.2, 0, 0.2}, {0.8, 0, 0.2}, {0.8, 0, 0.8}, {0.2, 0, 0.8}};
  for (int k = 0; k < 4; ++k)
    EXPECT_EQ(count_same(segs, c[k], c[(k + 1) % 4], tol), 1) << "bottom edge " << k;
  EXPECT_EQ(count_kind(segs, DiscontinuityKind::d0), 4);
  for (double x : {0.1, 0.15, 0.85, 0.9}) {
    EXPECT_EQ(count_same(segs, {x, 0, 0.1}, {x, 0, 0.9}, tol), 1) << "x = " << x;
    EXPECT_EQ(count_same(segs, {0.1, 0, x}, {0.9, 0, x}, tol), 1) << "z = " << x;
  }
  EXPECT_EQ(count_kind(segs, DiscontinuityKind::d1), 8);
  EXPECT_EQ(count_kind(segs, DiscontinuityKind::d2), 0);  // no vertical (back) edge casts anything
  EXPECT_EQ(segs.size(), 12u);
}

TEST(EventsAnalytic, EdgeReachingAboveTheLightOrBelowTheFloor) {
  // A wall x = 1.5, z in [0.5, 0.7]. The wedge of light vertex (1, 2, 0) and
  // its edge z = 0.5 is the plane x - z = 1, which supports the light. Only
  // the part of the edge between the floor and the light's height casts a
  // shadow, x = v + s (p - v) with s = 2 / (2 - y) from 1 to infinity: the ray
  // from the edge's floor image (1.5, 0, 0.5) (or, with the edge starting at
  // y = 1, (2, 0, 1)) along (1, 0, 1), clipped by the floor at (3, 0, 2).
  for (double bottom : {1.0, -1.0}) {
    const Pair s = make_pair_scene(horizontal(0, 1, 0, 1, 2, false), horizontal(-2, 3, -2, 3, 0, true),
                                   {{{1.5, bottom, 0.5}, {1.5, 3, 0.5}, {1.5, 3, 0.7}, {1.5, bottom, 0.7}}});
    const auto segs = trace(s);
    expect_valid(s.scene, segs, s.light, s.floor, s.occluders);
    const Vec3 start = bottom > 0 ? Vec3{2, 0, 1} : Vec3{1.5, 0, 0.5};
    ASSERT_EQ(count_same(segs, start, {3, 0, 2}, 1e-9 * s.scene.size()), 1) << "bottom " << bottom;
    for (const TracedSegment& t : segs)
      EXPECT_TRUE(!same(t, start, {3, 0, 2}, 1e-9 * s.scene.size()) || t.kind == DiscontinuityKind::d2);
  }
}

// ---- (d) nothing in the way -----------------------------------------------------------

TEST(EventsAnalytic, UnoccludedPairHasNoEvents) {
  Pair s = make_pair_scene(horizontal(0, 1, 0, 1, 2, false), horizontal(-2, 3, -2, 3, 0, true), {});
  std::vector<int> occ;
  EXPECT_EQ(classify_pair(s.scene, s.light, s.floor, &occ), PairClass::unoccluded);
  EXPECT_TRUE(occ.empty());
  EXPECT_TRUE(trace(s).empty());
}

// ---- (e) trimming -----------------------------------------------------------------------

TEST(EventsTrim, SecondOccluderCutsTheCriticalSurface) {
  // The squares of (a) plus a plate at y = 0.5 over z >= 1. The D1 surface of
  // occluder edge x = 0.2 and light edge x = 0 reaches floor point (0.4, 0, z)
  // along lines from (0, 2, l) through (0.2, 1, (z + l) / 2), which cross
  // y = 0.5 at z' = (3 z + l) / 4; some line is clear while z' < 1 for the
  // smallest l on the surface, l = 0 (from z >= 0.4): the trace ends at z = 4/3.
  Pair s =
      make_pair_scene(horizontal(0, 1, 0, 1, 2, false), horizontal(-2, 3, -2, 3, 0, true),
                      {horizontal(0.2, 0.8, 0.2, 0.8, 1, true), horizontal(-1.5, 2.5, 1, 2.5, 0.5, true)});
  auto on_line = [&](const std::vector<TracedSegment>& segs) {
    std::vector<TracedSegment> out;
    for (const TracedSegment& t : segs)
      if (t.occluder == 2 && std::abs(t.a.x - 0.4) < 1e-9 && std::abs(t.b.x - 0.4) < 1e-9) out.push_back(t);
    return out;
  };
  const auto trimmed = trace(s, true), full = trace(s, false);
  expect_valid(s.scene, trimmed, s.light, s.floor, s.occluders);
  expect_valid(s.scene, full, s.light, s.floor, s.occluders);
  const auto t = on_line(trimmed), f = on_line(full);
  ASSERT_EQ(t.size(), 1u);
  ASSERT_EQ(f.size(), 1u);
  const double tol = 1e-6 * s.scene.size();
  EXPECT_NEAR(std::min(t[0].a.z, t[0].b.z), -0.6, tol);
  EXPECT_NEAR(std::max(t[0].a.z, t[0].b.z), 4.0 / 3.0, tol);
  EXPECT_NEAR(std::max(f[0].a.z, f[0].b.z), 1.6, 1e-9 * s.scene.size());
  EXPECT_GT(distance(f[0].a, f[0].b), distance(t[0].a, t[0].b) + 0.2);
}

TEST(EventsTrim, VisibleIntervalsFindTheChanges) {
  const auto iv = events::visible_intervals([](double t) { return t > 0.3 && t < 0.7; }, 16, 30);
  ASSERT_EQ(iv.size(), 1u);
  EXPECT_NEAR(iv[0].first, 0.3, 1e-8);
  EXPECT_NEAR(iv[0].second, 0.7, 1e-8);
  EXPECT_TRUE(events::visible_intervals([](double) { return false; }, 16, 30).empty());
  const auto all = events::visible_intervals([](double) { return true; }, 16, 30);
  ASSERT_EQ(all.size(), 1u);
  EXPECT_EQ(all[0], std::make_pair(0.0, 1.0));
}

// ---- (f) clipping to non-convex receivers -------------------------------------------------

TEST(EventsClip, NonConvexFloorClipsTheTraces) {
  // The squares of (a) over an L-shaped floor missing x > 0.5, z > 0.5: the
  // lines x = 0.6 and x = 1.6 stop at z = 0.5, and so do z = 0.6 and z = 1.6.
  const Pair s =
      parallel_squares(floor_polygon({{-2, -2}, {3, -2}, {3, 0.5}, {0.5, 0.5}, {0.5, 3}, {-2, 3}}));
  const auto segs = trace(s);
  expect_valid(s.scene, segs, s.light, s.floor, s.occluders);
  const double tol = 1e-9 * s.scene.size();
  for (double c : {-0.6, 0.4}) {
    EXPECT_EQ(count_same(segs, {c, 0, -0.6}, {c, 0, 1.6}, tol), 1);
    EXPECT_EQ(count_same(segs, {-0.6, 0, c}, {1.6, 0, c}, tol), 1);
  }
  for (double c : {0.6, 1.6}) {
    EXPECT_EQ(count_same(segs, {c, 0, -0.6}, {c, 0, 0.5}, tol), 1);
    EXPECT_EQ(count_same(segs, {-0.6, 0, c}, {0.5, 0, c}, tol), 1);
  }
  EXPECT_EQ(segs.size(), 8u);
}

TEST(EventsClip, SegmentAcrossAUShape) {
  // U open towards +z: prongs x in [0, 1] and [2, 3], base z in [0, 1].
  const auto u = floor_polygon({{0, 0}, {3, 0}, {3, 3}, {2, 3}, {2, 1}, {1, 1}, {1, 3}, {0, 3}});
  const events::ReceiverClip clip(u, 1e-12);
  const auto pieces = clip.clip_segment({-1, 0, 2}, {4, 0, 2});
  ASSERT_EQ(pieces.size(), 2u);
  EXPECT_NEAR(distance(pieces[0].a, pieces[0].b), 1, 1e-12);
  EXPECT_NEAR(distance(pieces[1].a, pieces[1].b), 1, 1e-12);
  // Along the boundary: kept whole.
  const auto edge = clip.clip_segment({1, 0, 1}, {2, 0, 1});
  ASSERT_EQ(edge.size(), 1u);
  EXPECT_NEAR(distance(edge[0].a, edge[0].b), 1, 1e-12);
  EXPECT_TRUE(clip.clip_segment({1.2, 0, 2}, {1.8, 0, 2}).empty());
}
// ---- (g) brute force on random scenes -----------------------------------------------------

/// 4x4 orientation determinant of (p, q, r, s) with a row of ones, by cofactor
/// expansion: a different formula from the library's normalised wedge planes.
/// Returned relative to the edge lengths, so it is a sine-like measure.
double orient(const Vec3& p, const Vec3& q, const Vec3& r, const Vec3& s) {
  const double m[4][4] = {{p.x, p.y, p.z, 1}, {q.x, q.y, q.z, 1}, {r.x, r.y, r.z, 1}, {s.x, s.y, s.z, 1}};
  auto det3 = [&](int skip) {
    double rows[3][3];
    for (int i = 1; i < 4; ++i)
      for (int j = 0, c = 0; j < 4; ++j)
        if (j != skip) rows[i - 1][c++] = m[i][j];
    return rows[0][0] * (rows[1][1] * rows[2][2] - rows[1][2] * rows[2][1]) -
           rows[0][1] * (rows[1][0] * rows[2][2] - rows[1][2] * rows[2][0]) +
           rows[0][2] * (rows[1][0] * rows[2][1] - rows[1][1] * rows[2][0]);
  };
  double det = 0;
  for (int j = 0; j < 4; ++j) det += (j % 2 ? -1 : 1) * m[0][j] * det3(j);
  return det / (distance(p, q) * distance(p, r) * distance(p, s));
}

struct Expected {
  Vec3 a, b;
  EventType type;
  bool required;  // false: a decision or a length close to a tolerance
};

/// Liang–Barsky clip of [a, b] (on y = 0) to the floor rectangle.
bool clip_to_rect(Vec3& a, Vec3& b, double lo, double hi) {
  double t0 = 0, t1 = 1;
  const Vec3 d = b - a;
  for (const auto& [p, q] : {std::pair{-d.x, a.x - lo}, {d.x, hi - a.x}, {-d.z, a.z - lo}, {d.z, hi - a.z}}) {
    if (p == 0) {
      if (q < 0) return false;
      continue;
    }
    const double r = q / p;
    if (p < 0)
      t0 = std::max(t0, r);
    else
      t1 = std::min(t1, r);
  }
  if (t0 >= t1) return false;
  const Vec3 a0 = a;
  a = a0 + d * t0;
  b = a0 + d * t1;
  return true;
}

/// Central projection of q from `from` onto the floor y = 0.
Vec3 to_floor(const Vec3& from, const Vec3& q) { return from + (q - from) * (from.y / (from.y - q.y)); }

/// Sides of the points `pts` relative to the plane (p, q, r): +1, -1, 0 (split), 2 (ambiguous).
int side_of_all(const Vec3& p, const Vec3& q, const Vec3& r, const std::vector<Vec3>& pts, double margin) {
  bool pos = false, neg = false, near = false;
  for (const Vec3& s : pts) {
    if (distance(s, p) < 1e-12 || distance(s, q) < 1e-12 || distance(s, r) < 1e-12) continue;
    const double o = orient(p, q, r, s);
    near = near || std::abs(o) < margin;
    pos = pos || o > 0;
    neg = neg || o < 0;
  }
  if (near) return 2;
  return pos && neg ? 0 : 1;
}

void add_expected(std::vector<Expected>& out, Vec3 a, Vec3 b, EventType type, bool decided) {
  if (!clip_to_rect(a, b, -3, 4)) return;
  out.push_back({a, b, type, decided && distance(a, b) > 1e-6});
}

/// All light-vertex x occluder-edge and occluder-vertex x light-edge pairs of
/// free quads (every edge a silhouette), extremality decided by `orient`.
std::vector<Expected> brute_force(const std::vector<Vec3>& light,
                                  const std::vector<std::vector<Vec3>>& quads) {
  const double margin = 1e-6;
  std::vector<Expected> out;
  for (const auto& q : quads)
    for (std::size_t i = 0; i < 4; ++i) {
      const Vec3 &a = q[i], &b = q[(i + 1) % 4];
      for (const Vec3& v : light) {
        const int s = side_of_all(v, a, b, light, margin);
        if (s != 0) add_expected(out, to_floor(v, a), to_floor(v, b), EventType::ve, s == 1);
      }
      const Vec3 &w = q[i], &prev = q[(i + 3) % 4], &next = q[(i + 1) % 4];
      for (std::size_t j = 0; j < light.size(); ++j) {
        const Vec3 &l0 = light[j], &l1 = light[(j + 1) % light.size()];
        const int s = side_of_all(l0, l1, w, {prev, next}, margin);
        if (s != 0) add_expected(out, to_floor(l0, w), to_floor(l1, w), EventType::ev, s == 1);
      }
    }
  return out;
}

/// Rectangle about c spanned by unit u, v with half sizes hu, hv.
std::vector<Vec3> rectangle(const Vec3& c, const Vec3& u, const Vec3& v, double hu, double hv) {
  return {c - u * hu - v * hv, c + u * hu - v * hv, c + u * hu + v * hv, c - u * hu + v * hv};
}

/// A tilted (up to 10 degrees), rotated rectangular light about (0.5, 2, 0.5)
/// facing down, and 1-3 random rectangles strictly between it and the floor.
Pair random_pair(std::uint64_t seed, std::vector<Vec3>& light, std::vector<std::vector<Vec3>>& quads) {
  Rng rng(seed);
  const double phi = 2 * kPi * rng.uniform(), tilt = (rng.uniform() - 0.5) * (20 * kPi / 180);
  const Vec3 u{std::cos(phi), 0, std::sin(phi)}, w{-std::sin(phi), 0, std::cos(phi)};
  const Vec3 v = w * std::cos(tilt) + Vec3{0, std::sin(tilt), 0};
  light = rectangle({0.5, 2, 0.5}, u, v, 0.3 + 0.3 * rng.uniform(), 0.3 + 0.3 * rng.uniform());
  if (newell_normal(light).y > 0) std::reverse(light.begin(), light.end());
  const int n = 1 + int(rng.next_u32() % 3);
  quads.clear();
  for (int k = 0; k < n; ++k) {
    const Vec3 c{rng.uniform(), 0.7 + 0.6 * rng.uniform(), rng.uniform()};
    const Vec3 nrm = random_unit(rng);
    const Vec3 a = normalize(cross(nrm, std::abs(nrm.x) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0}));
    quads.push_back(rectangle(c, a, cross(nrm, a), 0.05 + 0.2 * rng.uniform(), 0.05 + 0.2 * rng.uniform()));
  }
  return make_pair_scene(light, horizontal(-3, 4, -3, 4, 0, true), quads);
}

/// Matches traced segments one to one with the expected ones (trim off).
void expect_matches(const Pair& s, const std::vector<TracedSegment>& segs, const std::vector<Expected>& want,
                    std::uint64_t seed, int& required) {
  const double tol = 1e-8 * s.scene.size();
  std::vector<bool> used(want.size(), false);
  for (const TracedSegment& t : segs) {
    EXPECT_EQ(t.kind, DiscontinuityKind::d2) << "seed " << seed;
    bool found = false;
    for (std::size_t k = 0; k < want.size() && !found; ++k)
      if (!used[k] && want[k].type == t.type && same(t, want[k].a, want[k].b, tol)) used[k] = found = true;
    EXPECT_TRUE(found) << "seed " << seed << ": unexpected " << t.a << " " << t.b;
  }
  for (std::size_t k = 0; k < want.size(); ++k) {
    required += want[k].required;
    EXPECT_TRUE(used[k] || !want[k].required)
        << "seed " << seed << ": missing " << want[k].a << " " << want[k].b;
  }
}

TEST(EventsBruteForce, RandomQuadsMatchAllVertexEdgePairs) {
  int required = 0;
  for (std::uint64_t seed = 1; seed <= 200; ++seed) {
    std::vector<Vec3> light;
    std::vector<std::vector<Vec3>> quads;
    const Pair s = random_pair(seed, light, quads);
    const auto segs = trace(s, false);
    expect_valid(s.scene, segs, s.light, s.floor, s.occluders);
    expect_matches(s, segs, brute_force(light, quads), seed, required);
  }
  EXPECT_GT(required, 1000);  // the scenes exercise plenty of pairs
}

/// A box about c with the rotated axes (a0, a1, a2) and half sizes h: corners
/// indexed by bits (x, y, z) like SceneBuilder::box, faces with outward normals.
struct Box {
  Vec3 corner[8];
  static constexpr int face[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4},
                                     {2, 3, 7, 6}, {1, 2, 6, 5}, {0, 4, 7, 3}};
  std::vector<Vec3> polygon(int f) const {
    return {corner[face[f][0]], corner[face[f][1]], corner[face[f][2]], corner[face[f][3]]};
  }
};

Box random_box(Rng& rng) {
  const Vec3 c{rng.uniform(), 0.8 + 0.4 * rng.uniform(), rng.uniform()};
  const Vec3 a0 = random_unit(rng);
  const Vec3 a1 = normalize(cross(a0, std::abs(a0.x) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0}));
  const Vec3 a2 = cross(a0, a1);
  const double h[3] = {0.05 + 0.15 * rng.uniform(), 0.05 + 0.15 * rng.uniform(), 0.05 + 0.15 * rng.uniform()};
  // Corner order of SceneBuilder::box: 0 lo, 1 +x, 2 +x+y, 3 +y, then the same at +z.
  const int bits[8][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}, {0, 0}, {1, 0}, {1, 1}, {0, 1}};
  Box b;
  for (int k = 0; k < 8; ++k)
    b.corner[k] = c + a0 * (bits[k][0] ? h[0] : -h[0]) + a1 * (bits[k][1] ? h[1] : -h[1]) +
                  a2 * (k >= 4 ? h[2] : -h[2]);
  return b;
}

/// Brute force for closed boxes: an edge is a silhouette from v when exactly
/// one of its two faces faces v (the sign of n . (v - a)); a corner is
/// extremal for a light edge when its three edges end on one side.
std::vector<Expected> brute_force_boxes(const std::vector<Vec3>& light, const std::vector<Box>& boxes) {
  const double margin = 1e-6;
  std::vector<Expected> out;
  for (const Box& b : boxes) {
    std::map<std::pair<int, int>, std::vector<int>> faces_of_edge;
    for (int f = 0; f < 6; ++f)
      for (int i = 0; i < 4; ++i)
        faces_of_edge[std::minmax(Box::face[f][i], Box::face[f][(i + 1) % 4])].push_back(f);
    for (const auto& [e, faces] : faces_of_edge) {
      const Vec3 &a = b.corner[e.first], &c = b.corner[e.second];
      for (const Vec3& v : light) {
        bool ambiguous = false;
        int facing = 0;
        for (int f : faces) {
          const double d = dot(normalize(newell_normal(b.polygon(f))), normalize(v - a));
          ambiguous = ambiguous || std::abs(d) < margin;
          facing += d > 0;
        }
        const int s = side_of_all(v, a, c, light, margin);
        if (s != 0 && (facing == 1 || ambiguous))
          add_expected(out, to_floor(v, a), to_floor(v, c), EventType::ve, s == 1 && !ambiguous);
      }
    }
    for (int w = 0; w < 8; ++w) {
      std::vector<Vec3> ends;
      for (const auto& [e, faces] : faces_of_edge)
        if (e.first == w || e.second == w) ends.push_back(b.corner[e.first == w ? e.second : e.first]);
      for (std::size_t j = 0; j < light.size(); ++j) {
        const Vec3 &l0 = light[j], &l1 = light[(j + 1) % light.size()];
        const int s = side_of_all(l0, l1, b.corner[w], ends, margin);
        if (s != 0)
          add_expected(out, to_floor(l0, b.corner[w]), to_floor(l1, b.corner[w]), EventType::ev, s == 1);
      }
    }
  }
  return out;
}

TEST(EventsBruteForce, RandomBoxesMatchSilhouettePairs) {
  int required = 0;
  for (std::uint64_t seed = 1; seed <= 100; ++seed) {
    Rng rng(seed, 7);
    std::vector<Vec3> light = rectangle({0.5, 2, 0.5}, {1, 0, 0}, {0, 0, 1}, 0.3 + 0.3 * rng.uniform(), 0.4);
    if (newell_normal(light).y > 0) std::reverse(light.begin(), light.end());
    std::vector<Box> boxes;
    std::vector<std::vector<Vec3>> polys;
    for (int k = 0, n = 1 + int(rng.next_u32() % 2); k < n; ++k) {
      boxes.push_back(random_box(rng));
      for (int f = 0; f < 6; ++f) polys.push_back(boxes.back().polygon(f));
    }
    const Pair s = make_pair_scene(light, horizontal(-3, 4, -3, 4, 0, true), polys);
    const auto segs = trace(s, false);
    expect_valid(s.scene, segs, s.light, s.floor, s.occluders);
    expect_matches(s, segs, brute_force_boxes(light, boxes), seed, required);
  }
  EXPECT_GT(required, 500);
}

TEST(EventsTrim, ConvexOccludersDoNotHideTheirOwnSilhouettes) {
  // A wedge tangent to a convex box never enters it, so trimming must keep
  // every piece whole when nothing else is in the way: the nudge past the
  // occluder's own faces works.
  for (std::uint64_t seed = 1; seed <= 30; ++seed) {
    Rng rng(seed, 11);
    const Box b = random_box(rng);
    std::vector<std::vector<Vec3>> polys;
    for (int f = 0; f < 6; ++f) polys.push_back(b.polygon(f));
    const Pair s =
        make_pair_scene(horizontal(0, 1, 0, 1, 2, false), horizontal(-3, 4, -3, 4, 0, true), polys);
    const auto trimmed = trace(s, true), full = trace(s, false);
    ASSERT_EQ(trimmed.size(), full.size()) << "seed " << seed;
    for (const TracedSegment& t : full)
      EXPECT_EQ(count_same(trimmed, t.a, t.b, 1e-12 * s.scene.size()), 1) << "seed " << seed;
  }
}

// ---- a real scene ---------------------------------------------------------------------------

TEST(EventsScene, CornellBoxPairsAreValid) {
  // Every partial (light, receiver) pair of the Cornell box: the invariants of
  // (f), contacts where the blocks stand, D2 shadows (the blocks are rotated
  // against the light), and trimming only ever shortens.
  const Scene scene = load_obj(test::source_path("scenes/cornell_box.obj"));
  const auto vis = build_scene_visibility(scene);
  int counts[3] = {0, 0, 0}, pairs = 0;
  for (int l : scene.lights)
    for (int r = 0; r < int(scene.polygons.size()); ++r) {
      std::vector<int> occ;
      if (r == l || classify_pair(scene, l, r, &occ) != PairClass::partial) continue;
      ++pairs;
      EventOptions untrimmed;
      untrimmed.trim = false;
      const auto segs = trace_events(scene, l, r, occ, *vis);
      const auto full = trace_events(scene, l, r, occ, *vis, untrimmed);
      expect_valid(scene, segs, l, r, occ);
      expect_valid(scene, full, l, r, occ);
      double len = 0, full_len = 0;
      for (const TracedSegment& t : segs) len += distance(t.a, t.b), ++counts[int(t.kind)];
      for (const TracedSegment& t : full) full_len += distance(t.a, t.b);
      EXPECT_LE(len, full_len * (1 + 1e-12) + 1e-9 * scene.size()) << "receiver " << r;
    }
  EXPECT_GT(pairs, 0);
  EXPECT_GT(counts[2], 0);
  EXPECT_EQ(counts[0], 8);  // the blocks' bottom edges (measured: 42 D2, no D1)
}

// ---- EEE surfaces -------------------------------------------------------------------------

/// Closest distance between the segments [p0, p1] and [q0, q1] (clamped
/// parameters, Lumelsky 1985's case analysis reduced to projections).
double segments_distance(const Vec3& p0, const Vec3& p1, const Vec3& q0, const Vec3& q1) {
  const Vec3 d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const double a = dot(d1, d1), e = dot(d2, d2), f = dot(d2, r), c = dot(d1, r), b = dot(d1, d2);
  const double den = a * e - b * b;
  double s = den > 1e-18 * a * e ? std::clamp((b * f - c * e) / den, 0.0, 1.0) : 0.0;
  double t = std::clamp((b * s + f) / e, 0.0, 1.0);
  s = std::clamp((b * t - c) / a, 0.0, 1.0);
  return distance(p0 + d1 * s, q0 + d2 * t);
}

std::vector<std::array<Vec3, 2>> edges_of(const ScenePolygon& p) {
  std::vector<std::array<Vec3, 2>> out;
  for (std::size_t i = 0; i < p.vertices.size(); ++i) out.push_back({p.vertices[i], p.vertices[(i + 1) % p.vertices.size()]});
  return out;
}

/// Whether some line through the receiver point x meets an edge of the light
/// and two edges of the occluders, within tol: brute force from x (the plane
/// through x and one occluder edge cuts the light edge's line at l, and the
/// segment [x, l] must pass within tol of both occluder edges), independent
/// of the tracer's parametrisation along the light edge.
bool on_an_eee_line(const Scene& scene, int light, const std::vector<int>& occluders, const Vec3& x, double tol) {
  std::vector<std::array<Vec3, 2>> occ;
  for (int o : occluders)
    for (const auto& e : edges_of(scene.polygons[std::size_t(o)])) occ.push_back(e);
  for (const auto& [p0, p1] : edges_of(scene.polygons[std::size_t(light)]))
    for (std::size_t i = 0; i < occ.size(); ++i) {
      const Vec3 n = cross(occ[i][0] - x, occ[i][1] - x);
      const double along = dot(n, p1 - p0);
      if (std::abs(along) < 1e-12 * length(n) * length(p1 - p0)) continue;
      const double t = dot(n, x - p0) / along;
      if (t < -1e-9 || t > 1 + 1e-9) continue;
      const Vec3 l = p0 + (p1 - p0) * t;
      if (segments_distance(x, l, occ[i][0], occ[i][1]) > tol) continue;
      for (std::size_t j = 0; j < occ.size(); ++j)
        if (j != i && segments_distance(x, l, occ[j][0], occ[j][1]) <= tol) return true;
    }
  return false;
}

TEST(EventsEee, TwoStackedSquaresGiveConicTracesOnLinesThroughThreeEdges) {
  // Two squares at different heights under a square light, their shadows
  // overlapping (scenes/two_occluders.obj): EEE surfaces exist there (a line
  // grazing an edge of each square and an edge of the light). Every point
  // the tracer puts on one (its polylines' ends) must lie on such a line,
  // found here by brute force from the point itself; each chord's middle
  // within the stated error (1e-4 of the receiver's size) of one; and by
  // default (EEE left out) none is traced.
  const Scene scene = load_obj(test::source_path("scenes/two_occluders.obj"));
  const auto vis = build_scene_visibility(scene);
  const int light = scene.lights.at(0), floor = 0;
  std::vector<int> occ;
  ASSERT_EQ(classify_pair(scene, light, floor, &occ), PairClass::partial);
  EventOptions with;
  with.eee = true;
  const auto segs = trace_events(scene, light, floor, occ, *vis, with);
  expect_valid(scene, segs, light, floor, occ);
  const double size = length(scene.polygons[std::size_t(floor)].bounds.diagonal());
  int eee = 0;
  for (const TracedSegment& s : segs) {
    if (s.type != EventType::eee) continue;
    ++eee;
    EXPECT_EQ(s.kind, DiscontinuityKind::d2);
    EXPECT_TRUE(on_an_eee_line(scene, light, occ, s.a, 1e-7 * size)) << s.a;
    EXPECT_TRUE(on_an_eee_line(scene, light, occ, s.b, 1e-7 * size)) << s.b;
    EXPECT_TRUE(on_an_eee_line(scene, light, occ, lerp(s.a, s.b, 0.5), 2e-4 * size)) << lerp(s.a, s.b, 0.5);
  }
  std::printf("[ figures  ] %d EEE segments of %zu on the floor\n", eee, segs.size());
  EXPECT_GE(eee, 4);
  const auto none = trace_events(scene, light, floor, occ, *vis);
  EXPECT_EQ(std::count_if(none.begin(), none.end(), [](const TracedSegment& s) { return s.type == EventType::eee; }), 0);
  EXPECT_EQ(none.size() + std::size_t(eee), segs.size());
}

// ---- the order of the discontinuities, measured -----------------------------------------

/// Exact factor from floor point p (normal +y) to the part of the light that
/// a half-plane occluder leaves visible: its edge is the line (q, q + dir),
/// `inside` a point of it. The hidden light points are those on the
/// occluder's side of the plane through p and the edge line (p and the light
/// lie on opposite sides of the occluder's plane in these scenes). Near one
/// event this is the exact local model of the occluder.
double half_plane_factor(const ScenePolygon& light, const Vec3& p, const Vec3& q, const Vec3& dir,
                         const Vec3& inside) {
  Vec3 n = normalize(cross(q - p, dir));
  if (dot(n, inside - p) > 0) n = -n;
  const std::vector<Vec3> visible = clip_polygon(light.vertices, Plane::through(p, n));
  return visible.size() < 3 ? 0.0 : point_front_form_factor(p, {0, 1, 0}, visible, light.normal);
}

/// Jumps of the first and second derivatives of f at 0, from one-sided
/// second-order differences with step h on each side.
struct Jumps {
  double first, second;
};
Jumps jumps(const std::function<double(double)>& f, double h) {
  double r[4], l[4];
  for (int k = 0; k < 4; ++k) {
    r[k] = f(k * h);
    l[k] = f(-k * h);
  }
  const double d_right = (-3 * r[0] + 4 * r[1] - r[2]) / (2 * h);
  const double d_left = (3 * l[0] - 4 * l[1] + l[2]) / (2 * h);
  const double s_right = (2 * r[0] - 5 * r[1] + 4 * r[2] - r[3]) / (h * h);
  const double s_left = (2 * l[0] - 5 * l[1] + 4 * l[2] - l[3]) / (h * h);
  return {d_right - d_left, s_right - s_left};
}

/// The segment of `segs` passing through x (within tol), or nullptr.
const TracedSegment* through(const std::vector<TracedSegment>& segs, const Vec3& x, double tol) {
  for (const TracedSegment& s : segs)
    if (segment_distance(s.a, s.b, x) <= tol) return &s;
  return nullptr;
}

/// Jumps of the factor along +x through x0, with the half-plane occluder model.
Jumps measure(const Pair& s, const Vec3& x0, const Vec3& q, const Vec3& dir, const Vec3& inside) {
  const ScenePolygon& light = s.scene.polygons[std::size_t(s.light)];
  return jumps([&](double t) { return half_plane_factor(light, x0 + Vec3{t, 0, 0}, q, dir, inside); }, 1e-3);
}

TEST(EventsOrder, ParallelEdgesGiveAFirstDerivativeJump) {
  const Pair s = parallel_squares(horizontal(-2, 3, -2, 3, 0, true));
  const Vec3 x0{0.4, 0, 0.5};  // on the D1 line of occluder edge x = 0.2 and light edge x = 0
  const TracedSegment* t = through(trace(s), x0, 1e-9);
  ASSERT_NE(t, nullptr);
  EXPECT_EQ(t->kind, DiscontinuityKind::d1);
  const Jumps j = measure(s, x0, {0.2, 1, 0}, {0, 0, 1}, {0.5, 1, 0.5});
  // The hidden strip along the light edge x = 0 opens linearly: the slope
  // jumps by the edge's kernel-weighted length, ~0.07 (measured 7.08e-2).
  EXPECT_GT(std::abs(j.first), 1e-2);
  // Control: off every event both derivatives are continuous to the
  // differences' accuracy (measured 3e-11 and 2e-8).
  const Jumps smooth = measure(s, {0.2, 0, 0.5}, {0.2, 1, 0}, {0, 0, 1}, {0.5, 1, 0.5});
  EXPECT_LT(std::abs(smooth.first), 1e-6);
  EXPECT_LT(std::abs(smooth.second), 1e-4);
}

TEST(EventsOrder, GenericVertexEdgeGivesASecondDerivativeJump) {
  const std::vector<Vec3> d{{0.8, 1, 0.5}, {0.5, 1, 0.8}, {0.2, 1, 0.5}, {0.5, 1, 0.2}};
  const Pair s = make_pair_scene(horizontal(0, 1, 0, 1, 2, false), horizontal(-2, 3, -2, 3, 0, true), {d});
  const Vec3 x0{0.3, 0, 0.7};  // on the VE trace of light vertex (1, 2, 0) and edge d3 -> d0
  const TracedSegment* t = through(trace(s), x0, 1e-9);
  ASSERT_NE(t, nullptr);
  EXPECT_EQ(t->kind, DiscontinuityKind::d2);
  const Jumps j = measure(s, x0, d[3], d[0] - d[3], {0.5, 1, 0.5});
  // A corner triangle of the light appears, its area quadratic in the offset:
  // the slope is continuous (measured 5e-8, the differences' O(h^2) error)
  // and the curvature jumps (measured 5.1e-2).
  EXPECT_LT(std::abs(j.first), 1e-5);
  EXPECT_GT(std::abs(j.second), 1e-2);
}

TEST(EventsOrder, NonExtremalVertexEdgeIsAlsoD2ButNotTraced) {
  // The wedge of light vertex (0, 2, 0) and diamond edge d1 -> d2 cuts the
  // light (along its diagonal), so that vertex is not extremal and the wedge is
  // not traced, by the extremal-only rule. Crossing it the projected edge
  // sweeps over the vertex and the chord it cuts from the light kinks: the
  // curvature jumps here too (measured 1.1e-1). Recorded so that skipping
  // these interior-penumbra surfaces stays a conscious choice.
  const std::vector<Vec3> d{{0.8, 1, 0.5}, {0.5, 1, 0.8}, {0.2, 1, 0.5}, {0.5, 1, 0.2}};
  const Pair s = make_pair_scene(horizontal(0, 1, 0, 1, 2, false), horizontal(-2, 3, -2, 3, 0, true), {d});
  const Vec3 x0{-0.1, 0, 0.5};
  EXPECT_EQ(through(trace(s), x0, 1e-6), nullptr);
  const Jumps j = measure(s, x0, d[1], d[2] - d[1], {0.5, 1, 0.5});
  EXPECT_LT(std::abs(j.first), 1e-5);
  EXPECT_GT(std::abs(j.second), 1e-2);
}

TEST(EventsOrder, CoplanarNonParallelEdgesGiveAFirstDerivativeJump) {
  // Occluder edge (0.2, 1, 0.2) -> (0.3, 0.5, 0.8) lies in the plane x = 0.2 (2 - y)
  // that holds light edge x = 0 but is not parallel to it.
  const Vec3 q{0.2, 1, 0.2}, dir{0.1, -0.5, 0.6}, back{-0.5, 0, 0};
  const Pair s = make_pair_scene(horizontal(0, 1, 0, 1, 2, false), horizontal(-2, 3, -2, 3, 0, true),
                                 {{q, q + dir, q + dir + back, q + back}});
  const Vec3 x0{0.4, 0, 0.5};
  const TracedSegment* t = through(trace(s), x0, 1e-9);
  ASSERT_NE(t, nullptr);
  EXPECT_EQ(t->kind, DiscontinuityKind::d1);
  const Jumps j = measure(s, x0, q, dir, q + back);
  // Seen from the wedge the occluder edge projects onto the light edge's line
  // whatever its direction, so the slope jumps (measured 1.18e-1): D1, although
  // the edges are not parallel.
  EXPECT_GT(std::abs(j.first), 1e-2);
}

}  // namespace
}  // namespace penumbra
