// The visible part of a light seen from a point, by backprojection
// (Drettakis & Fiume 1994, "A fast shadow algorithm for area light sources
// using backprojection", SIGGRAPH '94; Stewart & Ghali 1994, "Fast computation
// of shadow boundaries using spatial coherence and backprojections",
// SIGGRAPH '94).
//
// Every occluder is cut to the slab strictly between the light's plane and
// the plane through p parallel to it, and projected centrally from p onto the
// light's plane. The light minus the union of those projections is exactly
// the part of the light p sees; its form factor is Lambert's contour formula
// summed over the region's boundaries. The subtraction cuts the light into
// disjoint convex fragments in double; beyond a budget of fragments the
// exact Boolean operations (CGAL EPECK) take over.
#include <CGAL/Boolean_set_operations_2.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_set_2.h>
#include <CGAL/convex_hull_2.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <numeric>
#include <span>
#include <vector>

#include "geometry/polygon.h"
#include "meshing/backprojection.h"
#include "radiosity/form_factor.h"
#include "scene/scene.h"

namespace penumbra {
namespace {

// Predicates on double input (hull, containment) are exact with EPICK; the
// Boolean operations construct intersection points and need EPECK
// (CGAL's Boolean operations require exact constructions). Neither leaves this file.
using Ik = CGAL::Exact_predicates_inexact_constructions_kernel;
using Ek = CGAL::Exact_predicates_exact_constructions_kernel;
using ExactPolygon = CGAL::Polygon_2<Ek>;
using ExactPolygonWithHoles = CGAL::Polygon_with_holes_2<Ek>;
using ExactPolygonSet = CGAL::Polygon_set_2<Ek>;

/// The half-space dot(a, w) + b >= 0 over w = x - p (p-relative coordinates
/// keep every test accurate far from the origin).
struct HalfSpace {
  Vec3 a;
  double b = 0;
  double operator()(const Vec3& w) const { return dot(a, w) + b; }
};

struct Box2 {
  Vec2 lo{HUGE_VAL, HUGE_VAL}, hi{-HUGE_VAL, -HUGE_VAL};
  void extend(const Vec2& q) {
    lo = {std::min(lo.x, q.x), std::min(lo.y, q.y)};
    hi = {std::max(hi.x, q.x), std::max(hi.y, q.y)};
  }
  /// Disjoint or touching only along the boundary: no area in common.
  bool apart(const Box2& o) const {
    return hi.x <= o.lo.x || o.hi.x <= lo.x || hi.y <= o.lo.y || o.hi.y <= lo.y;
  }
};

/// Convex loops (counter-clockwise) kept end to end in one array, each with
/// its bounding box and area: the projected occluders (convex, no repeated
/// or collinear vertices) and the visible fragments of the light. A point
/// under thousands of occluders made and dropped a vector per piece and per
/// fragment; malloc and free were an eighth of the exact direct light.
/// Kept per thread and cleared per point, they stop allocating once warm.
class Loops {
 public:
  struct Item {
    std::uint32_t begin = 0, count = 0;
    Box2 box;
    double area = 0;
    bool removed = false;
  };
  void clear() {
    points_.clear();
    items_.clear();
    removed_ = 0;
  }
  /// Appends a loop; its box is computed here, its area is the caller's.
  void add(std::span<const Vec2> loop, double area) {
    Item item{std::uint32_t(points_.size()), std::uint32_t(loop.size()), {}, area};
    for (const Vec2& q : loop) {
      points_.push_back(q);
      item.box.extend(q);
    }
    items_.push_back(item);
  }
  std::size_t size() const { return items_.size(); }
  /// Marks a loop removed; its place stays until compact_into().
  void remove(std::size_t i) {
    items_[i].removed = true;
    ++removed_;
  }
  std::size_t removed() const { return removed_; }
  /// The loops not removed, in their order, into `out` (cleared first).
  void compact_into(Loops& out) const {
    out.clear();
    for (std::size_t i = 0; i < size(); ++i)
      if (!items_[i].removed) out.add(loop(i), items_[i].area);
  }
  bool empty() const { return items_.empty(); }
  const Item& item(std::size_t i) const { return items_[i]; }
  std::span<const Vec2> loop(std::size_t i) const { return {points_.data() + items_[i].begin, items_[i].count}; }

