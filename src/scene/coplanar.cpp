// Coplanar polygons that face the same way and overlap (a rug on a floor, a
// decal, a face duplicated in the file): both would be lit over the overlap
// and both reflect it, a gain of energy the scene does not have. The smaller
// lies on top (the later one when equal); the larger keeps only what it does
// not cover, as convex pieces of the same face and material.
#include <algorithm>
#include <cmath>
#include <numeric>

#include "geometry/box_tree.h"
#include "geometry/polygon.h"
#include "scene/scene.h"
#include "util/log.h"

namespace penumbra {
namespace {

using Loop = std::vector<Vec2>;

/// Keeps the part of a convex loop left of the line a -> b (Sutherland &
/// Hodgman 1974).
Loop left_of(const Loop& loop, const Vec2& a, const Vec2& b) {
  Loop out;
  const Vec2 d = b - a;
  const auto side = [&](const Vec2& q) { return d.x * (q.y - a.y) - d.y * (q.x - a.x); };
  for (std::size_t i = 0, k = loop.size(); i < k; ++i) {
    const Vec2 &s = loop[i], &e = loop[(i + 1) % k];
    const double fs = side(s), fe = side(e);
    if (fs >= 0) out.push_back(s);
    if ((fs >= 0) != (fe >= 0)) out.push_back(s + (e - s) * (fs / (fs - fe)));
  }
  return out;
}

/// A convex loop minus a convex counter-clockwise `cut`, as convex loops:
/// the part right of the cut's first edge, then right of the second and
/// left of the first, and so on; parts of no more area than `sliver` drop.
void subtract(Loop loop, const Loop& cut, double sliver, std::vector<Loop>& out) {
  for (std::size_t i = 0, k = cut.size(); i < k && loop.size() >= 3; ++i) {
    const Vec2 &a = cut[i], &b = cut[(i + 1) % k];
    Loop outside = left_of(loop, b, a);
    if (outside.size() >= 3 && std::abs(signed_area(outside)) > sliver) out.push_back(std::move(outside));
    loop = left_of(loop, a, b);
    if (std::abs(signed_area(loop)) <= sliver) return;
  }
}

bool convex(const Loop& loop) {
  for (std::size_t i = 0, k = loop.size(); i < k; ++i)
    if (cross(loop[(i + 1) % k] - loop[i], loop[(i + 2) % k] - loop[(i + 1) % k]) < 0) return false;
  return true;
}

/// A polygon's convex pieces, counter-clockwise in a frame: itself when
/// convex, else its triangles.
std::vector<Loop> convex_pieces(const ScenePolygon& poly, const Frame& f) {
  Loop loop;
  for (const Vec3& v : poly.vertices) loop.push_back(f.to_local(v));
  if (signed_area(loop) < 0) std::reverse(loop.begin(), loop.end());
  if (convex(loop)) return {loop};
  std::vector<Loop> out;
  for (const auto& t : triangulate_polygon_2d(loop))
    out.push_back({loop[std::size_t(t[0])], loop[std::size_t(t[1])], loop[std::size_t(t[2])]});
  return out;
}

/// The loop without repeated points (within tol: a clip through a vertex
/// repeats it) and without corners that turn by less than tol over their
/// edges' length.
Loop cleaned(const Loop& loop, double tol) {
  Loop out;
  for (const Vec2& q : loop)
    if (out.empty() || length(q - out.back()) > tol) out.push_back(q);
  while (out.size() > 1 && length(out.front() - out.back()) <= tol) out.pop_back();
  for (std::size_t i = 0; out.size() >= 3 && i < out.size();) {
    const Vec2 &a = out[(i + out.size() - 1) % out.size()], &b = out[i], &c = out[(i + 1) % out.size()];
    if (std::abs(cross(b - a, c - b)) <= tol * (length(b - a) + length(c - b)))
      out.erase(out.begin() + std::ptrdiff_t(i));
    else
      ++i;
  }
  return out;
}

double area_of(const std::vector<Loop>& loops) {
  double a = 0;
  for (const Loop& l : loops) a += std::abs(signed_area(l));
  return a;
}

/// Whether b lies in a's plane (every vertex within tol) and faces its way.
bool coplanar_same_way(const ScenePolygon& a, const ScenePolygon& b, double tol) {
  if (dot(a.normal, b.normal) < 1 - 1e-9) return false;
  return std::all_of(b.vertices.begin(), b.vertices.end(),
                     [&](const Vec3& v) { return std::abs(a.plane.signed_distance(v)) <= tol; });
}

/// Whether the loops' bounding boxes are apart (touching counts as apart).
bool apart(const Loop& a, const Loop& b) {
  const auto box = [](const Loop& l) {
    Vec2 lo{HUGE_VAL, HUGE_VAL}, hi{-HUGE_VAL, -HUGE_VAL};
    for (const Vec2& q : l) lo = {std::min(lo.x, q.x), std::min(lo.y, q.y)}, hi = {std::max(hi.x, q.x), std::max(hi.y, q.y)};
    return std::pair{lo, hi};
  };
  const auto [alo, ahi] = box(a);
  const auto [blo, bhi] = box(b);
  return ahi.x <= blo.x || bhi.x <= alo.x || ahi.y <= blo.y || bhi.y <= alo.y;
}

/// `under` minus `top`, in under's frame; a piece the cut's box misses stays
/// whole (cut along the cut's edge lines it would only split).
std::vector<Loop> uncovered(const std::vector<Loop>& under, const std::vector<Loop>& top, double sliver) {
  std::vector<Loop> left = under, next;
  for (const Loop& cut : top) {
    next.clear();
    for (const Loop& piece : left)
      if (apart(piece, cut))
        next.push_back(piece);
      else
        subtract(piece, cut, sliver, next);
    left.swap(next);
  }
  return left;
}

ScenePolygon piece_of(const ScenePolygon& under, const Frame& f, const Loop& loop) {
  ScenePolygon p = under;
  p.vertices.clear();
  for (const Vec2& q : loop) p.vertices.push_back(f.to_world(q));
  p.update_geometry();
  return p;
}

/// Which polygon lies on top of which: the smaller, the later when equal.
bool on_top(const Scene& s, int a, int b) {
  const double aa = s.polygons[std::size_t(a)].area, ab = s.polygons[std::size_t(b)].area;
  return aa < ab || (aa == ab && a > b);
}

}  // namespace

std::size_t remove_covered_parts(Scene& scene, std::vector<std::string>* warnings) {
  const SceneTolerances tol = SceneTolerances::of(scene);
  std::vector<Bounds3> boxes;
  for (const ScenePolygon& p : scene.polygons) boxes.push_back(p.bounds);
  const BoxTree tree(boxes);
  std::vector<ScenePolygon> out;
  std::size_t covered = 0;
  std::string first;
  for (int u = 0; u < int(scene.polygons.size()); ++u) {
    const ScenePolygon& under = scene.polygons[std::size_t(u)];
    std::vector<int> tops;
    tree.query([&](const Bounds3& b) { return b.overlaps(under.bounds, tol.coincident); }, [&](int t) {
      if (t != u && on_top(scene, t, u) && coplanar_same_way(under, scene.polygons[std::size_t(t)], tol.coincident))
        tops.push_back(t);
      return true;
    });
    if (tops.empty()) {  // nearly every polygon: no frame, no pieces
      out.push_back(under);
      continue;
    }
    const Frame f = Frame::from_polygon(under.vertices);
    const double sliver = tol.coincident * std::sqrt(under.area);
    std::vector<Loop> left = convex_pieces(under, f);
    for (int t : tops) {
      const ScenePolygon& top = scene.polygons[std::size_t(t)];
      std::vector<Loop> next = uncovered(left, convex_pieces(top, f), sliver);
      if (area_of(left) - area_of(next) <= sliver) continue;  // touching along an edge only
      if (covered++ == 0) first = fmt::format("{}:{}: face covers part of the face at line {}", scene.path, top.line, under.line);
      left.swap(next);
    }
    if (area_of(left) >= under.area - sliver) {
      out.push_back(under);
      continue;
    }
    for (const Loop& loop : left)
      if (const Loop clean = cleaned(loop, tol.coincident); clean.size() >= 3) out.push_back(piece_of(under, f, clean));
  }
  if (covered > 0) {
    const std::string text = fmt::format(
        "{} (coplanar, facing the same way{}): the covered part is left out, as under a rug on a floor",
        first, covered > 1 ? fmt::format("; {} such overlaps in all", covered) : "");
    log_warning("{}", text);
    if (warnings) warnings->push_back(text);
    scene.polygons = std::move(out);
  }
  return covered;
}

}  // namespace penumbra
