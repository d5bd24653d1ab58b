// Checks of a mesh against its scene: a valid, conforming partition of every
// polygon (triangles on their polygon's plane and inside it, consistently
// oriented, no overlap, areas summing to the polygon's), no T-vertex across
// shared edges, finite values; and the small geometric queries they use.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "geometry/mesh.h"
#include "geometry/polygon.h"
#include "scene/scene.h"

namespace penumbra::test {

/// Edges of a triangulation used by one triangle only (by vertex index, so a
/// D0 edge, whose two sides have their own vertex copies, is one on each side).
inline std::vector<std::array<int, 2>> open_edges(const Mesh& mesh) {
  std::map<std::pair<int, int>, int> count;
  for (const auto& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) {
      const int a = t[std::size_t(k)], b = t[std::size_t((k + 1) % 3)];
      ++count[{std::min(a, b), std::max(a, b)}];
    }
  std::vector<std::array<int, 2>> out;
  for (const auto& [e, c] : count)
    if (c == 1) out.push_back({e.first, e.second});
  return out;
}

/// The polygon's outline in the 2D frame f.
inline std::vector<Vec2> loop_in(const ScenePolygon& poly, const Frame& f) {
  std::vector<Vec2> loop;
  for (const Vec3& v : poly.vertices) loop.push_back(f.to_local(v));
  return loop;
}

inline double outline_distance(const std::vector<Vec2>& loop, const Vec2& q) {
  double d = HUGE_VAL;
  for (std::size_t i = 0; i < loop.size(); ++i) d = std::min(d, segment_distance(loop[i], loop[(i + 1) % loop.size()], q));
  return d;
}

inline bool inside_or_on(const std::vector<Vec2>& loop, const Vec2& q, double tol) {
  return point_in_polygon(loop, q) || outline_distance(loop, q) <= tol;
}

/// Both ends of [a, b] within tol of one outline edge of the polygon.
inline bool on_outline_edge(const ScenePolygon& poly, const Vec3& a, const Vec3& b, double tol) {
  const auto& v = poly.vertices;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const Vec3 &p = v[i], &q = v[(i + 1) % v.size()];
    if (segment_distance(p, q, a) <= tol && segment_distance(p, q, b) <= tol) return true;
  }
  return false;
}

/// Vertices of polygon p at (within tol of) x.
inline std::vector<int> vertices_at(const Mesh& mesh, int p, const Vec3& x, double tol) {
  std::vector<int> out;
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v)
    if (mesh.vertex_polygon[v] == p && distance(mesh.positions[v], x) <= tol) out.push_back(int(v));
  return out;
}

/// Total area of a triangulation given as `positions` (Vec3) and
/// `triangles` (three indices each), such as a PolygonCdtOutput.
template <class Triangulation>
double triangulated_area(const Triangulation& out) {
  double a = 0;
  for (const auto& t : out.triangles)
    a += 0.5 * length(cross(out.positions[std::size_t(t[1])] - out.positions[std::size_t(t[0])],
                            out.positions[std::size_t(t[2])] - out.positions[std::size_t(t[0])]));
  return a;
}

inline std::size_t count_non_finite(const Mesh& mesh) {
  std::size_t bad = 0;
  for (const Rgb& b : mesh.radiosity) bad += !b.finite();
  for (const Vec3& p : mesh.positions) bad += !is_finite(p);
  return bad;
}

/// What expect_valid_partition allows.
struct PartitionTolerances {
  double position = 0;        // distance from the plane and the outline
  double area_rel = 1e-9;     // of each polygon's area, for the sum of its triangles'
  double min_thinness = 0;    // 2A / longest_edge^2 below which a triangle fails (0: not checked)
};

struct PartitionFigures {
  double thinnest = HUGE_VAL;  // smallest 2A / longest_edge^2 (~ smallest angle, radians)
  std::size_t triangles = 0;
};