 private:
  std::vector<Vec2> points_;
  std::vector<Item> items_;
  std::size_t removed_ = 0;
};

/// Sutherland–Hodgman against one half-space. A crossing point is computed
/// from the kept end of its edge, so an edge shared by two pieces of one
/// occluder is cut at the same point whichever way each piece runs along it.
void clip(const std::vector<Vec3>& poly, const HalfSpace& h, std::vector<Vec3>& out) {
  out.clear();
  for (std::size_t i = 0, k = poly.size(); i < k; ++i) {
    const Vec3 &a = poly[i], &b = poly[(i + 1) % k];
    const double fa = h(a), fb = h(b);
    if (fa >= 0) out.push_back(a);
    if ((fa >= 0) == (fb >= 0)) continue;
    const bool a_in = fa >= 0;
    const Vec3 &in = a_in ? a : b, &off = a_in ? b : a;
    const double fi = a_in ? fa : fb, fo = a_in ? fb : fa;
    out.push_back(in + (off - in) * (fi / (fi - fo)));
  }
}

/// Everything fixed by (p, light): the clipping volume and the projection.
class Projector {
 public:
  Projector(const ScenePolygon& light, const Vec3& p, double signed_height, double tol)
      : p_(p), frame_(Frame::from_polygon(light.vertices)), tol_(tol) {
    m_ = signed_height > 0 ? light.normal : -light.normal;
    height_ = std::abs(signed_height);
    p2_ = frame_.to_local(p);
    for (const Vec3& v : light.vertices) {
      light2_.push_back(frame_.to_local(v));
      light_box_.extend(light2_.back());
    }
    // Strictly between the planes: at least tol in front of the light's
    // plane (an occluder lying in it, like the ceiling around a flush light,
    // hides nothing) and at least tol beyond p's parallel plane (points on it
    // project to infinity; what the cut drops is within tol of that plane).
    planes_[0] = {m_, height_ - tol};
    planes_[1] = {-m_, -tol};
    add_pyramid(light.centroid - p);
  }

  const std::vector<Vec2>& light2() const { return light2_; }
  const Box2& light_box() const { return light_box_; }
  const Frame& frame() const { return frame_; }

  /// The projection of a convex polygon (p-relative vertices), appended to
  /// `pieces` unless nothing of it with area is left between the planes over
  /// the light. The clips take turns between two buffers of the thread's: a
  /// point under thousands of occluders clipped each six times, and the
  /// allocations were a sixth of the exact direct light's time.
  void project(const std::vector<Vec3>& polygon, double area_tol, Loops& pieces) const {
    thread_local std::vector<Vec3> a, b;
    thread_local std::vector<Ik::Point_2> pts, hull;
    thread_local std::vector<Vec2> loop;
    a = polygon;
    for (const HalfSpace& h : planes_) {
      clip(a, h, b);
      std::swap(a, b);
      if (a.size() < 3) return;
    }
    const std::vector<Vec3>& w = a;
    pts.clear();
    for (const Vec3& x : w) {
      const double depth = -dot(m_, x);  // >= tol after the clip, up to rounding
      if (!(depth > 0)) continue;
      const double t = height_ / depth;
      pts.emplace_back(p2_.x + t * dot(x, frame_.u), p2_.y + t * dot(x, frame_.v));
    }
    // The projection of a convex polygon is convex; the hull only removes
    // the duplicates, collinear points and rounding dents, which makes it
    // simple and counter-clockwise as the Boolean operations require.
    hull.clear();
    CGAL::convex_hull_2(pts.begin(), pts.end(), std::back_inserter(hull));
    if (hull.size() < 3) return;
    loop.clear();
    Box2 box;
    double area2 = 0;
    for (std::size_t i = 0, k = hull.size(); i < k; ++i) {
      const auto &a = hull[i], &b = hull[(i + 1) % k];
      loop.push_back({a.x(), a.y()});
      box.extend(loop.back());
      area2 += a.x() * b.y() - a.y() * b.x();
    }
    if (0.5 * area2 > area_tol && !box.apart(light_box_)) pieces.add(loop, signed_area(loop));
  }