namespace detail {

struct PartitionCounts {
  std::size_t bad_index = 0, bad_poly = 0, bad_plane = 0, bad_inside = 0, bad_orient = 0, dup_edges = 0,
              degenerate = 0;
};

struct PolygonFrames {
  std::vector<Frame> frames;
  std::vector<std::vector<Vec2>> loops;
  explicit PolygonFrames(const Scene& scene) {
    for (const auto& poly : scene.polygons) {
      frames.push_back(Frame::from_polygon(poly.vertices));
      loops.push_back(loop_in(poly, frames.back()));
    }
  }
  bool inside_or_on(int p, const Vec3& x, double tol) const {
    return test::inside_or_on(loops[std::size_t(p)], frames[std::size_t(p)].to_local(x), tol);
  }
  bool inside(int p, const Vec3& x) const {
    return point_in_polygon(loops[std::size_t(p)], frames[std::size_t(p)].to_local(x));
  }
};

inline bool valid_indices(const Scene& scene, const Mesh& mesh, std::size_t t) {
  const int p = mesh.triangle_polygon[t];
  if (p < 0 || std::size_t(p) >= scene.polygons.size()) return false;
  for (int v : mesh.triangles[t])
    if (v < 0 || std::size_t(v) >= mesh.vertex_count()) return false;
  return true;
}

/// The per-vertex checks of triangle t: its polygon, plane, inside, and each
/// directed edge used once.
inline void check_corners(const Scene& scene, const Mesh& mesh, const PolygonFrames& pf, std::size_t t, double tol,
                          std::set<std::pair<int, int>>& directed, PartitionCounts& c) {
  const int p = mesh.triangle_polygon[t];
  const auto& poly = scene.polygons[std::size_t(p)];
  const auto& f = mesh.triangles[t];
  for (int k = 0; k < 3; ++k) {
    const std::size_t v = std::size_t(f[std::size_t(k)]);
    if (mesh.vertex_polygon[v] != p) ++c.bad_poly;
    if (!(std::abs(poly.plane.signed_distance(mesh.positions[v])) <= tol)) ++c.bad_plane;
    if (!pf.inside_or_on(p, mesh.positions[v], tol)) ++c.bad_inside;
    if (!directed.insert({f[std::size_t(k)], f[std::size_t((k + 1) % 3)]}).second) ++c.dup_edges;
  }
}

/// 2A / longest_edge^2 of triangle t (0 for a point).
inline double thinness(const Mesh& mesh, std::size_t t, double* longest_out = nullptr) {
  const auto& f = mesh.triangles[t];
  const Vec3 &a = mesh.positions[std::size_t(f[0])], &b = mesh.positions[std::size_t(f[1])],
             &c = mesh.positions[std::size_t(f[2])];
  const double longest = std::max({distance(a, b), distance(b, c), distance(c, a)});
  if (longest_out) *longest_out = longest;
  return longest > 0 ? 2 * mesh.triangle_area(t) / (longest * longest) : 0;
}

inline bool oriented(const Scene& scene, const Mesh& mesh, std::size_t t) {
  const auto& f = mesh.triangles[t];
  const Vec3 &a = mesh.positions[std::size_t(f[0])], &b = mesh.positions[std::size_t(f[1])],
             &c = mesh.positions[std::size_t(f[2])];
  return dot(cross(b - a, c - a), scene.polygons[std::size_t(mesh.triangle_polygon[t])].normal) > 0;
}

inline void report(const PartitionCounts& c, const std::string& what, double tol, bool thinness_checked) {
  EXPECT_EQ(c.bad_index, 0u) << what << ": triangles with bad indices";
  EXPECT_EQ(c.bad_poly, 0u) << what << ": triangle vertices of another polygon";
  EXPECT_EQ(c.bad_plane, 0u) << what << ": vertices off their polygon's plane (tol " << tol << ")";
  EXPECT_EQ(c.bad_inside, 0u) << what << ": vertices or centroids outside their polygon";
  EXPECT_EQ(c.bad_orient, 0u) << what << ": flipped or zero-area triangles";
  EXPECT_EQ(c.dup_edges, 0u) << what << ": directed edges used twice (overlap or fold)";
  if (thinness_checked) {
    EXPECT_EQ(c.degenerate, 0u) << what << ": degenerate (zero-area) triangles";
  }
}

}  // namespace detail