 private:
  /// Four planes through p and the sides of the light's 2D bounding box,
  /// grown by a margin so that no cut lands on a light edge the box shares:
  /// projections then stay near the light and a piece that misses the box
  /// clips away.
  void add_pyramid(const Vec3& centroid_w) {
    const Vec2 ext = light_box_.hi - light_box_.lo;
    const double margin = 0.0625 * std::max(ext.x, ext.y) + tol_;
    const Vec2 lo = light_box_.lo - Vec2{margin, margin}, hi = light_box_.hi + Vec2{margin, margin};
    const std::array<Vec2, 4> c2{lo, Vec2{hi.x, lo.y}, hi, Vec2{lo.x, hi.y}};
    std::array<Vec3, 4> c;
    for (std::size_t i = 0; i < 4; ++i)
      c[i] = (frame_.origin - p_) + frame_.u * (c2[i].x) + frame_.v * (c2[i].y);
    for (std::size_t i = 0; i < 4; ++i) {
      Vec3 a = cross(c[i], c[(i + 1) % 4]);
      if (dot(a, centroid_w) < 0) a = -a;
      planes_[2 + i] = {a, 0};
    }
  }

  Vec3 p_, m_;
  double height_ = 0;
  Frame frame_;
  double tol_;
  Vec2 p2_;
  std::vector<Vec2> light2_;
  Box2 light_box_;
  std::array<HalfSpace, 6> planes_;
};

bool is_convex(const ScenePolygon& poly, double tol) {
  const auto& v = poly.vertices;
  for (std::size_t i = 0, k = v.size(); i < k; ++i) {
    const Vec3 e0 = v[i] - v[(i + k - 1) % k], e1 = v[(i + 1) % k] - v[i];
    // A reflex turn counts only when the vertex is off its neighbours' line
    // by more than tol; a slightly bent straight edge stays convex.
    if (dot(cross(e0, e1), poly.normal) < -tol * (length(e0) + length(e1))) return false;
  }
  return true;
}

/// True when p lies in the occluder's plane (within the tolerance and the
/// occluder's own non-planarity): it is edge-on from p, projects to a line
/// and hides nothing. This covers contact, p on the occluder or at its edge.
bool edge_on(const ScenePolygon& occ, const Vec3& p, double tol) {
  double dev = 0;
  for (const Vec3& v : occ.vertices) dev = std::max(dev, std::abs(dot(v - occ.centroid, occ.normal)));
  return std::abs(dot(p - occ.centroid, occ.normal)) <= tol + dev;
}

/// True when p, outside the bounding box of a closed surface by more than
/// tol, sees one of its polygons from behind: the surface's front faces
/// cast every shadow it casts on p (closed_surfaces), so its back faces need
/// not be projected (half the facets of a tessellated solid).
bool seen_from_behind_closed(const Scene& scene, int o, const Vec3& p, double tol) {
  if (std::size_t(o) >= scene.closed_bounds.size() || scene.closed_bounds[std::size_t(o)].empty()) return false;
  const ScenePolygon& occ = scene.polygons[std::size_t(o)];
  Bounds3 at;
  at.extend(p);
  return dot(p - occ.centroid, occ.normal) < 0 && !scene.closed_bounds[std::size_t(o)].overlaps(at, tol);
}

/// The projections of every occluder that reaches over the light, into
/// `pieces`.
void project_occluders(const Scene& scene, const Vec3& p, int light, std::span<const int> occluders,
                       const Projector& proj, double tol, double area_tol, Loops& pieces) {
  pieces.clear();
  for (const int o : occluders) {
    if (o == light || o < 0 || std::size_t(o) >= scene.polygons.size()) continue;
    const ScenePolygon& occ = scene.polygons[std::size_t(o)];
    if (occ.vertices.size() < 3 || occ.area <= 0 || edge_on(occ, p, tol) || seen_from_behind_closed(scene, o, p, tol))
      continue;
    thread_local std::vector<Vec3> w;
    w.clear();
    for (const Vec3& v : occ.vertices) w.push_back(v - p);
    if (is_convex(occ, tol)) {
      proj.project(w, area_tol, pieces);
      continue;
    }
    // A non-convex occluder goes in as triangles: each projects convex, and
    // the union puts them back together exactly along shared edges.
    for (const auto& t : triangulate_polygon(occ.vertices))
      proj.project({w[std::size_t(t[0])], w[std::size_t(t[1])], w[std::size_t(t[2])]}, area_tol, pieces);
  }
}

/// The light lies inside one convex piece: all its vertices do.
bool covers(std::span<const Vec2> h, const std::vector<Vec2>& light2) {
  for (const Vec2& q : light2) {
    const Ik::Point_2 x(q.x, q.y);
    for (std::size_t i = 0, k = h.size(); i < k; ++i) {
      const Vec2 &a = h[i], &b = h[(i + 1) % k];
      if (CGAL::orientation(Ik::Point_2(a.x, a.y), Ik::Point_2(b.x, b.y), x) == CGAL::RIGHT_TURN) return false;
    }
  }
  return true;
}

using ExactLoop = std::vector<Ek::Point_2>;

/// The light's loop in exact points, without repeated vertices.
ExactLoop exact_light(const std::vector<Vec2>& light2) {
  ExactLoop loop;
  for (const Vec2& q : light2) {
    const Ek::Point_2 x(q.x, q.y);
    if (loop.empty() || loop.back() != x) loop.push_back(x);
  }
  while (loop.size() > 1 && loop.front() == loop.back()) loop.pop_back();
  return loop;
}

bool convex_ccw(const std::vector<Vec2>& light2) {
  std::vector<Ik::Point_2> pts;
  for (const Vec2& q : light2) pts.emplace_back(q.x, q.y);
  if (pts.size() < 3) return false;
  const Ik traits;
  return CGAL::is_simple_2(pts.begin(), pts.end(), traits) && CGAL::is_convex_2(pts.begin(), pts.end(), traits) &&
         CGAL::orientation_2(pts.begin(), pts.end(), traits) == CGAL::COUNTERCLOCKWISE;
}

/// What the factor of a region on the light's plane needs.
struct Evaluator {
  const Frame& frame;
  Vec3 p, n, light_normal;
  double unoccluded = 0;  // the factor of the whole light
  double area_tol = 0;    // below this a region is rounding, not area
  /// A fragment left between two pieces that share an edge is a rounding
  /// sliver, ulps wide; 1/64 of area_tol drops those and no real part.
  double sliver = 0;
  double light_area = 0;