/// Every triangle on its polygon's plane and inside it (vertices within
/// tol.position of it, centroid strictly inside), counter-clockwise about
/// the polygon's normal with positive area, no directed edge used twice, and
/// the areas of each polygon's triangles summing to its area (relative
/// tol.area_rel); with tol.min_thinness, no triangle thinner than that.
/// Returns the thinnest triangle for the figures.
inline PartitionFigures expect_valid_partition(const Scene& scene, const Mesh& mesh, const std::string& what,
                                               const PartitionTolerances& tol) {
  PartitionFigures out;
  out.triangles = mesh.triangle_count();
  EXPECT_EQ(mesh.vertex_polygon.size(), mesh.vertex_count()) << what;
  EXPECT_EQ(mesh.triangle_polygon.size(), mesh.triangle_count()) << what;
  if (mesh.vertex_polygon.size() != mesh.vertex_count() || mesh.triangle_polygon.size() != mesh.triangle_count())
    return out;
  const detail::PolygonFrames pf(scene);
  std::vector<double> area(scene.polygons.size(), 0.0);
  std::set<std::pair<int, int>> directed;
  detail::PartitionCounts c;
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
    if (!detail::valid_indices(scene, mesh, t)) {
      ++c.bad_index;
      continue;
    }
    const int p = mesh.triangle_polygon[t];
    detail::check_corners(scene, mesh, pf, t, tol.position, directed, c);
    if (!detail::oriented(scene, mesh, t)) ++c.bad_orient;
    double longest = 0;
    const double thin = detail::thinness(mesh, t, &longest);
    if (longest > 0) out.thinnest = std::min(out.thinnest, thin);
    if (tol.min_thinness > 0 && !(thin >= tol.min_thinness) && ++c.degenerate <= 3)
      ADD_FAILURE() << what << ": degenerate triangle " << t << " on polygon " << p << " at "
                    << mesh.triangle_centroid(t) << ", area " << mesh.triangle_area(t) << ", longest edge " << longest;
    if (!pf.inside(p, mesh.triangle_centroid(t))) ++c.bad_inside;
    area[std::size_t(p)] += mesh.triangle_area(t);
  }
  detail::report(c, what, tol.position, tol.min_thinness > 0);
  for (std::size_t p = 0; p < area.size(); ++p)
    EXPECT_NEAR(area[p], scene.polygons[p].area, scene.polygons[p].area * tol.area_rel) << what << ", polygon " << p;
  return out;
}

/// Vertices sorted along one axis (the widest of their bounding box), for
/// look-ups of those within [lo - tol, hi + tol] of an edge's extent along
/// that axis.
class AxisIndex {
 public:
  AxisIndex() = default;
  AxisIndex(const Mesh& mesh, std::vector<std::size_t> vertices) : mesh_(&mesh), v_(std::move(vertices)) {
    Bounds3 b;
    for (std::size_t v : v_) b.extend(mesh.positions[v]);
    const Vec3 d = b.diagonal();
    axis_ = d.x >= d.y && d.x >= d.z ? 0 : d.y >= d.z ? 1 : 2;
    std::sort(v_.begin(), v_.end(), [&](std::size_t a, std::size_t c) { return key(a) < key(c); });
  }
  template <class F>
  void near(const Vec3& a, const Vec3& b, double tol, F&& f) const {
    if (v_.empty()) return;
    const double lo = std::min(a[axis_], b[axis_]) - tol, hi = std::max(a[axis_], b[axis_]) + tol;
    auto it = std::lower_bound(v_.begin(), v_.end(), lo, [&](std::size_t v, double x) { return key(v) < x; });
    for (; it != v_.end() && key(*it) <= hi; ++it) f(*it);
  }