  /// Loop to world coordinates; returns its unsigned area in the plane.
  template <class It>
  double to_world(It begin, It end, std::vector<Vec3>& out) const {
    std::vector<Vec2> q;
    for (It v = begin; v != end; ++v) q.push_back({CGAL::to_double(v->x()), CGAL::to_double(v->y())});
    return to_world(q, out);
  }
  double to_world(std::span<const Vec2> q, std::vector<Vec3>& out) const {
    out.clear();
    for (const Vec2& x : q) out.push_back(frame.to_world(x));
    return std::abs(signed_area(q));
  }
  double factor(const std::vector<Vec3>& loop) const {
    return unoccluded > 0 ? point_front_form_factor(p, n, loop, light_normal) : 0.0;
  }
  /// A sliver no wider than the length tolerance along the light's boundary
  /// is rounding, not shadow (or light): it does not change the class.
  VisibleLight result(double visible_area, double visible_factor) const {
    if (visible_area <= area_tol) return {0, 0};
    if (light_area - visible_area <= area_tol) return {unoccluded, 2};
    return {std::clamp(visible_factor, 0.0, unoccluded), 1};
  }
};

std::vector<ExactPolygon> exact_blockers(const Loops& pieces) {
  std::vector<ExactPolygon> blockers;
  for (std::size_t i = 0; i < pieces.size(); ++i) {
    ExactPolygon poly;
    for (const Vec2& q : pieces.loop(i)) poly.push_back({q.x, q.y});
    blockers.push_back(std::move(poly));
  }
  return blockers;
}

ExactPolygonSet light_set(const std::vector<Vec2>& light2) {
  const ExactLoop loop = exact_light(light2);
  ExactPolygon poly(loop.begin(), loop.end());
  if (poly.size() >= 3 && poly.is_simple()) {
    if (poly.is_clockwise_oriented()) poly.reverse_orientation();
    return ExactPolygonSet(poly);
  }
  // A light that is not simple in its own frame: the union of its triangles.
  ExactPolygonSet set;
  for (const auto& t : triangulate_polygon_2d(light2)) {
    ExactPolygon tri;
    for (const int i : t) tri.push_back({light2[std::size_t(i)].x, light2[std::size_t(i)].y});
    if (tri.orientation() == CGAL::CLOCKWISE) tri.reverse_orientation();
    if (tri.orientation() != CGAL::COLLINEAR) set.join(tri);
  }
  return set;
}

/// The light minus the union of the blockers, exactly (CGAL Boolean set
/// operations), and the factor of what is left: outer loops minus holes.
VisibleLight subtract(const std::vector<ExactPolygon>& blockers, const std::vector<Vec2>& light2,
                      const Evaluator& ev) {
  ExactPolygonSet visible = light_set(light2);
  if (blockers.size() == 1) {
    visible.difference(blockers[0]);
  } else {
    ExactPolygonSet hidden;
    hidden.join(blockers.begin(), blockers.end());
    visible.difference(hidden);
  }
  std::vector<ExactPolygonWithHoles> regions;
  visible.polygons_with_holes(std::back_inserter(regions));
  double area = 0, factor = 0;
  std::vector<Vec3> loop;
  for (const ExactPolygonWithHoles& r : regions) {
    area += ev.to_world(r.outer_boundary().vertices_begin(), r.outer_boundary().vertices_end(), loop);
    factor += ev.factor(loop);
    for (auto h = r.holes_begin(); h != r.holes_end(); ++h) {
      area -= ev.to_world(h->vertices_begin(), h->vertices_end(), loop);
      factor -= ev.factor(loop);
    }
  }
  return ev.result(area, factor);
}

/// Keeps the part of a convex loop left of the line a -> b (Sutherland &
/// Hodgman 1974, in double: the loops are convex, so a crossing rounds by
/// an ulp and nothing flips).
void clip_left(std::span<const Vec2> loop, const Vec2& a, const Vec2& b, std::vector<Vec2>& out) {
  out.clear();
  const Vec2 d = b - a;
  auto side = [&](const Vec2& q) { return d.x * (q.y - a.y) - d.y * (q.x - a.x); };
  for (std::size_t i = 0, k = loop.size(); i < k; ++i) {
    const Vec2 &s = loop[i], &e = loop[(i + 1) % k];
    const double fs = side(s), fe = side(e);
    if (fs >= 0) out.push_back(s);
    if ((fs >= 0) != (fe >= 0)) out.push_back(s + (e - s) * (fs / (fs - fe)));
  }
}

/// The parts of a convex fragment outside a convex piece, appended to `out`
/// as convex fragments: the part right of the piece's first edge, then the
/// part right of the second edge and left of the first, and so on, which
/// tile fragment minus piece. Parts with no more area than `sliver` (the
/// rounding along a shared edge) are dropped.
void add_outside(std::span<const Vec2> fragment, std::span<const Vec2> piece, double sliver, Loops& out) {
  thread_local std::vector<Vec2> loop, outside, inside;  // clipped into the thread's buffers; kept parts copied out
  loop.assign(fragment.begin(), fragment.end());
  for (std::size_t i = 0, k = piece.size(); i < k; ++i) {
    const Vec2 &a = piece[i], &b = piece[(i + 1) % k];
    clip_left(loop, b, a, outside);
    if (outside.size() >= 3) {
      const double area = std::abs(signed_area(outside));
      if (area > sliver) out.add(outside, area);
    }
    clip_left(loop, a, b, inside);
    std::swap(loop, inside);
    if (loop.size() < 3 || std::abs(signed_area(loop)) <= sliver) return;
  }
}

/// The light as convex fragments, into `out`: itself when convex and
/// counter-clockwise, else its triangles.
void light_fragments(const std::vector<Vec2>& light2, Loops& out) {
  out.clear();
  if (convex_ccw(light2)) return out.add(light2, std::abs(signed_area(light2)));
  for (const auto& t : triangulate_polygon_2d(light2)) {
    std::array<Vec2, 3> tri{light2[std::size_t(t[0])], light2[std::size_t(t[1])], light2[std::size_t(t[2])]};
    if (signed_area(tri) < 0) std::swap(tri[1], tri[2]);
    out.add(tri, std::abs(signed_area(tri)));
  }
}

/// The light minus the union of the pieces, as disjoint convex fragments:
/// each piece in turn (largest first, so that most fragments are consumed
/// early) removes itself from every fragment its box meets. A tiling of the
/// light by the pieces (the facets of a tessellated object) costs a split
/// per edge, where inclusion–exclusion over overlapping pieces grows as 2^k.
/// The factor is additive over the fragments (Lambert's formula per loop).
/// Unions cut into more than `kBudget` fragments go to the exact Boolean
/// operations instead.
VisibleLight subtract_pieces(const Loops& pieces, const std::vector<Vec2>& light2, const Evaluator& ev) {
  constexpr std::size_t kBudget = 8192;
  thread_local std::vector<std::size_t> order;
  order.resize(pieces.size());
  std::iota(order.begin(), order.end(), std::size_t(0));
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return pieces.item(a).area > pieces.item(b).area; });
  // A fragment a piece cuts is removed and its outside parts appended; the
  // others stay where they are (a tessellated object's thousands of facets
  // each meet a few of hundreds of fragments). Removed places are dropped
  // once they are as many as the live ones.
  thread_local Loops visible, spare;
  light_fragments(light2, visible);
  for (std::size_t h = 0; h < order.size() && visible.size() > visible.removed(); ++h) {
    const std::span<const Vec2> cut = pieces.loop(order[h]);
    const Box2& cut_box = pieces.item(order[h]).box;
    for (std::size_t f = 0, n = visible.size(); f < n; ++f) {
      if (visible.item(f).removed || visible.item(f).box.apart(cut_box)) continue;
      visible.remove(f);
      add_outside(visible.loop(f), cut, ev.sliver, visible);
    }
    if (2 * visible.removed() > visible.size()) {
      visible.compact_into(spare);
      std::swap(visible, spare);
    }
    if (visible.size() - visible.removed() > kBudget) return subtract(exact_blockers(pieces), light2, ev);
  }
  double area = 0, factor = 0;
  std::vector<Vec3> loop;
  for (std::size_t f = 0; f < visible.size(); ++f) {
    if (visible.item(f).removed) continue;
    area += ev.to_world(visible.loop(f), loop);
    factor += ev.factor(loop);
  }
  return ev.result(area, factor);
}

double perimeter(const std::vector<Vec2>& poly) {
  double s = 0;
  for (std::size_t i = 0, k = poly.size(); i < k; ++i) s += length(poly[(i + 1) % k] - poly[i]);
  return s;
}

}  // namespace

/// Backprojection of the occluders from p onto the light (Drettakis & Fiume
/// 1994; Stewart & Ghali 1994). The class describes the whole light polygon
/// as seen from p, whatever p's normal: it changes only across the critical
/// surfaces of light and occluders. The factor counts only the visible part in
/// front of (p, n) and is the plain exact factor when nothing projects onto
/// the light.
VisibleLight visible_light_factor(const Scene& scene, const Vec3& p, const Vec3& n, int light,
                                  std::span<const int> occluders) {
  const ScenePolygon& L = scene.polygons[std::size_t(light)];
  const double unoccluded = point_front_form_factor(p, n, L.vertices, L.normal);
  const VisibleLight open{unoccluded, 2};
  if (L.vertices.size() < 3 || !(L.area > 0) || !is_finite(p) || !is_finite(n)) return open;
  const double tol = SceneTolerances::of(scene).length;
  // p on the light's plane: no room between for anything to hide the light.
  const double signed_height = dot(L.normal, p - L.centroid);
  if (std::abs(signed_height) <= 2 * tol) return open;

  const Projector proj(L, p, signed_height, tol);
  const std::vector<Vec2>& light2 = proj.light2();
  // Area tolerance: a band of width tol along the light's whole boundary.
  const double area_tol = tol * perimeter(light2);
  thread_local Loops pieces;
  project_occluders(scene, p, light, occluders, proj, tol, area_tol, pieces);
  if (pieces.empty()) return open;
  for (std::size_t i = 0; i < pieces.size(); ++i)
    if (covers(pieces.loop(i), light2)) return {0, 0};

  const Evaluator ev{proj.frame(), p, n, L.normal, unoccluded, area_tol, area_tol / 64, std::abs(signed_area(light2))};
  return subtract_pieces(pieces, light2, ev);
}

}  // namespace penumbra