 private:
  double key(std::size_t v) const { return mesh_->positions[v][axis_]; }
  const Mesh* mesh_ = nullptr;
  std::vector<std::size_t> v_;
  int axis_ = 0;
};

/// Which vertices count_t_vertices tests against an open edge of polygon p.
enum class TVertexScope {
  /// Vertices of p, and, for an edge along p's outline, the vertices on the
  /// outline of other polygons (the two share that stretch of boundary). A
  /// vertex inside its own polygon is not checked against other polygons: a
  /// box's bottom edges touch the floor's interior, which needs no shared
  /// points.
  shared_boundary,
  /// Every vertex of the mesh, whatever its polygon.
  every_vertex,
};

namespace detail {

/// Candidates for the T-vertex search, bucketed per polygon and along one axis.
struct TVertexIndex {
  std::vector<AxisIndex> own, outline;
  AxisIndex all;
  TVertexIndex(const Scene& scene, const Mesh& mesh, double tol) {
    const std::size_t n = scene.polygons.size();
    std::vector<std::vector<std::size_t>> of_polygon(n), outline_of(n);
    std::vector<std::size_t> every;
    for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
      const auto p = std::size_t(mesh.vertex_polygon[v]);
      of_polygon[p].push_back(v);
      every.push_back(v);
      if (on_outline_edge(scene.polygons[p], mesh.positions[v], mesh.positions[v], tol)) outline_of[p].push_back(v);
    }
    for (std::size_t p = 0; p < n; ++p) {
      own.emplace_back(mesh, of_polygon[p]);
      outline.emplace_back(mesh, outline_of[p]);
    }
    all = AxisIndex(mesh, std::move(every));
  }
};

}  // namespace detail

/// T-vertices: a vertex strictly inside (within tol of, farther than tol
/// from its ends) an open edge (used by one triangle) of polygon p, among
/// the vertices `scope` names: a crack inside one polygon (e.g. along a D0
/// edge whose two sides disagree) or across a shared boundary. Fails the
/// test for the first five; *shared_checked counts the candidates of other
/// polygons that were tested.
inline std::size_t count_t_vertices(const Scene& scene, const Mesh& mesh, double tol,
                                    std::size_t* shared_checked = nullptr,
                                    TVertexScope scope = TVertexScope::shared_boundary) {
  const detail::TVertexIndex index(scene, mesh, tol);
  std::size_t bad = 0, checked = 0;
  const auto test = [&](std::size_t v, int p, const Vec3& a, const Vec3& b) {
    const Vec3& x = mesh.positions[v];
    if (distance(x, a) <= tol || distance(x, b) <= tol) return;
    if (mesh.vertex_polygon[v] != p) ++checked;
    if (segment_distance(a, b, x) > tol) return;
    if (++bad <= 5)
      ADD_FAILURE() << "T-vertex " << x << " (polygon " << mesh.vertex_polygon[v] << ") inside edge " << a << " - "
                    << b << " of polygon " << p;
  };
  for (const auto& e : open_edges(mesh)) {
    const int p = mesh.vertex_polygon[std::size_t(e[0])];
    const Vec3& a = mesh.positions[std::size_t(e[0])];
    const Vec3& b = mesh.positions[std::size_t(e[1])];
    const auto visit = [&](std::size_t v) { test(v, p, a, b); };
    if (scope == TVertexScope::every_vertex) {
      index.all.near(a, b, tol, visit);
      continue;
    }
    index.own[std::size_t(p)].near(a, b, tol, visit);
    if (!on_outline_edge(scene.polygons[std::size_t(p)], a, b, tol)) continue;
    Bounds3 eb;
    eb.extend(a - Vec3{tol, tol, tol});
    eb.extend(b + Vec3{tol, tol, tol});
    for (std::size_t q = 0; q < scene.polygons.size(); ++q)
      if (int(q) != p && scene.polygons[q].bounds.overlaps(eb)) index.outline[q].near(a, b, tol, visit);
  }
  if (shared_checked) *shared_checked = checked;
  return bad;
}

}  // namespace penumbra::test
